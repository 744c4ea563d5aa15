"""The controller step's latency tail: ``vsc-force bench --latency``.

A 1 kHz loop misses a deadline on its slowest steps, not on the median one. This module
times every step of a long sequence of closed-loop samples one by one
(``time.perf_counter_ns`` around each :meth:`VscController.step`) and reports the median,
the 99th and 99.9th percentiles and the maximum, twice: with the garbage collector as it
is, and with the objects alive at the start frozen out of its reach (``gc.freeze``), so
that a collection no longer walks the whole heap.

The samples are those of the robot's built-in scenario run in closed loop (every sample of
the run, cycled with a monotonic clock until the requested count).
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

PERCENTILES = (50.0, 99.0, 99.9)
"""The reported percentiles [%]."""


def closed_loop_states(robot: str, folder: Path | str) -> tuple[object, list[tuple]]:
    """(controller, [(q, v, f)]) of every sample of the robot's scenario run."""
    from ..scenarios.experiment import build_experiment
    from ..scenarios.schema import Scenario
    from ..scenarios.simulation import simulate
    from .core import ARM_SCENARIOS, load_case

    if robot in ARM_SCENARIOS:
        experiment = build_experiment(Scenario.load(ARM_SCENARIOS[robot]))
    else:
        experiment = load_case(robot, folder, n_states=2).experiment
    a = simulate(experiment, analyse=False).arrays
    states = [(a["q"][k].copy(), a["v"][k].copy(), a["f"][k].copy())
              for k in range(len(a["t"]))]
    return experiment, states


MODES = {"gc": (False, "wall"), "gc_frozen": (True, "wall"),
         "gc_frozen_cpu": (True, "cpu")}
"""Timed modes: (GC frozen, clock). ``wall`` is ``perf_counter_ns``; ``cpu`` is the
thread's CPU time (``thread_time_ns``), which leaves out the time the thread waited while
the operating system ran another process: on a shared machine the wall-clock tail is the
scheduler's, the CPU-time tail the step's own."""


def time_steps(controller, states: Sequence[tuple], steps: int, sample_time: float,
               clock_kind: str = "wall") -> np.ndarray:
    """Time of each of ``steps`` controller steps [ns] on ``clock_kind``, states cycled."""
    out = np.empty(steps, dtype=np.int64)
    n = len(states)
    calls = [(k * sample_time, *states[k % n]) for k in range(steps)]
    clock = time.perf_counter_ns if clock_kind == "wall" else time.thread_time_ns
    step = controller.step
    controller.reset()
    for k, (t, q, v, f) in enumerate(calls):
        start = clock()
        step(t, q, v, f)
        out[k] = clock() - start
    return out


def timer_cost(samples: int = 100_000, clock_kind: str = "wall") -> float:
    """Median reading of one clock pair around nothing [ns]."""
    clock = time.perf_counter_ns if clock_kind == "wall" else time.thread_time_ns
    cost = np.empty(samples, dtype=np.int64)
    for k in range(samples):
        start = clock()
        cost[k] = clock() - start
    return float(np.median(cost))


def summarize(ns: np.ndarray) -> dict:
    """p50, p99, p99.9 and max [µs] and the tail ratio p99.9 / p50 [-]."""
    us = ns / 1e3
    p50, p99, p999 = (float(np.percentile(us, p)) for p in PERCENTILES)
    return {"steps": int(us.size), "p50_us": p50, "p99_us": p99, "p99_9_us": p999,
            "max_us": float(us.max()), "p99_9_over_p50": p999 / p50,
            "over_1ms": int(np.sum(us > 1000.0))}


