"""Plant throughput against ABA, with a profile of one plant sample (python benchmarks/plant.py).

``plant_us`` is one ``Plant.advance`` over one sample period (all its RK4 substeps: 4
stages each), ``plant_ratio`` = plant_us / (4 x substeps ``pin.aba`` calls, the plant's
WORLD convention, same states). Target: <= 3.

``--profile ROBOT`` runs cProfile over ``--samples`` plant samples of that robot's
scenario and prints where one sample's time goes: per function (own time) and summed by
kind (Pinocchio calls, numpy/scipy, the rest of Python). cProfile slows Python-level
calls more than compiled ones, so the shares of Python overhead are upper bounds.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile

from vsc_force.bench import DEFAULT_ROBOTS, load_case, run_bench


def _kind(func: tuple) -> str:
    filename, _, name = func
    text = f"{filename} {name}"
    if "pinocchio" in text:
        return "pinocchio"
    if "numpy" in text or "scipy" in text or "built-in method numpy" in text:
        return "numpy/scipy"
    if filename == "~":
        return "builtins"
    return "python"


def profile(robot: str, samples: int, top: int) -> None:
    """Profile ``samples`` plant samples from the robot's recorded closed-loop states."""
    with tempfile.TemporaryDirectory() as folder:
        case = load_case(robot, folder)
    ex = case.experiment
    plant, sc = ex.plant, ex.scenario
    args = [(s[0], s[1], s[2], s[4], sc.sample_time, sc.substeps) for s in case.states]
    plant.reset()
    profiler = cProfile.Profile()
    profiler.enable()
    for k in range(samples):
        plant.advance(*args[k % len(args)])
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = sum(v[2] for v in stats.stats.values())
    by_kind: dict[str, float] = {}
    for func, (_, _, tottime, _, _) in stats.stats.items():
        by_kind[_kind(func)] = by_kind.get(_kind(func), 0.0) + tottime
    print(f"profile of {samples} plant samples of {robot} ({sc.name}, {sc.substeps} substeps, "
          f"path {getattr(plant, 'path', 'numpy')}): {1e6 * total / samples:.1f} us per "
          "sample under cProfile")
    for kind, t in sorted(by_kind.items(), key=lambda x: -x[1]):
        print(f"  {kind:<12} {100 * t / total:5.1f} %  {1e6 * t / samples:8.1f} us/sample")
    print(f"top {top} functions by own time (calls per sample, us per sample):")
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
    parser.add_argument("--samples", type=int, default=400)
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
