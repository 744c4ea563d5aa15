"""The baselines' gains: the bandwidth scale c, and the tuned c each built-in scenario carries.

The scale is checked against the rule it multiplies (and, in closed loop, against the
closed form of a critically damped error at ω = c K_p); the TOML's tuned c against the
search that found it (``docs/figures/comparison/tuning.json``, docs/comparison.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vsc_force import Scenario, ScenarioError, build_experiment, simulate
from vsc_force.control.impedance import ImpedanceGains
from vsc_force.control.osc_force import OscGains
from vsc_force.scenarios.schema import builtin_names

TUNING = Path(__file__).resolve().parents[2] / "docs" / "figures" / "comparison" / "tuning.json"
TABLE = {"osc_force": "osc", "impedance": "impedance"}


def experiment(name: str, kind: str, *overrides: str, nominal: bool = False):
    scenario = Scenario.load(name, [f"controller.kind={kind}", "uncertainty={}", *overrides])
    return build_experiment(scenario.nominal_world() if nominal else scenario)


def test_osc_scale_multiplies_the_rule_bandwidth_and_the_force_integral():
    gains = experiment("panda_tilted_plane", "vsc").controller.gains
    rule = OscGains.from_spec({}, gains)
    c = 3.0
    scaled = OscGains.from_spec({"scale": c}, gains)
    explicit = OscGains.from_spec({"bandwidth": list(c * gains.Kp),
                                   "force_ki": c * float(np.min(gains.Kp))}, gains)
    np.testing.assert_allclose(scaled.stiffness, c**2 * rule.stiffness)
    np.testing.assert_allclose(scaled.damping, c * rule.damping)
    for a, b in ((scaled.stiffness, explicit.stiffness), (scaled.damping, explicit.damping)):
        np.testing.assert_allclose(a, b)
    assert scaled.force_ki == pytest.approx(c * rule.force_ki) == explicit.force_ki
    assert scaled.force_kp == rule.force_kp


def test_impedance_scale_multiplies_every_axis_bandwidth():
    ex = experiment("ur5_sphere", "vsc")
    args = (ex.controller.gains, ex.controller.coordinates, ex.q0)
    rule = ImpedanceGains.from_spec({}, *args)
    scaled = ImpedanceGains.from_spec({"scale": 2.5}, *args)
    np.testing.assert_allclose(scaled.stiffness, 2.5**2 * rule.stiffness)
    np.testing.assert_allclose(scaled.damping, 2.5 * rule.damping)


@pytest.mark.parametrize("kind", ["osc_force", "impedance"])
def test_bad_scale_is_a_named_error(kind):
    with pytest.raises(ScenarioError, match=rf"controller\.{TABLE[kind]}\.scale.*> 0"):
        experiment("ums2_paper", kind, f"controller.{TABLE[kind]}.scale=0.0")


def test_scaled_osc_is_a_critically_damped_double_pole_at_c_kp():
    """Nominal world, e_p(0) = 0.1 m, c = 2: e_p(t) = e0 (1 + ω t) e^{-ω t}, ω = 2 K_p."""
    ex = experiment("ums2_paper_reaching", "osc_force", "controller.osc.scale=2.0",
                    "plant.torque_limits=\"none\"", nominal=True)  # ω² e0 m: 1.6 kN
    res = simulate(ex, duration=0.3, analyse=False)
    omega = 2.0 * float(ex.scenario.data["controller"]["Kp"][0])
    closed = 0.1 * (1 + omega * res.t) * np.exp(-omega * res.t)
    assert np.max(np.abs(res.e_p[:, 0] - closed)) < 2e-3
    # ... and not the rule's: at t = 0.1 s the two closed forms differ by 15 mm.
    rule = 0.1 * (1 + 20.0 * res.t) * np.exp(-20.0 * res.t)
    assert np.max(np.abs(res.e_p[:, 0] - rule)) > 1e-2


@pytest.mark.parametrize("name", builtin_names())
def test_each_builtin_scenario_carries_the_scale_its_search_kept(name):
    """The TOML's [controller.osc] / [controller.impedance] scale is the search's kept c
    (a scenario the search has not covered stays on the rule: no scale); the kept c keeps
    the gain margin (c and 2 c finite on the nominal world, neither held by the torque
    limits), did not
    diverge on the scenario's own world, its cost is within 10 % of the best such c, and
    ``best_inside`` says whether that best c is bracketed."""
    tuning = json.loads(TUNING.read_text()).get(name)
    ctrl = Scenario.load(name).data["controller"]
    for kind, table in TABLE.items():
        if tuning is None:
            assert "scale" not in ctrl.get(table, {}), (name, kind)
            continue
        entry = tuning[kind]
        kept = entry["kept_scale"]
        assert ctrl[table]["scale"] == kept, (name, kind)
        costs = {float(c): (np.inf if v is None else v) for c, v in entry["costs"].items()}
        fragile = {float(c) for c, bad in entry["own_world_diverged"].items() if bad}
        held = {float(c) for c in entry["held"]}   # > 50 % of the samples at a torque limit
        assert held == {c for c, r in entry["runs"].items()
                        if r.get("torque_saturated_fraction", 0.0) > 0.5 for c in [float(c)]}
        stable = {c for c, v in costs.items() if np.isfinite(v) and c not in held}
        ok = {c: v for c, v in costs.items() if c not in fragile and c in stable
              and 2.0 * c in stable}
        assert kept in ok, (name, kind)
        assert entry["own_world_diverged"][f"{kept:g}"] is False
        own = entry["own_world_runs"][f"{kept:g}"]
        assert own["max_abs_position_error"] < 0.2 + own["initial_position_error"]
        assert ok[kept] <= 1.1 * min(ok.values())
        assert entry["best_inside"] == (min(costs) < min(ok, key=ok.get) < max(costs))