def measure_latency(robot: str = "panda", steps: int = 100_000, repeats: int = 3,
                    folder: Path | str | None = None) -> dict:
    """The step's latency with the GC as it is and frozen, alternated ``repeats`` times.

    Returns:
        ``{"robot", "steps", "timer_ns", "modes": {"gc": summary, "gc_frozen": summary},
        "samples": {mode: ns of the last repetition}}``; each summary holds the medians
        over the repetitions and the spread of p99.9 (min, max).
    """
    import tempfile

    with tempfile.TemporaryDirectory(prefix="vsc-force-latency-") as tmp:
        experiment, states = closed_loop_states(robot, folder or tmp)
    ctrl, ts = experiment.controller, experiment.scenario.sample_time
    time_steps(ctrl, states, min(steps, 5000), ts)  # warm-up
    runs: dict[str, list[dict]] = {mode: [] for mode in MODES}
    last: dict[str, np.ndarray] = {}
    for _ in range(repeats):
        for mode, (frozen, clock_kind) in MODES.items():
            if frozen:
                gc.collect()
                gc.freeze()
            try:
                ns = time_steps(ctrl, states, steps, ts, clock_kind)
            finally:
                if frozen:
                    gc.unfreeze()
            runs[mode].append(summarize(ns))
            last[mode] = ns
    modes = {}
    for mode, results in runs.items():
        keys = [k for k in results[0] if k != "steps"]
        modes[mode] = {"steps": steps, "repeats": repeats,
                       **{k: statistics.median(r[k] for r in results) for k in keys},
                       "p99_9_range_us": (min(r["p99_9_us"] for r in results),
                                          max(r["p99_9_us"] for r in results)),
                       "max_range_us": (min(r["max_us"] for r in results),
                                        max(r["max_us"] for r in results))}
    return {"robot": robot, "states": len(states), "steps": steps, "path": ctrl.path,
            "timer_ns": timer_cost(), "cpu_timer_ns": timer_cost(clock_kind="cpu"),
            "modes": modes, "samples": last}


def format_latency(result: dict) -> str:
    """The latency table (one row per GC mode)."""
    from .tables import Column, Table

    columns = (Column("mode", "mode", width=15, align="<"),
               Column("p50_us", "p50_us", ".2f", 9), Column("p99_us", "p99_us", ".2f", 9),
               Column("p99.9_us", "p99_9_us", ".2f", 10),
               Column("max_us", "max_us", ".0f", 9),
               Column("p99.9/p50", "p99_9_over_p50", ".2f", 11),
               Column("p99.9 range", lambda r: "{:.1f}-{:.1f}".format(*r["p99_9_range_us"]),
                      width=14),
               Column("max range", lambda r: "{:.0f}-{:.0f}".format(*r["max_range_us"]),
                      width=12),
               Column(">1ms", "over_1ms", ".0f", 6))
    table = Table(columns)
    rows = [{"mode": mode, **summary} for mode, summary in result["modes"].items()]
    head = (f"{result['robot']}: {result['steps']} steps per run ({result['path']} step, "
            f"{result['states']} closed-loop states cycled), medians of "
            f"{rows[0]['repeats']} runs; a reading costs {result['timer_ns']:.0f} ns (wall), "
            f"{result['cpu_timer_ns']:.0f} ns (cpu), included")
    return head + "\n" + table.format(rows)


def plot_latency(result: dict, path: Path | str) -> None:
    """A histogram PNG of the last run's step times, both GC modes (log counts)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    samples = result["samples"]
    low = min(float(ns.min()) for ns in samples.values()) / 1e3
    top = max(float(ns.max()) for ns in samples.values()) / 1e3
    bins = np.geomspace(0.9 * low, 1.1 * top, 160)
    for mode, ns in samples.items():
        s = result["modes"][mode]
        ax.hist(ns / 1e3, bins=bins, histtype="step", log=True,
                label=f"{mode}: p50 {s['p50_us']:.1f}, p99.9 {s['p99_9_us']:.1f}, "
                      f"max {s['max_us']:.0f} µs")
    ax.set_xscale("log")
    ax.set_xlabel("controller step [µs]")
    ax.set_ylabel("steps")
    ax.set_title(f"{result['robot']}: {result['steps']} steps per mode")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_latency(robots: Sequence[str] = ("panda",), steps: int = 100_000, repeats: int = 3,
                png: Path | str | None = None, out=None) -> list[dict]:
    """``vsc-force bench --latency``: measure, print, and plot the first robot.

    Raises:
        InvalidInput: steps < 1000 or repeats < 1.
    """
    import sys

    from ..exceptions import InvalidInput

    if steps < 1000 or repeats < 1:
        raise InvalidInput(f"--latency needs at least 1000 steps and one repeat, got "
                           f"{steps} steps and {repeats} repeats")
    out = sys.stdout if out is None else out
    results = []
    for robot in robots:
        result = measure_latency(robot, steps, repeats)
        print(format_latency(result), file=out, flush=True)
        results.append(result)
    if png and results:
        plot_latency(results[0], png)
        print(f"wrote {png}", file=out)
    return results
