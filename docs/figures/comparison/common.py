"""Shared by the comparison scripts: one run of a built-in scenario and its table row.

Imported by ``tune_baselines.py`` and ``compare.py`` (run them from the repository root).
"""

from __future__ import annotations

import json
from pathlib import Path

from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

HERE = Path(__file__).resolve().parent
TUNED = HERE / "tuned_gains.json"
KINDS = ("vsc", "nominal", "osc_force", "impedance")


def run(name: str, kind: str, overrides=(), nominal: bool = False,
        duration: float | None = None) -> dict:
    """Simulate a built-in scenario with a controller kind; its summary (a dict)."""
    scenario = Scenario.load(name, [f"controller.kind={kind}", *overrides])
    if nominal:
        scenario = scenario.nominal_world()
    result = simulate(build_experiment(scenario), duration=duration, analyse=False)
    return result.summary()


def tuned_overrides(name: str, kind: str) -> list[str]:
    """The overrides ``tune_baselines.py`` kept for a scenario and kind (none if untuned)."""
    if not TUNED.is_file():
        return []
    return json.loads(TUNED.read_text()).get(name, {}).get(kind, {}).get("overrides", [])
