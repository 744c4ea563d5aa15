"""Compile time of the controller's numba kernel, cold and cached.

Run as ``python benchmarks/jit_compile.py``.

Each measurement is a fresh interpreter. ``cold``: an empty numba cache directory
(``NUMBA_CACHE_DIR``, so the package's own cache is not touched): the kernel is compiled.
``cached``: the same directory again: the kernel is loaded from disk (from its
``numba-<hash>`` subdirectory, :func:`vsc_force.kernels.jit.kernel_cache_dir`). Reported [s]: the
numba import, the package import (with whatever the plant compiles on import), the
controller kernel's import (compile or load), building the ``ums2_paper`` experiment
(scenario, models, packing), its first controller step, a first 10 ms closed-loop run
(with whatever the plant compiles on first use), and the whole process.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

_CHILD = r"""
import json, time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import vsc_force as vf
from vsc_force.scenarios.experiment import build_experiment
t2 = time.perf_counter()
from vsc_force.kernels import step_kernels
step_kernels.ensure_compiled()
t3 = time.perf_counter()
ex = build_experiment(vf.Scenario.load("ums2_paper"))
t4 = time.perf_counter()
ex.controller.step(0.0, ex.q0, ex.v0, ex.f0)
t5 = time.perf_counter()
vf.simulate(ex, duration=0.01, analyse=False)
t6 = time.perf_counter()
assert ex.controller.path == "compiled", ex.controller.jit_reason
print(json.dumps({"numba_import": t1 - t0, "vsc_force_import": t2 - t1, "kernel": t3 - t2,
                  "experiment": t4 - t3, "first_step": t5 - t4, "first_run": t6 - t5}))
"""


def run_child(cache_dir: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    env.pop("VSC_FORCE_NO_JIT", None)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True,
                         text=True, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["process"] = time.perf_counter() - start
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows: dict[str, list[dict]] = {"cold": [], "cached": []}
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="vsc-force-numba-") as cache:
            rows["cold"].append(run_child(cache))
            rows["cached"].append(run_child(cache))
    keys = ("numba_import", "vsc_force_import", "kernel", "experiment", "first_step",
            "first_run", "process")
    print(f"median of {args.repeats} fresh interpreters [s]")
    print(f"{'':<8}" + "".join(f"{k:>17}" for k in keys))
    for name, runs in rows.items():
        print(f"{name:<8}" + "".join(f"{statistics.median(r[k] for r in runs):>17.3f}"
                                     for k in keys))


if __name__ == "__main__":
    main()
