"""One run of a campaign: build a world's experiment, simulate it, reduce it to metrics.

A run never raises: a diverged, failed or timed-out run is a row with that status. Each
worker process prepares a scenario once (the parsed document and the loaded robot, kept in
a per-thread cache keyed by the scenario text), not once per run.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import SimulationDiverged, VscForceError
from ..model.robot import Robot
from ..scenarios.approach import campaign_metrics
from ..scenarios.builders import load_base_robot
from ..scenarios.experiment import build_experiment
from ..scenarios.schema import Scenario, tomllib
from ..scenarios.simulation import simulate

STATUSES = ("ok", "diverged", "timeout", "error")
"""Run statuses: finished, the simulation diverged, over the per-run timeout, failed."""

METRICS = ("max_position_error", "rms_force_error", "rms_force_error_ratio", "min_force",
           "contact_lost", "diverged", "torque_saturation", "max_abs_torque",
           "reaching_time", "rms_true_force_error", "max_true_force_error",
           "min_true_force", "max_position_error_whole_run", "mean_desired_force",
           "rms_true_force_error_settled", "wall_time")
"""Metric columns of a run row (``max_position_error`` is max |e_p| after reaching [m];
the ``true`` force metrics are of the robot's force T F, not of the sensor's reading;
``rms_true_force_error_settled`` from ``[acceptance] force_settle_time`` on, NaN without)."""


@dataclass(frozen=True)
class ScenarioSource:
    """Where workers read the scenario from.

    Attributes:
        spec: A built-in name or the file path the user gave (also the replay's argument).
        text: The file's TOML text (None for a built-in name), so that a remote worker
            needs no copy of the file; relative paths in it resolve against ``spec``'s folder.
    """

    spec: str
    text: str | None = None

    @classmethod
    def of(cls, spec: str | os.PathLike) -> ScenarioSource:
        """The source of a built-in name or a scenario file."""
        path = Path(os.fspath(spec)).expanduser()
        if path.is_file():
            return cls(spec=os.fspath(spec), text=path.read_text(encoding="utf-8"))
        return cls(spec=os.fspath(spec))

    def load(self, overrides=()) -> Scenario:
        """The scenario with overrides, exactly as ``vsc-force run SPEC --set ...`` reads it."""
        if self.text is None:
            return Scenario.load(self.spec, overrides)
        return Scenario.from_dict(tomllib.loads(self.text), source=Path(self.spec),
                                  overrides=overrides)


@dataclass(frozen=True)
class RunTask:
    """One world to run.

    Attributes:
        source: The scenario.
        base_overrides: The campaign's overrides (the user's ``--set`` and pinned bounds).
        index: The world's index (sample i, or the search's evaluation number).
        tag: ``"sample"`` or ``"search"``.
        values: The world's parameter values.
        overrides: The world's overrides.
        timeout: Wall-time limit of the run [s] (None: none).
    """

    source: ScenarioSource
    base_overrides: tuple[str, ...]
    index: int
    tag: str
    values: tuple[float, ...]
    overrides: tuple[str, ...]
    timeout: float | None = None


class _RunTimeout(Exception):
    pass


_CACHE = threading.local()


def _robot_for(scenario: Scenario) -> Robot:
    """The scenario's base robot, loaded once per worker thread (keyed by ``[robot]``)."""
    cache = getattr(_CACHE, "robots", None)
    if cache is None:
        cache = _CACHE.robots = {}
    key = repr(sorted(scenario.data["robot"].items()))
    if key not in cache:
        cache[key] = load_base_robot(scenario.data, scenario.base_dir)
    return cache[key]


def torque_saturation(tau: np.ndarray, robot: Robot) -> float:
    """Fraction of samples with some |τ_i| above the model's effort limit [-] (NaN: none).

    The limits are the robot model's (URDF ``effort``); joints without a positive finite
    limit do not count; NaN when no joint has one.
    """
    limit = np.asarray(robot.model.effortLimit, dtype=float)
    if limit.shape != (tau.shape[1],):
        return math.nan
    has = np.isfinite(limit) & (limit > 0)
    if not np.any(has):
        return math.nan
    over = np.any(np.abs(tau[:, has]) > limit[has], axis=1)
    return float(np.mean(over))


