"""The realism layer: the paper unchanged by default, spikes survived, realistic worlds."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.exceptions import ScenarioError
from vsc_force.kernels.jit import jit_available
from vsc_force.model.robot import Robot
from vsc_force.plant.actuators import JointLimits, torque_limits_from_spec
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

SPIKES = "plant.sensor={spikes = {rate_hz = 5.0, magnitude = 5000.0}}"   # 20 in 4 s


def _run(name, overrides=()):
    return simulate(build_experiment(Scenario.load(name, list(overrides))), analyse=False)


def test_defaults_change_nothing_on_the_paper_run():
    r = _run("ums2_paper", ["duration=0.5"])
    s = r.summary()
    assert np.array_equal(r.f[1:], r.f_true[1:])          # an ideal sensor
    assert not np.any(r.penetration)
    assert s["torque_saturated_fraction"] == 0.0 and s["force_input_clamped"] == 0
    assert s["joint_limit_violations"]["count"] == 0
    limits = np.array([600.0, 300.0])                      # robots/ums2.urdf
    assert np.all(np.abs(r.tau) < 0.5 * limits)


def _acceptance_spikes(r, n_min):
    s = r.summary()
    assert s["sensor_spikes"] >= n_min
    assert not s["contact_lost"] and np.min(r.f_true[1:]) > 0.0
    t_r = s["reaching_time"]
    ep = np.max(np.abs(r.e_p[r.t >= t_r]), axis=1)
    assert np.max(ep) <= 2e-3
    assert np.all(np.abs(r.tau) <= np.array([600.0, 300.0]))
    return s


def test_paper_run_survives_kilonewton_spikes_short():
    _acceptance_spikes(_run("ums2_paper", ["duration=1.0", SPIKES]), 2)


@pytest.mark.slow
def test_paper_run_survives_twenty_5kN_spikes():
    _acceptance_spikes(_run("ums2_paper", [SPIKES]), 12)


def _realistic(name, skip_ums2_window):
    r = _run(name)
    t, ft, fd = r.t, r.f_true, r.f_d
    late = t >= 0.1
    assert np.all(ft[late] > 0.0)
    assert np.max(np.abs(r.e_p[late])) <= 2e-3
    mask = late & ~((t >= 1.9) & (t <= 2.1)) if skip_ums2_window else late
    rms = np.sqrt(np.mean((ft[mask] - fd[mask]) ** 2))
    assert rms <= 0.05 * np.mean(np.abs(fd[mask]))
    return r


@pytest.mark.slow
def test_panda_realistic_meets_the_limits():
    r = _realistic("panda_realistic", False)
    assert np.all(np.abs(r.tau) <= np.array([87.0] * 4 + [12.0] * 3))


@pytest.mark.slow
def test_ums2_realistic_meets_the_limits():
    r = _realistic("ums2_realistic", True)
    assert np.all(np.abs(r.tau) <= np.array([600.0, 300.0]))
    assert r.summary()["force_input_held"] >= 5                 # the spikes were held


def test_ums2_realistic_meets_the_limits_short():
    """The first 0.5 s (one 500 N spike with seed 0), on the compiled compliant plant."""
    ex = build_experiment(Scenario.load("ums2_realistic", ["duration=0.5"]))
    assert ex.plant.path == ("compiled" if jit_available()[0] else "numpy")
    r = simulate(ex, analyse=False)
    late = r.t >= 0.1
    ft, fd = r.f_true[late, 0], r.f_d[late, 0]
    assert np.all(ft > 0.0) and np.max(np.abs(r.e_p[late])) <= 2e-3
    assert np.sqrt(np.mean((ft - fd) ** 2)) <= 0.05 * np.mean(fd)
    assert np.all(np.abs(r.tau) <= np.array([600.0, 300.0]))
    assert r.summary()["force_input_held"] >= 1


NO_DAMPING = "controller.force_input.damping=none"


def _force_metrics(r):
    late = r.t >= 0.1
    ft, fd = r.f_true[late, 0], r.f_d[late, 0]
    return float(np.min(ft)), float(np.sqrt(np.mean((ft - fd) ** 2)) / np.mean(fd))


def test_ums2_realistic_needs_the_controller_damping_short():
    """The light wall (ζ = 0.15) with the law's damping off: it bounces within 0.5 s.

    The damped case is ``test_ums2_realistic_meets_the_limits_short`` (same world).
    """
    ex = build_experiment(Scenario.load("ums2_realistic", ["duration=0.5", NO_DAMPING]))
    assert not ex.realism.stage.spec.damping.on
    r = simulate(ex, analyse=False)
    f_min, rms = _force_metrics(r)
    assert f_min == 0.0 and rms > 0.5                 # contact lost, rms error above 50 %


@pytest.mark.slow
def test_panda_realistic_needs_the_controller_damping():
    f_min, rms = _force_metrics(_run("panda_realistic", [NO_DAMPING]))
    assert f_min == 0.0 and rms > 0.5


@pytest.mark.parametrize("name", [
    "ums2_realistic", pytest.param("panda_realistic", marks=pytest.mark.slow)])
def test_the_realistic_scenarios_are_lightly_damped(name):
    """ζ = c / (2 √(k m_n)) ≤ 0.2 with the true mass along the true normal at the start."""
    ex = build_experiment(Scenario.load(name, ["duration=0.01"]))
    st = ex.coordinates.evaluate(ex.q0, ex.v0, check=False)
    n = st.D[0] / np.linalg.norm(st.D[0])
    m_n = 1.0 / (n @ st.terms.J @ np.linalg.solve(st.terms.M, st.terms.J.T) @ n)
    contact = ex.scenario.data["plant"]["contact"]
    zeta = contact["damping"] / (2.0 * np.sqrt(contact["stiffness"] * m_n))
    assert 0.05 <= zeta <= 0.2, zeta
    assert ex.realism.stage.spec.damping.kind == "normal_velocity"


def test_conditioning_can_be_switched_off_as_documented():
    """The override of docs/sensing.md (a boolean inside [controller.force_input])."""
    off = ('controller.force_input={range = "none", integral_limit = "none", '
           "conditional_integration = false, hold_samples = 0}")
    ex = build_experiment(Scenario.load("ums2_realistic", [off, "duration=0.01"]))
    spec = ex.realism.stage.spec
    assert spec.range is None and spec.integral_limit is None
    assert spec.conditional_integration is False and spec.hold_samples == 0
    with pytest.raises(ScenarioError, match=r"conditional_integration"):
        build_experiment(Scenario.load("ums2_realistic", [
            "controller.force_input={conditional_integration = 1}"]))


def test_torque_and_joint_limits():
    robot = Robot.load("ums2", gravity=(0.0, -9.8, 0.0))
    assert torque_limits_from_spec("urdf", robot).tolist() == [600.0, 300.0]
    assert torque_limits_from_spec("none", robot) is None
    assert torque_limits_from_spec([10.0, 20.0], robot).tolist() == [10.0, 20.0]
    for bad in ("effort", [10.0], [-1.0, 2.0]):
        with pytest.raises(ScenarioError, match=r"plant\.torque_limits"):
            torque_limits_from_spec(bad, robot)
    warn = JointLimits.build("warn", robot)
    q, v = warn.apply(0.5, np.array([1.2, 0.0]), np.array([1.0, 0.0]))
    assert q.tolist() == [1.2, 0.0] and warn.summary()["count"] == 1
    assert warn.summary()["first_joint"] == "lift" and warn.summary()["first_time"] == 0.5
    stop = JointLimits.build("enforce", robot)
    q, v = stop.apply(0.5, np.array([1.2, -1.5]), np.array([1.0, -2.0]))
    assert q.tolist() == [1.0, -1.0] and v.tolist() == [0.0, 0.0]
    with pytest.raises(ScenarioError, match=r"plant\.joint_limits"):
        JointLimits.build("stop", robot)


@pytest.mark.parametrize("override, key", [
    ("plant.torque_limits=[-1.0, 5.0]", "plant.torque_limits"),
    ("plant.joint_limits=\"stop\"", "plant.joint_limits"),
    ("plant.sensor={noise_std = nan}", "plant.sensor.noise_std"),
    ("plant.sensor={delay_samples = 0.5}", "plant.sensor.delay_samples"),
    ("plant.contact={kind = \"compliant\", stiffness = -1.0}", "plant.contact.stiffness"),
    ("controller.force_input={range = -3.0}", "controller.force_input.range"),
    ("seed=-1", "seed"),
])
def test_every_new_key_is_validated(override, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as err:
        build_experiment(Scenario.load("ums2_paper", [override]))
    assert "\n" not in str(err.value)


class _Reset:
    def reset(self):
        pass


def _conditioner(**spec):
    from vsc_force.control.conditioning import ConditionedController, force_input_from_spec

    s = force_input_from_spec(spec, 1, [20.0], [40.0], np.array([0.1]), 0.1)
    return ConditionedController(_Reset(), s, None, 0.00125)


def test_an_outlier_is_held_for_one_sample_then_clamped():
    """Range [0, 90] N: a one-sample spike reads as the last reading inside the range."""
    c = _conditioner()
    seen = [c.condition(np.array([x]))[0] for x in (30.0, 500.0, 31.0, -400.0, 32.0)]
    assert seen == [30.0, 30.0, 31.0, 31.0, 32.0]
    assert (c.clamped, c.held) == (2, 2)
    stuck = _conditioner()                      # a force really above the range: clamped
    seen = [stuck.condition(np.array([x]))[0] for x in (30.0, 500.0, 500.0, 500.0)]
    assert seen == [30.0, 30.0, 90.0, 90.0]
    two = _conditioner(hold_samples=2)
    assert [two.condition(np.array([x]))[0] for x in (30.0, 500.0, 500.0, 500.0)] == \
        [30.0, 30.0, 30.0, 90.0]
    clamp = _conditioner(hold_samples=0)        # the clamp alone
    assert [clamp.condition(np.array([x]))[0] for x in (30.0, 500.0)] == [30.0, 90.0]
    for bad in (-1, 0.5, "one"):
        with pytest.raises(ScenarioError, match=r"controller\.force_input\.hold_samples"):
            _conditioner(hold_samples=bad)
