"""The closed loop's overhead of this tree against another tree's, side by side in one process.

    git worktree add --detach /tmp/old ae9ec4e
    python tools/compare_loop.py /tmp/old --scenarios panda_tilted_plane ums2_paper

Both trees' ``vsc_force`` are loaded (the other one copied as ``vsc_force_old``, as
``tools/compare_step.py`` does) and, in interleaved rounds timed on the process's CPU
clock, each tree's ``simulate`` of 0.5 s, its controller step and its plant sample on
recorded states are measured. Prints the medians and the CPU-time ``loop_ratio`` =
loop per sample ÷ (step + plant sample) of both trees (``vsc-force bench`` reports the
wall-time one).
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_step import _copy_old


def _timers(package: str, name: str, duration: float):
    experiment = importlib.import_module(f"{package}.scenarios.experiment")
    schema = importlib.import_module(f"{package}.scenarios.schema")
    simulation = importlib.import_module(f"{package}.scenarios.simulation")
    e = experiment.build_experiment(schema.Scenario.load(name))
    simulation.simulate(e, duration=0.05, analyse=False)  # warm-up, compiled kernels
    a = simulation.simulate(e, duration=0.04, analyse=False).arrays
    states = [(float(a["t"][k]), a["q"][k].copy(), a["v"][k].copy(), a["f"][k].copy(),
               a["tau"][k].copy()) for k in range(len(a["t"]))]
    ts, sub = e.scenario.sample_time, e.scenario.substeps

    def loop():
        t0 = time.process_time()
        n = len(simulation.simulate(e, duration=duration, analyse=False).arrays["t"])
        return (time.process_time() - t0) / n

    def step():
        c, t0 = e.controller, time.process_time()
        for _ in range(10):
            c.reset()  # the states' times start over (the controller refuses going back)
            for t, q, v, f, _tau in states:
                c.step(t, q, v, f)
        return (time.process_time() - t0) / (10 * len(states))

    def plant():
        p, t0 = e.plant, time.process_time()
        for _ in range(10):
            for t, q, v, _f, tau in states:
                p.advance(t, q, v, tau, ts, sub)
        return (time.process_time() - t0) / (10 * len(states))

    return loop, step, plant


def main() -> None:
    """Print both trees' medians per scenario."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="the other tree (a checkout's root)")
    ap.add_argument("--scenarios", nargs="+", default=["panda_tilted_plane", "ums2_paper"])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=0.5)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="vsc-old-"))
    _copy_old(args.old, tmp)
    sys.path.insert(0, str(tmp))
    for name in args.scenarios:
        trees = {label: _timers(pkg, name, args.duration)
                 for label, pkg in (("old", "vsc_force_old"), ("new", "vsc_force"))}
        res: dict[str, list] = {label: [] for label in trees}
        for _ in range(args.rounds):
            for label, (loop, step, plant) in trees.items():
                lo, st, pl = loop(), step(), plant()
                res[label].append((lo, st, pl, lo / (st + pl)))
        for label, rows in res.items():
            med = [statistics.median(r[i] for r in rows) for i in range(4)]
            print(f"{name} {label}: loop {1e6 * med[0]:.0f} us/sample, step "
                  f"{1e6 * med[1]:.1f} us, plant sample {1e6 * med[2]:.1f} us, "
                  f"loop_ratio {med[3]:.2f}")


if __name__ == "__main__":
    main()
