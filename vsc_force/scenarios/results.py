"""Simulation results: recorded arrays, the summary, and their files.

A result directory holds ``summary.json`` (the keys of :data:`SUMMARY_KEYS` and a few
more), ``result.npz`` (the arrays of :data:`ARRAY_KEYS`, one row per controller sample,
time along axis 0, plus a few extras) and ``scenario.json`` (the scenario document as run,
so the run can be rebuilt, e.g. by the viewer).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ResultError
from .outputs import output_dir, write_atomic

ARRAY_KEYS = ("t", "q", "v", "tau", "f", "f_d", "r_p", "r_pd", "e_p", "e_f", "s", "phi", "lam")
EXTRA_ARRAY_KEYS = ("p", "F", "phi_hat", "eps", "f_d_world", "active", "f_true",
                    "penetration")
SUMMARY_KEYS = ("scenario", "duration", "sample_time", "max_abs_position_error",
                "max_abs_position_error_after_reaching", "rms_position_error",
                "max_abs_force_error", "rms_force_error", "min_force", "contact_lost",
                "events", "max_constraint_residual", "reaching_time", "reaching_time_bound",
                "contact_certificate", "bounds", "wall_time")


def json_safe(value: Any):
    """A JSON-ready copy: numpy values as Python ones, non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


@dataclass
class SimulationResult:
    """The record of one run.

    Attributes:
        arrays: Recorded arrays by name (see :data:`ARRAY_KEYS`).
        events: Contact events, as dictionaries (time, kind, constraint, ...).
        scenario: The scenario document as run.
        info: Run facts (reaching-time bound, certificates, bounds, wall time).
        boundary_layer: Δ used to detect reaching.
    """

    arrays: dict[str, np.ndarray]
    events: list[dict] = field(default_factory=list)
    scenario: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    boundary_layer: float = 0.1

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def name(self) -> str:
        """Scenario name."""
        return str(self.scenario.get("name", "scenario"))

    def reaching_time(self) -> float | None:
        """First sample time with ‖s‖ ≤ Δ (None when never reached) [s]."""
        s_norm = np.linalg.norm(self.arrays["s"], axis=1)
        inside = np.nonzero(s_norm <= self.boundary_layer)[0]
        return float(self.arrays["t"][inside[0]]) if inside.size else None

    def summary(self) -> dict:
        """The summary document (``summary.json``)."""
        a = self.arrays
        t, e_p, e_f, f = a["t"], a["e_p"], a["e_f"], a["f"]
        t_reach = self.reaching_time()
        after = t >= (t_reach if t_reach is not None else np.inf)
        ep_inf = np.max(np.abs(e_p), axis=1) if e_p.size else np.zeros(len(t))

        def rms(x, mask=None):
            x = x if mask is None else x[mask]
            return float(np.sqrt(np.mean(x**2))) if x.size else None

        mean_fd = float(np.mean(np.abs(a["f_d"])))
        out = {
            "scenario": self.name,
            "duration": float(t[-1]),
            "sample_time": float(self.scenario.get("sample_time", t[1] - t[0])),
            "max_abs_position_error": float(np.max(ep_inf)),
            "max_abs_position_error_after_reaching": (float(np.max(ep_inf[after]))
                                                      if np.any(after) else None),
            "rms_position_error": rms(e_p),
            "rms_position_error_after_reaching": rms(e_p, after) if np.any(after) else None,
            "max_abs_force_error": float(np.max(np.abs(e_f))),
            "max_abs_force_error_after_reaching": (float(np.max(np.abs(e_f[after])))
                                                   if np.any(after) else None),
            "rms_force_error": rms(e_f),
            "rms_force_error_after_reaching": rms(e_f, after) if np.any(after) else None,
            "mean_desired_force": mean_fd,
            "min_force": float(np.min(f)),
            "contact_lost": any(ev.get("kind") == "lift-off" for ev in self.events),
            "events": self.events,
            "max_constraint_residual": float(np.max(np.abs(a["phi"]))),
            "reaching_time": t_reach,
            "max_abs_torque": float(np.max(np.abs(a["tau"]))),
            "diverged": False,  # a diverged run raises SimulationDiverged: no result
        }
        if "f_true" in a:  # the robot's force T F, not the sensor's reading
            e_true = a["f_true"] - a["f_d"]
            out.update({
                "rms_true_force_error": (rms(e_true, after) if np.any(after) else None),
                "max_true_force_error": (float(np.max(np.abs(e_true[after])))
                                         if np.any(after) else None),
                "rms_true_force_error_whole_run": rms(e_true),
                "min_true_force": float(np.min(a["f_true"])),
            })
            out["rms_true_force_error_ratio"] = (
                out["rms_true_force_error"] / mean_fd
                if out["rms_true_force_error"] is not None and mean_fd > 0 else None)
            settle = float(self.scenario.get("acceptance", {}).get("force_settle_time", 0.0))
            if settle > 0:  # [acceptance] force_settle_time: the contact's loading left out
                settled = after & (t >= settle)
                out["rms_true_force_error_settled"] = (rms(e_true, settled)
                                                       if np.any(settled) else None)
        out.update(self.info)
        return json_safe(out)

    def save(self, directory: str | Path) -> Path:
        """Write ``summary.json``, ``result.npz`` and ``scenario.json`` into a directory.

        Each file is written atomically (:func:`~vsc_force.scenarios.outputs.write_atomic`).

        Raises:
            OutputError: The directory is a file, lies under a file or is not writable.
        """
        directory = output_dir(directory, "result directory")
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **self.arrays)
        write_atomic(directory / "result.npz", buffer.getvalue())
        write_atomic(directory / "summary.json", json.dumps(self.summary(), indent=2) + "\n")
        write_atomic(directory / "scenario.json",
                     json.dumps(json_safe(self.scenario), indent=2) + "\n")
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> SimulationResult:
        """Read a result directory written by :meth:`save`.

        Raises:
            ResultError: A file is missing or unreadable (names it).
        """
        directory = Path(directory)
        files = {name: directory / name for name in ("result.npz", "summary.json",
                                                     "scenario.json")}
        for name, path in files.items():
            if not path.is_file():
                raise ResultError(f"{directory}: not a result directory ({name} is missing)")
        try:
            with np.load(files["result.npz"]) as npz:
                arrays = {k: npz[k] for k in npz.files}
            summary = json.loads(files["summary.json"].read_text())
            scenario = json.loads(files["scenario.json"].read_text())
        except (OSError, ValueError) as err:
            raise ResultError(f"{directory}: unreadable result ({err})") from None
        missing = [k for k in ARRAY_KEYS if k not in arrays]
        if missing:
            raise ResultError(f"{directory}/result.npz lacks {missing}")
        info = {k: summary[k] for k in ("reaching_time_bound", "contact_certificate",
                                        "bounds", "wall_time") if k in summary}
        delta = float(scenario.get("controller", {}).get("boundary_layer", 0.1))
        return cls(arrays=arrays, events=summary.get("events", []), scenario=scenario,
                   info=info, boundary_layer=delta)
