"""The agreement required of ``friction = "contact"``: MuJoCo's own friction, the realistic sensor.

    PYTHONPATH=$PWD python benchmarks/mujoco_contact.py [--scenarios a,b] [--duration s]
        [--friction contact|explicit] [--set key=value ...] [--json out.json]

Each scenario runs on MuJoCo with ``plant.mujoco.friction = "contact"`` (its defaults: the
elliptic cone with ``cone_correction``; ``--set plant.mujoco.cone_correction=false`` for
MuJoCo's cone as it is), the sensor of the
realistic scenarios (0.3 N noise, 0.2 N bias, one sample of delay, 500 Hz bandwidth fed by
every MuJoCo step, 2 spikes/s of 500 N) and the controller's default input conditioning.
A row passes when max |e_p| ≤ 2 mm after reaching, the 50 ms moving mean of the true force
(T F of every MuJoCo step, no sensor) stays within 10 % of f_d after 0.2 s (outside
1.9 ≤ t ≤ 2.1 s on the UMS-2), the run does not diverge and |τ| stays within the URDF's
effort limits.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import numpy as np

from vsc_force.bench.tables import Column, Table
from vsc_force.exceptions import VscForceError
from vsc_force.plant.actuators import torque_limits_from_spec
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario, builtin_names

REALISTIC_SENSOR = ("plant.sensor.noise_std=0.3", "plant.sensor.bias=0.2",
                    "plant.sensor.delay_samples=1", "plant.sensor.bandwidth_hz=500.0",
                    "plant.sensor.spikes={ rate_hz = 2.0, magnitude = 500.0 }")
WINDOW = 0.05  # [s] moving mean of the true force
SETTLE = 0.2   # [s]
EXCUSED = {"ums2": (1.9, 2.1)}  # [s] the UMS-2's force reversal window


def overrides(duration: float | None = None, friction: str = "contact",
              extra: Sequence[str] = ()) -> list[str]:
    """The ``--set`` list of the acceptance runs (``friction``: plant.mujoco.friction).

    ``extra`` are further ``--set`` entries (e.g. ``plant.mujoco.cone_correction=false``).
    """
    out = ["plant.engine=mujoco", f"plant.mujoco.friction={friction}",
           'plant.contact={kind="rigid"}', *REALISTIC_SENSOR, *extra]
    return out + ([f"duration={duration}"] if duration else [])


def step_forces(result, experiment, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], true forces T F (m) [N]) of every MuJoCo step.

    ``steps`` are the world forces F (3) the plant's ``force_listener`` heard, in order;
    T is the selection of the sample each step belongs to (as the simulation forms it).
    """
    a = result.arrays
    ts = experiment.scenario.sample_time
    per = len(steps) // (len(a["t"]) - 1)
    sample = np.arange(len(steps)) // per
    hat = experiment.controller.coordinates.surfaces
    T = np.stack([experiment.force_selection.matrix(hat.jacobian(p)) for p in a["p"]])
    f = np.einsum("kij,kj->ki", T[sample], steps)
    return a["t"][sample] + (np.arange(len(steps)) % per) * ts / per, f


def acceptance(result, experiment, steps: np.ndarray) -> dict:
    """The numbers of the acceptance and whether each holds (``steps``: see step_forces)."""
    a, s = result.arrays, result.summary()
    t, f = step_forces(result, experiment, steps)
    n = max(1, round(WINDOW / (t[1] - t[0])))
    kernel = np.ones(n) / n
    mean = np.stack([np.convolve(f[:, i], kernel, "valid") for i in range(f.shape[1])],
                    axis=1)
    t_mean = t[n - 1:]  # the window ends at t
    sample = np.minimum(np.searchsorted(a["t"], t_mean), len(a["t"]) - 1)
    fd = a["f_d"][sample]
    keep = t_mean >= SETTLE
    lo, hi = EXCUSED.get(experiment.scenario.data["robot"]["model"], (np.inf, -np.inf))
    keep &= ~((t_mean >= lo) & (t_mean <= hi))
    rel = np.abs(mean[keep] - fd[keep]) / np.maximum(np.abs(fd[keep]), 1e-9)
    limits = torque_limits_from_spec("urdf", experiment.robot)
    ratio = 0.0 if limits is None else float(np.max(np.abs(a["tau"]) / limits))
    ep = s["max_abs_position_error_after_reaching"]
    out = {"max_ep_after_reaching_mm": None if ep is None else 1e3 * ep,
           "reaching_time": s["reaching_time"],
           "max_force_mean_dev": float(rel.max()) if rel.size else 0.0,
           "max_tau_over_limit": ratio,
           "lift_offs": sum(e["kind"] == "lift-off" for e in result.events),
           "max_penetration_mm": 1e3 * float(np.max(a["penetration"]))}
    out["ok_ep"] = ep is not None and ep <= 2e-3
    out["ok_force"] = out["max_force_mean_dev"] <= 0.10
    out["ok_tau"] = ratio <= 1.0 + 1e-12
    out["ok"] = bool(out["ok_ep"] and out["ok_force"] and out["ok_tau"])
    return out


def run(name: str, duration: float | None = None, friction: str = "contact",
        extra: Sequence[str] = ()) -> dict:
    """One scenario's acceptance numbers, or the error that stopped it (a divergence)."""
    from vsc_force.scenarios.simulation import simulate

    try:
        ex = build_experiment(Scenario.load(name, overrides(duration, friction, extra)))
        steps: list[np.ndarray] = []
        ex.plant.force_listener = lambda _t, F: steps.append(F.copy())
        result = simulate(ex, analyse=False)
        return acceptance(result, ex, np.array(steps))
    except VscForceError as err:
        return {"error": str(err).splitlines()[0][:200], "ok": False}


COLUMNS = (
    Column("scenario", "scenario"),
    Column("max e_p after reaching [mm]",
           lambda r: f"error: {r['error']}" if "error" in r else r["max_ep_after_reaching_mm"],
           ".3g"),
    Column("max dev. of the 50 ms mean force [%]",
           lambda r: None if "error" in r else 100 * r["max_force_mean_dev"], ".3g"),
    Column("max τ/limit", "max_tau_over_limit", ".3g"),
    Column("lift-offs", "lift_offs"),
    Column("pen. [mm]", "max_penetration_mm", ".2g"),
    Column("pass", "ok"),
)
"""The table's columns (:class:`vsc_force.bench.tables.Table`)."""


def main() -> None:
    """Print one markdown row per scenario."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(builtin_names()))
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--friction", default="contact", choices=["contact", "explicit"])
    ap.add_argument("--set", action="append", default=[], dest="extra",
                    help="a further --set entry, e.g. plant.mujoco.cone_correction=false")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    table = Table(COLUMNS, style="markdown")
    print(table.header())
    for name in args.scenarios.split(","):
        r = run(name, args.duration, args.friction, args.extra)
        rows.append({"scenario": name, **r})
        print(table.row(rows[-1]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
