"""The compiled step's time against the Pinocchio floor of ``vsc-force bench``, per scenario.

    python tools/step_vs_floor.py panda_freeform panda_tilted_plane

Builds each scenario (without its [uncertainty] box), then times 7 interleaved rounds of
2000 calls of the controller step and of the floor (``vsc_force.bench.floor_calls``) at
the start state, and prints the medians and the median of the per-round ratios.
"""

import statistics
import sys
import time

import numpy as np

from vsc_force import bench
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario

for name in sys.argv[1:]:
    ex = build_experiment(Scenario.load(name, ["uncertainty={}"]))
    c = ex.controller
    floor = bench.floor_calls(c.coordinates.robot.model, c.coordinates.frame_id)
    q, v, f = ex.q0, ex.v0, np.atleast_1d(ex.f0).astype(float)
    steps, floors = [], []
    for _ in range(8):
        c.reset()
        t0 = time.perf_counter()
        for k in range(2000):
            c.step(k * 0.00125, q, v, f)
        t1 = time.perf_counter()
        for _ in range(2000):
            floor(q, v)
        t2 = time.perf_counter()
        steps.append((t1 - t0) / 2000)
        floors.append((t2 - t1) / 2000)
    steps, floors = steps[1:], floors[1:]  # the first round warms up
    ratio = statistics.median(s / f for s, f in zip(steps, floors, strict=True))
    print(f"{name}: step {1e6 * statistics.median(steps):.1f} us, floor "
          f"{1e6 * statistics.median(floors):.1f} us, step/floor {ratio:.2f} ({c.path})")
