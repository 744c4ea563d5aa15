"""Every controller kind on every plant engine, and the comparison's torque columns.

``vsc``, ``nominal``, ``osc_force`` and ``impedance`` run the built-in scenarios on the
rigid plant and on MuJoCo (``plant.mujoco.friction = "explicit"``) without diverging:
short runs of a planar and a redundant arm in CI, every scenario for its full duration
under ``-m slow``. The saturation numbers of ``docs/figures/comparison/common.py`` are
checked against the applied torques and limits recomputed here.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from vsc_force import Scenario, build_experiment, simulate
from vsc_force.scenarios.schema import builtin_names

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "docs" / "figures" / "comparison"))
from common import ENGINES, run

KINDS = ("vsc", "nominal", "osc_force", "impedance")


def run_kind(name: str, kind: str, engine: str, duration: float | None):
    """A run with the scenario's [uncertainty] emptied (only the VSC's bounds use it; the
    build is quicker) on the given engine; its summary and the result."""
    scenario = Scenario.load(name, [f"controller.kind={kind}", "uncertainty={}",
                                    *ENGINES[engine]])
    res = simulate(build_experiment(scenario), duration=duration, analyse=False)
    for key in ("q", "v", "tau", "f", "e_p", "e_f"):
        assert np.all(np.isfinite(res.arrays[key])), key
    return res.summary(), res


def assert_no_divergence(s, res, bound):
    assert res.t[-1] == pytest.approx(s["duration"])
    assert s["max_abs_position_error"] < bound + float(np.max(np.abs(res.e_p[0])))
    # The true force never pulls (the reading may: the realistic sensor's spikes and noise,
    # summary's min_force, reach -480 N on panda_realistic).
    assert float(np.min(res.arrays["f_true"])) > -1e-9 or s["contact_lost"]


# CI: the baselines on MuJoCo (the rigid engine runs every kind in test_baselines.py
# and the scenario tests; the VSC and nominal laws on MuJoCo in tests/plant/test_mujoco*.py);
# every kind on every engine and scenario at full length is the slow test below.
@pytest.mark.parametrize("engine", ["mujoco"])
@pytest.mark.parametrize("kind", ["osc_force", "impedance"])
@pytest.mark.parametrize("name", ["ums2_paper", "panda_tilted_plane"])
def test_every_kind_runs_on_every_engine_short(name, kind, engine):
    s, res = run_kind(name, kind, engine, 0.1)
    assert_no_divergence(s, res, 0.01)   # (impedance may lose contact: not a divergence)


# The freeform scenarios (a 33 s raster, an implicit surface MuJoCo has no geom for) have
# their own closed-loop tests (tests/scenarios/test_freeform_scenarios.py).
_FREEFORM = ("panda_freeform", "ur5_implicit")
_FULL = [(name, kind, engine) for name in builtin_names()
         if not name.endswith("_approach") and name not in _FREEFORM
         for kind in KINDS for engine in ENGINES]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "kind", "engine"), _FULL)
def test_every_kind_runs_every_scenario_on_every_engine_full(name, kind, engine):
    s, res = run_kind(name, kind, engine, None)
    assert_no_divergence(s, res, 0.2)


def test_torque_columns_match_the_applied_torques():
    """Generous limits: nothing saturates and max |τ|/limit is recomputed from τ. Limits
    below the gravity torque of the lift joint (20 kg x 9.8 m/s² ≈ 196 N > 150 N): it sits at
    its limit on every sample and the ratio is 1."""
    gen = run("ums2_paper", "osc_force", ["uncertainty={}", "plant.torque_limits=[600.0, 300.0]"],
              duration=0.05)
    assert gen["torque_saturated_fraction"] == 0.0
    assert 0.0 < gen["max_torque_ratio"] < 1.0
    assert gen["max_torque_ratio"] >= gen["max_abs_torque"] / 600.0
    assert gen["max_torque_ratio"] <= gen["max_abs_torque"] / 300.0
    low = run("ums2_paper", "osc_force", ["uncertainty={}", "plant.torque_limits=[150.0, 300.0]"],
              duration=0.05)
    assert low["torque_saturated_fraction"] == pytest.approx(1.0)
    assert low["max_torque_ratio"] == pytest.approx(1.0)
