"""Where the compiled controller step's time goes, call by call.

Each part of one :meth:`VscController.step` is timed alone, interleaved block by block
in one process on the thread's CPU time (a shared machine's waits for a core left out),
on the robot's closed-loop states; every part is reported as a median [µs] and as a
fraction of the Pinocchio floor timed in the same rounds:

- ``crba``, ``computeGeneralizedGravity``, ``computeCoriolisMatrix``: the three Pinocchio
  calls the step makes, one by one, and together (``pinocchio_3``);
- ``kernel``: the one compiled call (``step_entry.vsc_step_at``, five arguments) and
  ``kernel_14_args``: the same law called with the fourteen arguments the step passed
  before (Pinocchio's buffers as arrays and a tuple of four rotations): the difference is
  numba's dispatch (it unboxes every argument at every call);
- ``FastStep.step``: the Pinocchio calls, the kernel, the status check and τ's copy;
- ``controller.step``: what a user calls.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import pinocchio as pin

PARTS = ("floor", "crba", "computeGeneralizedGravity", "computeCoriolisMatrix",
         "pinocchio_3", "kernel", "kernel_14_args", "FastStep.step", "controller.step")
"""The timed parts, in the order of the table."""


def _parts(case) -> dict[str, Callable]:
    from ..kernels import step_entry, step_kernels
    from .core import floor_calls

    ctrl = case.experiment.controller
    fast = ctrl._fast
    model, data = fast._model, fast._data
    floor = floor_calls(model, ctrl.coordinates.frame_id)
    views, ipar, fpar, W = fast._views, fast._ipar, fast._fpar, fast._W
    arrays = (fast._M, fast._C, fast._g, fast._J, fast._dJ, fast._rots, fast._trans, ipar,
              fpar, W)
    sc = fast._scalars

    def kernel(t, q, v, f):
        sc[step_kernels.SC_HAS_LAST] = 0.0  # the states cycle: no time order here
        step_entry.vsc_step_at(t, q, v, f, views)

    def kernel_14(t, q, v, f):
        sc[step_kernels.SC_HAS_LAST] = 0.0
        step_kernels.vsc_step(t, q, v, f, *arrays)

    def whole(fn):
        def run(t, q, v, f):
            sc[step_kernels.SC_HAS_LAST] = 0.0
            fn(t, q, v, f)
        return run

    def pin3(t, q, v, f):
        pin.crba(model, data, q)
        pin.computeGeneralizedGravity(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, v)

    return {
        "floor": lambda t, q, v, f: floor(q, v),
        "crba": lambda t, q, v, f: pin.crba(model, data, q),
        "computeGeneralizedGravity": lambda t, q, v, f: pin.computeGeneralizedGravity(
            model, data, q),
        "computeCoriolisMatrix": lambda t, q, v, f: pin.computeCoriolisMatrix(
            model, data, q, v),
        "pinocchio_3": pin3, "kernel": kernel, "kernel_14_args": kernel_14,
        "FastStep.step": whole(fast.step), "controller.step": whole(ctrl.step),
        "empty": whole(lambda t, q, v, f: None),
    }


def step_breakdown(case, rounds: int = 21, calls: int = 1000) -> dict:
    """Medians [µs] of every part (the empty loop's cost taken off) and /floor ratios.

    Returns:
        ``{"robot", "rounds", "calls", "us": {part: µs}, "of_floor": {part: ratio},
        "spread": {part: half the interquartile range of the ratio, relative}}``.
    """
    from .core import _spread

    parts = _parts(case)
    states = [s[:4] for s in case.states]
    n = len(states)
    samples: dict[str, list[float]] = {name: [] for name in parts}
    clock = time.thread_time
    for r in range(rounds + 1):
        for name, fn in parts.items():
            start = clock()
            for k in range(calls):
                fn(*states[k % n])
            if r:
                samples[name].append((clock() - start) / calls * 1e6)
    empty = samples.pop("empty")
    net = {name: [x - e for x, e in zip(values, empty, strict=True)]
           for name, values in samples.items()}
    ratios = {name: [x / fl for x, fl in zip(values, net["floor"], strict=True)]
              for name, values in net.items()}
    return {"robot": case.robot, "rounds": rounds, "calls": calls,
            "us": {name: statistics.median(v) for name, v in net.items()},
            "of_floor": {name: statistics.median(v) for name, v in ratios.items()},
            "spread": {name: _spread(v) for name, v in ratios.items()}}


def format_breakdown(results: list[dict]) -> str:
    """A markdown table: one row per part, µs and /floor per robot."""
    from .tables import Column, Table

    columns = [Column("part", "part")]
    for res in results:
        robot = res["robot"]
        columns += [Column(f"{robot} [µs]", f"{robot}_us", ".2f"),
                    Column(f"{robot} ÷ floor", f"{robot}_ratio", ".2f",
                           spread=f"{robot}_ratio")]
    rows = []
    for part in PARTS:
        row: dict = {"part": f"`{part}`", "spread": {}}
        for res in results:
            row[f"{res['robot']}_us"] = res["us"][part]
            row[f"{res['robot']}_ratio"] = res["of_floor"][part]
            row["spread"][f"{res['robot']}_ratio"] = res["spread"][part]
        rows.append(row)
    return Table(columns, style="markdown").format(rows)
