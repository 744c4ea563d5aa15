"""Benchmarks of the library: ``vsc-force bench`` and the helpers of ``benchmarks/``.

- :mod:`~vsc_force.bench.core`: the robots' cases, the timers (the controller step
  against the Pinocchio floor, the plant against ABA, the closed loop's real-time factor)
  and ``vsc-force bench``'s run and table;
- :mod:`~vsc_force.bench.mujoco_cost`: the MuJoCo engine's time per sample against a
  plain ``mj_step`` loop of the same model (``mujoco_ratio``);
- :mod:`~vsc_force.bench.latency`: the step's latency tail (``vsc-force bench --latency``);
- :mod:`~vsc_force.bench.tables`: the one table printer of every benchmark.

Benchmarks measure; the tests never assert on wall time.
"""

from __future__ import annotations

from .core import (
    ARM_SCENARIOS,
    CHAIN_SIZES,
    DEFAULT_ROBOTS,
    ROW_KEYS,
    TIMER_NAMES,
    BenchResult,
    Case,
    case_timers,
    chain_fit,
    floor_calls,
    format_table,
    load_case,
    machine_info,
    measure,
    minimal_calls,
    run_bench,
)
from .tables import Column, Table

__all__ = ["ARM_SCENARIOS", "CHAIN_SIZES", "DEFAULT_ROBOTS", "ROW_KEYS", "TIMER_NAMES",
           "BenchResult", "Case", "Column", "Table", "case_timers", "chain_fit",
           "floor_calls", "format_table", "load_case", "machine_info", "measure",
           "minimal_calls", "run_bench"]
