"""The controller step of this tree against another tree's, side by side in one process.

    git worktree add --detach /tmp/old 2db6c56
    python tools/compare_step.py /tmp/old --robots ums2 panda

The other tree's ``vsc_force`` is copied as ``vsc_force_old`` (its compiled kernels get a
cache of their own), both controllers are built for each robot's benchmark case
(:func:`vsc_force.bench.load_case`), and the full step, the kernel alone and the Pinocchio
floor are timed in interleaved rounds with the process's CPU time (``time.process_time``:
on a shared machine, time spent waiting for a core is not counted). Prints the medians
and the step/floor ratio of both trees.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path


def _copy_old(tree: Path, into: Path) -> None:
    shutil.copytree(tree / "vsc_force", into / "vsc_force_old",
                    ignore=shutil.ignore_patterns("__pycache__"))
    if (tree / "robots").is_dir():
        shutil.copytree(tree / "robots", into / "robots")
    for path in (into / "vsc_force_old").rglob("*.py"):
        text = path.read_text()
        if 'resources.files("vsc_force")' in text:
            path.write_text(text.replace('resources.files("vsc_force")',
                                         'resources.files("vsc_force_old")'))


def _timers(case):
    ctrl = case.experiment.controller
    fast = ctrl._fast
    if fast is None:
        raise SystemExit(f"{case.robot}: no compiled step ({ctrl.jit_reason})")
    kern = sys.modules[type(fast).__module__].kern
    states = [(s[0], s[1], s[2], s[3]) for s in case.states]
    args = (fast._M, fast._C, fast._g, fast._J, fast._dJ, fast._rots, fast._trans,
            fast._ipar, fast._fpar, fast._W)

    def step(n):
        ctrl.reset()  # then a monotonic clock: both trees refuse a sample back in time
        t0 = time.process_time()
        for i in range(n):
            _, q, v, f = states[i % len(states)]
            ctrl.step(i * 1e-3, q, v, f)
        return (time.process_time() - t0) / n

    def kernel(n):
        t0 = time.process_time()
        for i in range(n):
            t, q, v, f = states[i % len(states)]
            kern.vsc_step(t, q, v, f, *args)
        return (time.process_time() - t0) / n

    return step, kernel


def main() -> None:
    """Time both trees for each robot and print the medians and ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old_tree", type=Path)
    ap.add_argument("--robots", nargs="+", default=["ums2", "panda"])
    ap.add_argument("--rounds", type=int, default=25)
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    _copy_old(args.old_tree.resolve(), tmp)
    sys.path.insert(0, str(tmp))
    import vsc_force_old.bench as old_bench

    import vsc_force.bench as new_bench

    for robot in args.robots:
        new_case = new_bench.load_case(robot, tempfile.mkdtemp())
        old_case = old_bench.load_case(robot, tempfile.mkdtemp())
        ex = new_case.experiment
        floor_fn = new_bench.floor_calls(ex.robot.model, ex.coordinates.frame_id)
        qv = [(s[1], s[2]) for s in new_case.states]

        def floor(n, floor_fn=floor_fn, qv=qv):
            t0 = time.process_time()
            for i in range(n):
                floor_fn(*qv[i % len(qv)])
            return (time.process_time() - t0) / n

        timers = {"floor": floor}
        for tag, case in (("new", new_case), ("old", old_case)):
            timers[f"step_{tag}"], timers[f"kernel_{tag}"] = _timers(case)
        for fn in timers.values():
            fn(100)
        runs = {k: [] for k in timers}
        for _ in range(args.rounds):
            for k, fn in timers.items():
                runs[k].append(fn(args.calls))
        med = {k: statistics.median(v) * 1e6 for k, v in runs.items()}
        ratio = {tag: statistics.median(s / f for s, f in zip(runs[f"step_{tag}"],
                                                            runs["floor"], strict=True))
                 for tag in ("new", "old")}
        print(f"{robot}: step/floor this tree {ratio['new']:.2f}, old tree {ratio['old']:.2f}; "
              + ", ".join(f"{k} {v:.2f} us" for k, v in med.items()))


if __name__ == "__main__":
    main()
