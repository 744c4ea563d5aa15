"""Shared by the comparison scripts: one run of a built-in scenario and its table numbers.

Imported by ``tune_baselines.py``, ``compare.py`` and ``campaigns.py`` (run them from the
repository root).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vsc_force.plant.actuators import torque_limits_from_spec
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

HERE = Path(__file__).resolve().parent
KINDS = ("vsc", "nominal", "osc_force", "impedance")
BASELINES = ("osc_force", "impedance")
GAIN_TABLE = {"osc_force": "osc", "impedance": "impedance"}
# On MuJoCo the contact is MuJoCo's own stiff one: a compliant [plant.contact] (the rigid
# engine's spring-damper wall, the realistic scenarios) is replaced by kind = "rigid", as
# the MuJoCo benchmarks do (a no-op for every other scenario).
ENGINES = {"rigid": (), "mujoco": ("plant.engine=mujoco", "plant.mujoco.friction=explicit",
                                   'plant.contact={kind="rigid"}')}
KEYS = ("max_abs_position_error", "rms_position_error", "rms_force_error",
        "max_abs_force_error", "mean_desired_force", "contact_lost",
        "torque_saturated_fraction", "max_torque_ratio")


def rule_overrides(kind: str) -> list[str]:
    """Overrides that put a baseline back on the default rule (scale c = 1)."""
    return [f"controller.{GAIN_TABLE[kind]}.scale=1.0"] if kind in GAIN_TABLE else []


def run(name: str, kind: str, overrides=(), nominal: bool = False,
        duration: float | None = None, engine: str = "rigid", natural=None) -> dict:
    """Simulate a built-in scenario with a controller kind; its summary (a dict).

    Adds ``max_torque_ratio``: max over samples and joints of |τ_j| / limit_j of the
    applied torque (the URDF effort limits when the plant has none, so that the number
    says how close to the actuators' limits the law drives the joints), and the entries of
    ``natural(experiment, result)`` when given (docs/figures/arms: tool and angle errors).
    """
    scenario = Scenario.load(name, [f"controller.kind={kind}", *ENGINES[engine], *overrides])
    if nominal:
        scenario = scenario.nominal_world()
    experiment = build_experiment(scenario)
    result = simulate(experiment, duration=duration, analyse=False)
    s = result.summary()
    limits = torque_limits_from_spec(scenario.data["plant"].get("torque_limits", "urdf"),
                                     experiment.robot)
    if limits is None:
        limits = torque_limits_from_spec("urdf", experiment.robot)
    tau = np.abs(result.arrays["tau"])
    s["max_torque_ratio"] = (None if limits is None
                             else float(np.max(tau / limits[None, :])))
    if natural is not None:
        s.update(natural(experiment, result))
    return s
