"""The force-loop damping of ``controller.force_input.damping`` (control/damping.py)."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.control.conditioning import ConditionedController, force_input_from_spec
from vsc_force.control.damping import DEFAULT_HIGHPASS_HZ, damping_from_spec, rule_damping
from vsc_force.exceptions import ScenarioError
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario

KEY = "controller.force_input.damping"


@pytest.fixture(scope="module")
def ums2():
    return build_experiment(Scenario.load("ums2_paper"))


def test_off_by_default_and_the_defaults_of_each_kind():
    assert not damping_from_spec(None).on and not damping_from_spec("none").on
    nv = damping_from_spec({"kind": "normal_velocity"})
    assert nv.gain is None and nv.filter_hz == DEFAULT_HIGHPASS_HZ and nv.margin == 1.5
    fr = damping_from_spec({"kind": "force_rate", "gain": 0.002})
    assert fr.gain == 0.002 and fr.filter_hz == 0.0
    spec = force_input_from_spec({}, 1, [20.0], [40.0], np.array([0.1]), 0.1)
    assert not spec.damping.on


@pytest.mark.parametrize("spec, key", [
    ("on", KEY),
    ({"kind": "viscous"}, f"{KEY}.kind"),
    ({"kind": "normal_velocity", "gain": -1.0}, f"{KEY}.gain"),
    ({"kind": "normal_velocity", "gain": float("nan")}, f"{KEY}.gain"),
    ({"kind": "normal_velocity", "gain": "auto"}, f"{KEY}.gain"),
    ({"kind": "normal_velocity", "gain": True}, f"{KEY}.gain"),
    ({"kind": "normal_velocity", "filter_hz": -2.0}, f"{KEY}.filter_hz"),
    ({"kind": "normal_velocity", "margin": 0.0}, f"{KEY}.margin"),
    ({"kind": "force_rate"}, f"{KEY}.stiffness"),               # the rule needs k
    ({"kind": "force_rate", "stiffness": -1e6}, f"{KEY}.stiffness"),
    ({"kind": "force_rate", "kappa": 0.1}, "kappa"),
])
def test_bad_values_are_named_in_one_line(spec, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as err:
        force_input_from_spec({"damping": spec}, 1, [20.0], [40.0], np.array([0.1]), 0.1)
    assert "\n" not in str(err.value)


def test_a_bad_value_from_the_command_line_is_named():
    with pytest.raises(ScenarioError, match=r"controller\.force_input\.damping\.gain"):
        build_experiment(Scenario.load("ums2_realistic", [
            'controller.force_input={damping = {kind = "normal_velocity", gain = -5.0}}']))


def _roots(m, a, b, k, c, c_a):
    """The linearized force loop with a normal damping c_a (docs/theory.md)."""
    return np.roots([m, a * c + c_a, a * k + b * c, b * k])


def test_the_rule_is_the_routh_hurwitz_bound_with_a_margin():
    """UMS-2 numbers: m̂ = 8 kg, δ_M = 5.49, K_s = 10, ε = 159.6, Δ = 0.1, K_f = 0.1."""
    m_hat, delta_M, Kf = 8.0, 5.49, 0.1
    G = 10.0 + 159.6 / 0.1
    a, b = m_hat * Kf, Kf * G
    c1 = rule_damping([10.0], 159.6, 0.1, delta_M, [m_hat], margin=1.0)[0]
    assert c1 == pytest.approx((m_hat + delta_M) * b / a)        # σ = 1: the boundary
    m = m_hat + delta_M                                          # the heaviest true mass
    for k in (1e4, 3e5, 1e6, 1e7):                               # no wall damping: c = 0
        assert np.max(_roots(m, a, b, k, 0.0, 0.999 * c1).real) > 0.0
        assert np.max(_roots(m, a, b, k, 0.0, 1.001 * c1).real) < 0.0
        c15 = rule_damping([10.0], 159.6, 0.1, delta_M, [m_hat])[0]
        assert np.max(_roots(m, a, b, k, 0.0, c15).real) < 0.0


def test_force_rate_kappa_needs_the_stiffness_the_velocity_term_does_not():
    """κ = c/k̂ tuned for 1e6 N/m is unstable on 3e5 N/m; c_a is the same on both."""
    m, a, b, c = 10.43, 0.8, 160.6, 300.0
    c_rule = rule_damping([10.0], 159.6, 0.1, 5.49, [8.0])[0]
    kappa = c_rule / 1e6
    for k, stable in ((1e6, True), (3e5, False)):
        p = [m + kappa * c, kappa * k + a * c, a * k + b * c, b * k]
        assert (np.max(np.roots(p).real) < 0.0) == stable
        assert np.max(_roots(m, a, b, k, c, c_rule).real) < 0.0


def _stage(ex, jit, damping):
    from vsc_force.control.controller import VscController

    c = ex.controller
    ctrl = VscController(c.coordinates, c.force_selection, c.gains, c.bounds,
                         c.position_trajectory, c.force_trajectory, c.kind, jit=jit)
    s = force_input_from_spec({"damping": damping}, 1, [20.0], [40.0], c.gains.Kf,
                              c.gains.boundary_layer)
    return ConditionedController(ctrl, s, None, ex.scenario.sample_time)


@pytest.mark.parametrize("kind", ["force_rate", "normal_velocity"])
def test_the_term_is_the_formula_on_both_controller_paths(ums2, kind):
    """On the UMS-2 (x = q2 reach, D̂ = [1, 0, 0]) τ_d = [0, −κ ḟ] or [0, −c_a ẋ]."""
    from vsc_force.kernels.jit import jit_available

    spec = {"kind": kind, "gain": 0.003 if kind == "force_rate" else 2000.0, "filter_hz": 0.0}
    if kind == "normal_velocity":
        spec["slope_time"] = 0.0
    q, v = ums2.q0, np.array([0.2, -0.05])          # lift, reach [m/s]
    Ts = ums2.scenario.sample_time
    paths = [False] + ([True] if jit_available()[0] else [])
    out = []
    for jit in paths:
        plain, damped = _stage(ums2, jit, "none"), _stage(ums2, jit, spec)
        taus, eps0 = [], None
        for i, f in enumerate((40.0, 41.5, 39.0)):
            taus.append(damped.step(i * Ts, q, v, np.array([f]))
                        - plain.step(i * Ts, q, v, np.array([f])))
            eps0 = float(damped.controller.log.eps) if eps0 is None else eps0
        out.append(np.array(taus))
        if kind == "force_rate":
            expected = [[0, 0], [0, -0.003 * 1.5 / Ts], [0, 0.003 * 2.5 / Ts]]
        else:
            expected = [[0, -2000.0 * v[1]]] * 3
        np.testing.assert_allclose(out[-1], expected, atol=1e-9)
        assert damped.damping.normal_damping[0] == pytest.approx(
            rule_damping([10.0], eps0, 0.1, 5.49, [8.0])[0])      # ε of the first sample
    if len(out) == 2:
        np.testing.assert_allclose(out[0], out[1], atol=1e-9)


def test_the_velocity_term_dissipates_and_its_high_pass_forgets_a_constant_velocity(ums2):
    """Raw: vᵀτ_d = −c_a ẋ² < 0. High-passed (from rest, then a constant v): a^n c_a ẋ."""
    import math

    q, v, f = ums2.q0, np.array([0.1, 0.3]), np.array([40.0])
    Ts = ums2.scenario.sample_time
    raw = _stage(ums2, False, {"kind": "normal_velocity", "gain": 1000.0, "slope_time": 0.0})
    hp = _stage(ums2, False, {"kind": "normal_velocity", "gain": 1000.0, "filter_hz": 5.0,
                              "slope_time": 0.0})
    for stage in (raw, hp):
        stage.step(0.0, q, np.zeros(2), f)          # the first sample sets the gain
    tau_raw = raw.damping.torque(q, v, f, raw.controller)
    assert float(v @ tau_raw) == pytest.approx(-1000.0 * v[1] ** 2)
    a = math.exp(-2.0 * math.pi * 5.0 * Ts)
    seen = [hp.damping.torque(q, v, f, hp.controller)[1] for _ in range(400)]
    np.testing.assert_allclose(seen[:3], [-1000.0 * v[1] * a ** n for n in (1, 2, 3)])
    assert abs(seen[-1]) < 1e-4                      # 0.5 s: a^400 ≈ 1.5e-7


def test_the_slope_estimate_removes_sliding_along_a_tilted_wall_not_a_normal_push(ums2):
    """UMS-2, estimate x = 0, true wall x = 0.3 y: sliding has Φ̂̇ = 0.3 ẏ, learnt in τ."""
    q, f = ums2.q0, np.array([40.0])
    stage = _stage(ums2, False, {"kind": "normal_velocity", "gain": 1000.0,
                                 "slope_time": 0.05})
    stage.step(0.0, q, np.zeros(2), f)
    d = stage.damping
    slide = np.array([0.2, 0.06])                     # [lift ẏ, reach ẋ]: along x = 0.3 y
    first = d.torque(q, slide, f, stage.controller)[1]
    assert first == pytest.approx(-1000.0 * 0.06, rel=1e-3)   # Θ = 0 at the start
    for _ in range(800):                              # 1 s = 20 τ
        last = d.torque(q, slide, f, stage.controller)[1]
    assert abs(last) < 1e-6 and d.slope[0].tolist() == pytest.approx([0.0, 0.3, 0.0])
    push = d.torque(q, np.array([0.0, 0.01]), f, stage.controller)   # along n̂: u = 0
    assert push[1] == pytest.approx(-1000.0 * 0.01)


def test_check_reports_the_damping_and_warns_on_a_weak_or_strong_gain():
    from vsc_force.control.sampling_checks import sampling_notes

    ex = build_experiment(Scenario.load("ums2_realistic", ["duration=0.5"]))
    warnings, notes = sampling_notes(ex)
    assert not warnings
    (note,) = [n for n in notes if n.startswith("force-loop damping")]
    assert "c_a = [4061.9] N s/m" in note and "rho_d = c T_s/m_hat = 0.635" in note
    for gain, what in ((1000.0, "below the Routh-Hurwitz bound"), (20000.0, "too strong")):
        ex = build_experiment(Scenario.load("ums2_realistic", [
            "duration=0.5", f"controller.force_input.damping.gain={gain}"]))
        warnings, _ = sampling_notes(ex)
        assert len(warnings) == 1 and what in warnings[0]
        assert "controller.force_input.damping" in warnings[0]
    off = build_experiment(Scenario.load("ums2_realistic", ["duration=0.5",
                                                            "controller.force_input.damping=none"]))
    assert not [n for n in sampling_notes(off)[1] if n.startswith("force-loop damping")]


@pytest.mark.slow
def test_a_damped_run_is_the_same_on_both_controller_paths(monkeypatch):
    """0.25 s of ums2_realistic on the compiled and the numpy controller (and plant)."""
    from vsc_force.kernels.jit import jit_available
    from vsc_force.scenarios.simulation import simulate

    if not jit_available()[0]:
        pytest.skip("numba is not available")
    runs = []
    for flag in ("0", "1"):
        monkeypatch.setenv("VSC_FORCE_NO_JIT", flag) if flag == "1" else \
            monkeypatch.delenv("VSC_FORCE_NO_JIT", raising=False)
        ex = build_experiment(Scenario.load("ums2_realistic", ["duration=0.25"]))
        assert ex.controller.path == ("numpy" if flag == "1" else "compiled")
        runs.append(simulate(ex, analyse=False))
    np.testing.assert_allclose(runs[0].tau, runs[1].tau, rtol=0, atol=1e-6)
    np.testing.assert_allclose(runs[0].f_true, runs[1].f_true, rtol=0, atol=1e-6)
