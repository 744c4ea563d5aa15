"""The baseline controllers osc_force and impedance (vsc_force.control.osc_force, .impedance).

The laws are checked against facts computed without them: Pinocchio's forward dynamics
(``pin.aba``) for the accelerations the OSC commands, the finite-difference gradient of the
spring energy for the impedance at rest, and the closed form of a critically damped error.
The scenario tests run each kind on every built-in scenario (short in CI, full under
``-m slow``) and the comparison's requirements on the nominal world.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vsc_force import Scenario, ScenarioError, build_experiment, simulate
from vsc_force.cli import main
from vsc_force.control.baselines import split_rows
from vsc_force.control.impedance import ImpedanceController
from vsc_force.control.osc_force import OscForceController
from vsc_force.scenarios.schema import builtin_names

KINDS = ("osc_force", "impedance")
FD = 1e-6


def experiment(name: str, kind: str, *overrides: str, nominal: bool = False):
    """The scenario with another kind; its [uncertainty] box (only the VSC's bounds use
    it) emptied so that the build is quick. The plant stays the uncertain one."""
    scenario = Scenario.load(name, [f"controller.kind={kind}", "uncertainty={}", *overrides])
    return build_experiment(scenario.nominal_world() if nominal else scenario)


@pytest.fixture(scope="module")
def panda_osc():
    return experiment("panda_tilted_plane", "osc_force")


def random_state(ex, rng, spread=0.05):
    q = ex.robot_hat.integrate(ex.q0, spread * rng.standard_normal(ex.robot_hat.nv))
    return q, 0.2 * rng.standard_normal(ex.robot_hat.nv)


def r_accel(ctrl, q, v, tau, f):
    """r̈ = Ĵ_q q̈ + J̇_q v with q̈ from pin.aba on the controller's model, the contact
    pushing back with λ = (T D̂ᵀ)⁻¹ f along D̂ (the joint torque Jᵀ D̂ᵀ λ, Eq. 1)."""
    st = ctrl.coordinates.evaluate(q, v, check=False)
    T = ctrl.force_selection.matrix(st.D)
    lam = np.linalg.solve(T @ st.D.T, f)
    robot = ctrl.coordinates.robot
    qdd = pin.aba(robot.model, robot.data, q, v, tau - st.terms.J.T @ (st.D.T @ lam))
    return st.Jq @ qdd + st.dJq_v, st


# ---------------------------------------------------------------------------- the laws
def test_rows_split_the_panda_into_task_and_posture(panda_osc):
    rows = split_rows(panda_osc.controller.coordinates)
    assert rows.task.tolist() == [0, 1, 2, 3, 4, 5] and rows.posture.tolist() == [6]


@pytest.mark.parametrize("name", ["panda_tilted_plane", "ums2_paper", "panda_groove"])
def test_osc_commands_the_task_and_posture_accelerations(name):
    """With the contact reacting λ*, every row of r gets its command: Φ̂ rows 0, Ψ rows
    r̈_pd - K_d ė_p - K_k e_p (posture included, through the null space)."""
    ex = experiment(name, "osc_force")
    ctrl, rng = ex.law, np.random.default_rng(1)
    g = ctrl.osc_gains
    for k in range(5):
        q, v = random_state(ex, rng)
        ctrl.reset()
        t = 0.3 * k
        f = ex.force_trajectory(t)[0] + rng.normal(size=ex.m)
        tau = ctrl.step(t, q, v, f)
        log = ctrl.log
        lam_cmd_f = log.f_d - g.force_kp * log.e_f - g.force_ki * ctrl.integral
        rdd, st = r_accel(ctrl, q, v, tau, lam_cmd_f)
        r_pd, dr_pd, ddr_pd = ex.position_trajectory(t)
        e_p, de_p = st.r[ex.m:] - r_pd, st.r_dot[ex.m:] - dr_pd
        want = np.concatenate([np.zeros(ex.m), ddr_pd - g.damping * de_p - g.stiffness * e_p])
        np.testing.assert_allclose(rdd, want, atol=1e-8 * (1 + np.abs(want).max()))


def test_osc_free_point_mass_gets_the_commanded_acceleration():
    """UMS-2 (a Cartesian point mass): no force commanded, no contact, r̈ = [0; ẍ*]."""
    ex = experiment("ums2_paper", "osc_force", "trajectory.force={kind=\"constant\", value=[0.0]}",
                    "controller.osc.force_kp=0.0")
    ctrl = ex.law
    q, v = ex.q0 + np.array([0.01, -0.02]), np.array([0.1, 0.3])
    tau = ctrl.step(0.0, q, v, np.zeros(1))
    rdd, st = r_accel(ctrl, q, v, tau, np.zeros(1))
    g = ctrl.osc_gains
    r_pd, dr_pd, ddr_pd = ex.position_trajectory(0.0)
    want = ddr_pd - g.damping * (st.r_dot[1] - dr_pd) - g.stiffness * (st.r[1] - r_pd)
    np.testing.assert_allclose(rdd, [0.0, want[0]], atol=1e-9)


@pytest.mark.parametrize("name", ["ums2_paper", "ur5_sphere", "kinova_plane"])
def test_impedance_at_rest_is_the_spring_force(name):
    """At v = 0, τ - ĝ - Ĵ_qᵀ D ṙ_d = -∂U/∂q, U = ½ Σ K_i (r_d,i - r_i)² (no posture)."""
    ex = experiment(name, "impedance")
    ctrl, rng = ex.law, np.random.default_rng(2)
    assert split_rows(ctrl.coordinates).posture.size == 0
    K = ctrl.impedance_gains.stiffness
    robot, nv = ctrl.coordinates.robot, ex.robot_hat.nv
    q, _ = random_state(ex, rng, 0.02)
    t = 0.7
    f_d = ex.force_trajectory(t)[0]
    tau = ctrl.step(t, q, np.zeros(nv), f_d)
    st = ctrl.coordinates.evaluate(q, np.zeros(nv), check=False)
    T = ctrl.force_selection.matrix(st.D)
    lam_d = np.linalg.solve(T @ st.D.T, f_d)   # constant: the surfaces' gradients are
    r_d = np.concatenate([lam_d / K[: ex.m], ex.position_trajectory(t)[0]])

    def energy(qq):
        return 0.5 * np.sum(K * (r_d - ctrl.coordinates.value(qq)) ** 2)

    grad = np.array([(energy(robot.integrate(q, FD * e)) - energy(robot.integrate(q, -FD * e)))
                     / (2 * FD) for e in np.eye(nv)])
    if name == "ur5_sphere":  # λ_d = f_d / ‖∇φ‖ = f_d: a sphere's gradient is a unit vector
        assert np.allclose(lam_d, f_d)
    # The damper pulls along the desired velocity ṙ_d = [0; ṙ_pd] even at rest.
    damper = st.Jq.T @ (ctrl.impedance_gains.damping
                        * np.concatenate([np.zeros(ex.m), ex.position_trajectory(t)[1]]))
    np.testing.assert_allclose(tau - st.terms.g - damper, -grad, rtol=1e-5,
                               atol=1e-6 * np.abs(grad).max())


def test_impedance_posture_torque_does_not_move_the_task():
    """Panda at rest, task on its set point, posture 0.05 off: with the contact pushing
    back what the Φ̂ spring pushes, r̈ is 0 on the task rows and the posture accelerates
    toward its target (the null-space torque is dynamically consistent)."""
    ex = experiment("panda_tilted_plane", "impedance")
    ctrl = ex.law
    nv, m = ex.robot_hat.nv, ex.m
    target = ctrl.coordinates.value(ex.q0)
    target[-1] += 0.05
    q, residual = ctrl.coordinates.solve(target, ex.q0)
    assert residual < 1e-10
    f_d = ex.force_trajectory(0.0)[0]
    tau = ctrl.step(0.0, q, np.zeros(nv), f_d)
    st = ctrl.coordinates.evaluate(q, np.zeros(nv), check=False)
    T = ctrl.force_selection.matrix(st.D)
    K = ctrl.impedance_gains.stiffness
    spring = np.linalg.solve(T @ st.D.T, f_d) - K[:m] * st.r[:m]   # the Φ̂ rows' push λ
    rdd, _ = r_accel(ctrl, q, np.zeros(nv), tau, T @ st.D.T @ spring)
    rows = split_rows(ctrl.coordinates)
    np.testing.assert_allclose(rdd[rows.task], 0.0, atol=1e-8)
    assert K[-1] * 0.05 > 1.0 and rdd[-1] < -1e-3


def test_default_osc_rule_is_a_critically_damped_double_pole():
    """Nominal world, e_p(0) = 0.1 m: e_p(t) = e0 (1 + ω t) e^{-ω t} with ω = K_p."""
    ex = experiment("ums2_paper_reaching", "osc_force", "controller.osc.scale=1.0",
                    nominal=True)   # the rule, not the scenario's tuned scale
    res = simulate(ex, duration=0.5, analyse=False)
    omega = float(ex.scenario.data["controller"]["Kp"][0])
    t = res.t
    closed = 0.1 * (1 + omega * t) * np.exp(-omega * t)
    # The desired motion r_pd starts at rest; the loop is exact up to the sample hold.
    assert np.max(np.abs(res.e_p[:, 0] - closed)) < 2e-3
    assert res.e_p[0, 0] == pytest.approx(0.1) and abs(res.e_p[-1, 0]) < 1e-3


def test_interface_matches_the_vsc_controller(panda_osc):
    ctrl = panda_osc.law
    assert isinstance(ctrl, OscForceController) and ctrl.kind == "osc_force"
    assert ctrl.path == "numpy" and ctrl.log is None
    f = panda_osc.force_trajectory(0.0)[0] + 1.0
    ctrl.step(0.0, panda_osc.q0, panda_osc.v0, f)
    ctrl.step(0.01, panda_osc.q0, panda_osc.v0, f)
    assert ctrl.log.e_f == pytest.approx([1.0]) and ctrl.integral == pytest.approx([0.01])
    ctrl.reset()
    assert ctrl.log is None and ctrl.integral == pytest.approx([0.0])
    imp = experiment("ums2_paper", "impedance").law
    assert isinstance(imp, ImpedanceController) and imp.kind == "impedance"


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("override, words", [
    ("controller.kind=osc", ["'osc_force'", "'impedance'", "'vsc'"]),
    ("controller.osc.stiffness=3.0", ["controller.osc", "'stiffness'", "'bandwidth'"]),
    ("controller.osc.force_ki=-1.0", ["controller.osc.force_ki", ">= 0"]),
    ("controller.impedance.stiffness=[1.0, 2.0, 3.0]", ["controller.impedance.stiffness",
                                                        "length 2"]),
    ("controller.impedance.damping_ratio=0.0", ["controller.impedance.damping_ratio", "> 0"]),
])
def test_bad_gains_are_one_line_errors(capsys, override, words):
    kind = "impedance" if "impedance" in override else "osc_force"
    with pytest.raises(ScenarioError) as err:
        experiment("ums2_paper", kind, override)
    for word in words:
        assert word in str(err.value)
    code = main(["run", "ums2_paper", "--set", f"controller.kind={kind}", "--set", override,
                 "--set", "duration=0.01", "--quiet", "--out", "/tmp/never-written"])
    out = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in out


# ---------------------------------------------------------------------------- scenarios
def run_checked(name, kind, duration=None, nominal=False):
    ex = experiment(name, kind, nominal=nominal)
    res = simulate(ex, duration=duration, analyse=False)
    for key in ("q", "v", "tau", "f", "e_p"):
        assert np.all(np.isfinite(res.arrays[key])), key
    s = res.summary()
    s["initial_position_error"] = float(np.max(np.abs(res.e_p[0])))
    return s


# The [approach] scenarios start in free space: only vsc and nominal have a free-space law.
IN_CONTACT = [n for n in builtin_names() if not n.endswith("_approach")
              and n not in ("panda_freeform", "ur5_implicit")]  # their own tests
# CI: six in-contact scenarios (every robot and surface kind), each with one of the two
# baselines, alternating; every kind on every scenario, at full length, is the slow test
# below.
_CI_SCENARIOS = ("ums2_paper", "ums2_paper_reaching", "panda_tilted_plane", "ur5_sphere",
                 "kinova_plane", "ur5_ellipsoid")
_SHORT_PAIRS = [(name, KINDS[i % len(KINDS)]) for i, name in enumerate(_CI_SCENARIOS)]


@pytest.mark.parametrize(("name", "kind"), _SHORT_PAIRS)
def test_every_kind_runs_every_scenario_short(name, kind):
    s = run_checked(name, kind, duration=0.2)
    assert s["max_abs_position_error"] < 0.05 + s["initial_position_error"]


# Every kind on every in-contact scenario with its tuned scale: the tuning keeps a scale
# only if it does not diverge on the scenario's own world (docs/comparison.md).
_FULL = [(name, kind) for name in IN_CONTACT for kind in KINDS]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "kind"), _FULL)
def test_every_kind_runs_every_scenario_full(name, kind):
    s = run_checked(name, kind)
    assert s["max_abs_position_error"] < 0.2 + s["initial_position_error"]


def assert_tracks(s):
    assert s["max_abs_position_error"] <= 1e-3
    assert s["max_abs_force_error"] <= 0.02 * s["mean_desired_force"]
    assert s["contact_lost"] is False


@pytest.mark.parametrize("name", ["ums2_paper", "panda_tilted_plane"])
def test_osc_force_tracks_on_the_nominal_world_short(name):
    assert_tracks(run_checked(name, "osc_force", duration=1.5, nominal=True))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ums2_paper", "panda_tilted_plane"])
def test_osc_force_tracks_on_the_nominal_world_full(name):
    assert_tracks(run_checked(name, "osc_force", nominal=True))
