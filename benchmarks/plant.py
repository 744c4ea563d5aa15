"""Plant throughput against ABA, with a profile of one plant sample (python benchmarks/plant.py).

``plant_us`` is one ``Plant.advance`` over one sample period (all its RK4 substeps: 4
stages each), ``plant_ratio`` = plant_us / (4 x substeps ``pin.aba`` calls, the plant's
WORLD convention, same states). Target: <= 3.

``--profile ROBOT`` prints where one plant sample of that robot's scenario goes: the
sample against the Pinocchio calls of its RK4 stages (the rest is Python and numpy), then
cProfile's own time per function.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import tempfile
import time

import pinocchio as pin

from vsc_force.bench import DEFAULT_ROBOTS, load_case, run_bench


def _interleaved(timed: dict, rounds: int = 9) -> dict[str, float]:
    """Median time per call [us] of each (fn, args, n), the blocks interleaved by round."""
    calls = {name: [args[k % len(args)] for k in range(n)]
             for name, (_, args, n) in timed.items()}
    times: dict[str, list[float]] = {name: [] for name in timed}
    for _ in range(rounds):
        for name, (fn, _, n) in timed.items():
            start = time.perf_counter()
            for a in calls[name]:
                fn(*a)
            times[name].append((time.perf_counter() - start) / n * 1e6)
    return {name: statistics.median(t) for name, t in times.items()}


def profile(robot: str, samples: int, top: int) -> None:
    """Where one plant sample's time goes, from the robot's recorded closed-loop states.

    First a subtraction: one sample, against the Pinocchio calls its 4 x substeps RK4
    stages make in contact on a separate ``pin.Data`` (``aba`` in the WORLD convention
    and ``computeMinverse``; the numpy path also ``getFrameJacobian``,
    ``forwardKinematics`` with q̈, ``updateFramePlacement`` and
    ``getFrameClassicalAcceleration``, docs/plant.md): the rest is the kernel, Python and
    numpy. Then cProfile's own time per function (cProfile does not see
    Boost.Python or numpy operator calls: they count in the calling function's own time).
    """
    with tempfile.TemporaryDirectory() as folder:
        case = load_case(robot, folder)
    ex = case.experiment
    plant, sc = ex.plant, ex.scenario
    stages = 4 * sc.substeps
    args = [(s[0], s[1], s[2], s[4], sc.sample_time, sc.substeps) for s in case.states]
    model = plant.robot.model
    data = model.createData()
    fid = plant.frame_id
    world, lwa = pin.Convention.WORLD, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    path = getattr(plant, "path", "numpy")

    def stage_calls(q, v, tau):
        a = pin.aba(model, data, q, v, tau, world)
        pin.computeMinverse(model, data)
        if path == "numpy":  # the compiled stage reads J, p, p̈ from ABA's buffers
            pin.getFrameJacobian(model, data, fid, lwa)
            pin.forwardKinematics(model, data, q, v, a)
            pin.updateFramePlacement(model, data, fid)
            pin.getFrameClassicalAcceleration(model, data, fid, lwa)

    qvt = [(s[1], s[2], s[4]) for s in case.states]

    def advance(*a):
        plant.advance(*a)

    plant.reset()
    med = _interleaved({
        "sample": (advance, args, samples),
        "aba": (lambda q, v, tau: pin.aba(model, data, q, v, tau, world), qvt,
                samples * stages),
        "stage": (stage_calls, qvt, samples * stages)})
    t_sample, t_aba, t_stage = med["sample"], med["aba"], med["stage"]
    print(f"{robot} ({sc.name}, nv = {model.nv}, {sc.substeps} substeps = {stages} RK4 "
          f"stages per sample, plant path {path}):")
    print(f"  one plant sample                         {t_sample:8.1f} us "
          f"= {t_sample / (stages * t_aba):5.1f} x {stages} aba")
    print(f"  {stages} x aba (WORLD)                         {stages * t_aba:8.1f} us "
          f"({t_aba:.2f} us each)")
    print(f"  {stages} x the Pinocchio calls of a stage    {stages * t_stage:8.1f} us "
          f"= {t_stage / t_aba:4.1f} aba each")
    print(f"  the rest (kernel, Python, numpy)         {t_sample - stages * t_stage:8.1f} us "
          f"= {(t_sample - stages * t_stage) / stages:.1f} us per stage")
    plant.reset()
    profiler = cProfile.Profile()
    profiler.enable()
    for k in range(samples):
        plant.advance(*args[k % len(args)])
    profiler.disable()
    stats = pstats.Stats(profiler)
    print(f"cProfile, top {top} by own time (calls per sample, us per sample under the "
          "profiler):")
    rows = sorted(stats.stats.items(), key=lambda x: -x[1][2])[:top]
    for (filename, line, name), (_, ncalls, tottime, _, _) in rows:
        where = name if filename == "~" else f"{filename.split('/')[-1]}:{line} {name}"
        print(f"  {ncalls / samples:7.1f}  {1e6 * tottime / samples:8.2f}  {where}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", help="write the rows as JSON")
    parser.add_argument("--profile", metavar="ROBOT", help="profile this robot's plant")
    parser.add_argument("--samples", type=int, default=300)
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    if args.profile:
        profile(args.profile, args.samples, args.top)
        return
    result = run_bench(args.robots, json_path=args.json, repeats=args.repeats, rtf_repeats=0,
                       timers=("plant", "aba"))
    worst = max((r for r in result.rows if r["plant_ratio"] is not None),
                key=lambda r: r["plant_ratio"])
    print(f"worst plant/ABA ratio: {worst['plant_ratio']:.1f} ({worst['robot']}); "
          "target <= 3")


if __name__ == "__main__":
    main()