def _nan_metrics() -> dict:
    return {"max_position_error": math.nan, "rms_force_error": math.nan,
            "rms_force_error_ratio": math.nan, "min_force": math.nan, "contact_lost": False,
            "diverged": False, "torque_saturation": math.nan, "max_abs_torque": math.nan,
            "reaching_time": math.nan, "rms_true_force_error": math.nan,
            "max_true_force_error": math.nan, "min_true_force": math.nan,
            "max_position_error_whole_run": math.nan, "mean_desired_force": math.nan,
            "rms_true_force_error_settled": math.nan}


def _num(value) -> float:
    return math.nan if value is None else float(value)


def metrics_of(summary: dict, tau: np.ndarray, robot: Robot) -> dict:
    """The campaign metrics of a run, from its ``summary.json`` document and torques."""
    mean_fd = _num(summary.get("mean_desired_force"))
    rms_f = _num(summary.get("rms_force_error"))
    out = {
        "max_position_error": _num(summary.get("max_abs_position_error_after_reaching")),
        "rms_force_error": rms_f,
        "rms_force_error_ratio": rms_f / mean_fd if mean_fd > 0 else math.nan,
        "min_force": _num(summary.get("min_force")),
        "contact_lost": bool(summary.get("contact_lost")),
        "diverged": False,
        "torque_saturation": (_num(summary["torque_saturated_fraction"])
                              if summary.get("torque_saturated_fraction") is not None
                              else torque_saturation(tau, robot)),  # τ recorded clipped
        "max_abs_torque": _num(summary.get("max_abs_torque")),
        "reaching_time": _num(summary.get("reaching_time")),
        "rms_true_force_error": _num(summary.get("rms_true_force_error")),
        "max_true_force_error": _num(summary.get("max_true_force_error")),
        "min_true_force": _num(summary.get("min_true_force")),
        "max_position_error_whole_run": _num(summary.get("max_abs_position_error")),
        "mean_desired_force": mean_fd,
        "rms_true_force_error_settled": _num(summary.get("rms_true_force_error_settled")),
    }
    if "approach_status" in summary:  # [approach]: judged from settling on
        out.update(campaign_metrics(summary))
    return out


def run_task(task: RunTask) -> dict:
    """Run one world; always returns its row (status, message, values, metrics).

    The row's keys: ``tag``, ``index``, ``status`` (one of :data:`STATUSES`), ``message``,
    ``values`` (list), ``overrides`` (list), the :data:`METRICS` and ``worker``.
    """
    start = time.perf_counter()
    row = {"tag": task.tag, "index": int(task.index), "status": "ok", "message": "",
           "values": list(task.values), "overrides": list(task.overrides)}
    metrics = _nan_metrics()

    def watch(t: float, duration: float) -> None:
        if task.timeout is not None and time.perf_counter() - start > task.timeout:
            raise _RunTimeout(f"over the per-run timeout of {task.timeout:g} s at simulated "
                              f"t = {t:.4g} s of {duration:g} s")

    try:
        scenario = task.source.load([*task.base_overrides, *task.overrides])
        experiment = build_experiment(scenario, base_robot=_robot_for(scenario))
        result = simulate(experiment, progress=watch, analyse=False)
        metrics = metrics_of(result.summary(), result.arrays["tau"], experiment.robot)
    except SimulationDiverged as err:
        row["status"], row["message"] = "diverged", str(err)
        metrics["diverged"] = True
    except _RunTimeout as err:
        row["status"], row["message"] = "timeout", str(err)
    except (VscForceError, ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
        row["status"], row["message"] = "error", f"{type(err).__name__}: {err}"
    row.update(metrics)
    row["wall_time"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row

