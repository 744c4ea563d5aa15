"""Controller input conditioning and the sampling checks."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.control.conditioning import (
    ConditionedController,
    default_range,
    force_input_from_spec,
)
from vsc_force.control.sampling_checks import critical_gain
from vsc_force.exceptions import ScenarioError
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario


@pytest.fixture(scope="module")
def ums2():
    return build_experiment(Scenario.load("ums2_paper"))


def test_default_rules():
    lo, hi = default_range(np.array([20.0]), np.array([40.0]))
    assert lo.tolist() == [0.0] and hi.tolist() == [90.0]          # 2 max|f_d| + 10 N
    lo, hi = default_range(np.array([-5.0]), np.array([40.0]))
    assert lo.tolist() == [-90.0] and hi.tolist() == [90.0]
    spec = force_input_from_spec({}, 1, [20.0], [40.0], np.array([0.1]), 0.1)
    assert spec.integral_limit.tolist() == pytest.approx([1.0])      # Δ / K_f
    off = force_input_from_spec({"range": "none", "integral_limit": "none"}, 1, [20.0],
                                [40.0], np.array([0.1]), 0.1)
    assert off.range is None and off.integral_limit is None
    given = force_input_from_spec({"range": 50.0}, 1, [20.0], [40.0], np.array([0.1]), 0.1)
    assert given.range[0].tolist() == [-50.0] and given.range[1].tolist() == [50.0]


@pytest.mark.parametrize("spec, key", [
    ({"range": -1.0}, "controller.force_input.range"),
    ({"range": "auto"}, "controller.force_input.range"),
    ({"filter_hz": float("nan")}, "controller.force_input.filter_hz"),
    ({"integral_limit": [1.0, 2.0]}, "controller.force_input.integral_limit"),
    ({"conditional_integration": 1}, "controller.force_input.conditional_integration"),
    ({"ranges": 1.0}, "ranges"),
])
def test_bad_keys_are_named(spec, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        force_input_from_spec(spec, 1, [20.0], [40.0], np.array([0.1]), 0.1)


def _stage(ex, jit, **spec):
    from vsc_force.control.controller import VscController

    c = ex.controller
    ctrl = VscController(c.coordinates, c.force_selection, c.gains, c.bounds,
                         c.position_trajectory, c.force_trajectory, c.kind, jit=jit)
    limits = spec.pop("limits", None)
    s = force_input_from_spec(spec, 1, [20.0], [40.0], c.gains.Kf, c.gains.boundary_layer)
    return ConditionedController(ctrl, s, limits, ex.scenario.sample_time)


@pytest.mark.parametrize("jit", [False, None])
def test_range_clamp_and_integral_limit_on_both_paths(ums2, jit):
    stage = _stage(ums2, jit)
    q, v = ums2.q0, ums2.v0
    for k in range(200):                       # a reading stuck at 5 kN
        stage.step(k * 0.00125, q, v, np.array([5000.0]))
    assert stage.clamped == 200
    assert stage.log.e_f[0] == pytest.approx(90.0 - stage.log.f_d[0])   # law saw 90 N
    assert abs(stage.integral[0]) <= 1.0 + 1e-12                        # Δ / K_f = 1 N s
    assert abs(stage.integral[0]) == pytest.approx(1.0)
    raw = _stage(ums2, jit, range="none", integral_limit="none")
    for k in range(200):
        raw.step(k * 0.00125, q, v, np.array([5000.0]))
    assert raw.integral[0] > 1000 * 0.2                              # it winds up


@pytest.mark.parametrize("jit", [False, None])
def test_saturation_clips_and_holds_the_integral(ums2, jit):
    stage = _stage(ums2, jit, limits=np.array([50.0, 50.0]))
    q, v = ums2.q0, ums2.v0
    for k in range(50):
        tau = stage.step(k * 0.00125, q, v, np.array([10.0]))
        assert np.all(np.abs(tau) <= 50.0)
    assert stage.saturated == 50
    assert stage.integral[0] == 0.0               # conditional integration: never grew
    free = _stage(ums2, jit, limits=np.array([50.0, 50.0]), conditional_integration=False)
    for k in range(50):
        free.step(k * 0.00125, q, v, np.array([10.0]))
    assert free.integral[0] < -0.5


def test_critical_gain_matches_the_roots():
    """ρ_c(n) against the roots of z^n (z - 1) + ρ, found numerically."""
    for n in range(5):
        rho = critical_gain(n)
        for factor, inside in ((0.99, True), (1.01, False)):
            coeffs = np.zeros(n + 2)
            coeffs[0], coeffs[1] = 1.0, -1.0
            coeffs[-1] += factor * rho      # z^(n+1) - z^n + rho
            assert (np.max(np.abs(np.roots(coeffs))) < 1.0) == inside
    assert critical_gain(0) == pytest.approx(2.0) and critical_gain(1) == pytest.approx(1.0)


def test_check_warns_on_a_thin_boundary_layer_only():
    thin = build_experiment(Scenario.load("ums2_paper", ["controller.boundary_layer=0.01"]))
    warnings = thin.check().warnings
    assert any("boundary_layer" in w and "sample_time" in w for w in warnings)
    default = build_experiment(Scenario.load("ums2_paper")).check()
    assert not [w for w in default.warnings if "boundary" in w]
    assert any(n.startswith("sampling (Remark 6)") for n in default.notes)


def test_check_reports_remark_8_with_a_sensor():
    sc = ["plant.sensor={noise_std = 0.3, delay_samples = 1}"]
    report = build_experiment(Scenario.load("ums2_paper", sc)).check()
    assert any("torque noise" in n for n in report.notes)
    high = build_experiment(Scenario.load("ums2_paper", [*sc, "controller.Kf=2.0"])).check()
    assert any("controller.Kf" in w and "Remark 8" in w for w in high.warnings)


def test_a_bad_reading_is_named_and_changes_nothing(ums2):
    """The loop's stage (one compiled call before and after the step on the compiled path):
    a reading of the wrong size or type is refused with the reading named, and the
    stage's counts and ∫e_f are as before."""
    from vsc_force.exceptions import InvalidInput
    from vsc_force.scenarios.realism import build_realism

    stage = build_realism(ums2).stage
    stage.reset()
    q, v = ums2.q0, ums2.v0
    stage.step(0.0, q, v, np.array([30.0]))
    before = (stage.samples, stage.clamped, stage.controller.integral.tolist())
    for bad in (np.array([1.0, 2.0]), [1.0, 2.0], "x"):
        with pytest.raises(InvalidInput, match="force reading"):
            stage.step(0.00125, q, v, bad)
        assert (stage.samples, stage.clamped, stage.controller.integral.tolist()) == before
    assert stage.step(0.00125, q, v, [30.0]).shape == (ums2.robot.nv,)  # a list is fine
    assert stage.samples == before[0] + 1
