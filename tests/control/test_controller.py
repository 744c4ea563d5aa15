"""The VSC controller (Eqs. 21-25, Remark 6) on every installed path (numpy = the literal
law of vsc_force.control.law, compiled), against an evaluation that never forms the
r-space matrices (support.vsc_reference), and its input checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.vsc_reference import reference_torque

from vsc_force import (
    ConstraintCoordinates,
    ForceSelection,
    JointCoordinate,
    Plane,
    PositionCoordinate,
    Robot,
    RpyCoordinate,
    Sphere,
    SurfaceStack,
)
from vsc_force.control import law
from vsc_force.control.bounds import RobustBounds
from vsc_force.control.controller import Gains, VscController
from vsc_force.exceptions import AssumptionViolated, InvalidInput, SingularJacobian
from vsc_force.model.trajectories import Constant, Cosine

BOUNDS = RobustBounds(delta_M=5.49, delta_C=0.3, delta_g=19.6, delta_B=0.232, delta_F=19.6,
                      gamma=0.3)


def ums2_controller(kind="vsc", boundary_layer=0.1, jit=None):
    robot = Robot.load("ums2", gravity=[0, -9.8, 0]).with_link_masses({"arm": 8.0})
    coords = ConstraintCoordinates(robot, "tool", SurfaceStack([Plane([0, 0, 0], [1, -0.1, 0])]),
                                   [PositionCoordinate([0, 1, 0])])
    gains = Gains.build(1, 2, [0.1], [20.0], [10.0, 10.0], 1.0, boundary_layer)
    ctrl = VscController(coords, ForceSelection.along([1, 0, 0]), gains, BOUNDS,
                         Cosine([0.3], [-0.3], np.pi / 2), Cosine([30.0], [10.0], np.pi),
                         kind=kind, jit=jit)
    assert jit is None or ctrl.path == ("compiled" if jit else "numpy"), ctrl.jit_reason
    return ctrl


def panda_controller(kind="vsc", jit=None):
    robot = Robot.load("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q = robot.configuration({"panda_joint2": 0.3, "panda_joint4": -2.0, "panda_joint6": 2.2,
                             "panda_joint7": 0.8})
    p = robot.frame_position(q, "panda_hand_tcp")
    surfaces = SurfaceStack([Sphere(p + np.array([0.02, -0.01, -0.3]), 0.3)])
    down = [np.pi, 0, 0]
    psi = [PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0]),
           RpyCoordinate("roll", reference=down), RpyCoordinate("pitch", reference=down),
           RpyCoordinate("yaw", reference=down), JointCoordinate("panda_joint3")]
    coords = ConstraintCoordinates(robot, "panda_hand_tcp", surfaces, psi)
    gains = Gains.build(1, 7, [0.2], [15.0] * 6, [5.0] * 7, 0.5, 0.05)
    st = coords.evaluate(q, np.zeros(7))
    traj = Cosine(st.r[1:], [0.01] * 6, 1.0)
    return VscController(coords, ForceSelection(kind="normal"), gains, BOUNDS, traj,
                         Constant([20.0]), kind=kind, jit=jit), q


@pytest.mark.parametrize("kind", ["vsc", "nominal", "none"])
def test_ums2_step_matches_literal_equations(kind, controller_jit):
    ctrl = ums2_controller(kind, jit=controller_jit)
    rng = np.random.default_rng(1)
    for k in range(30):
        t = 0.05 * k
        q = np.array([rng.uniform(-0.4, 0.6), rng.uniform(-0.3, 0.3)])
        v = rng.normal(size=2) * 0.5
        f = np.array([rng.uniform(10, 50)])
        tau = ctrl.step(t, q, v, f)
        ref = reference_torque(ctrl, t, q, v, f, integral=ctrl.integral)
        assert np.allclose(tau, ref, rtol=1e-10, atol=1e-10 * max(1, np.abs(ref).max()))
        if kind == "none":
            assert not np.any(tau)


@pytest.mark.parametrize("kind", ["vsc", "nominal"])
def test_panda_step_matches_literal_equations(kind, controller_jit):
    ctrl, q0 = panda_controller(kind, jit=controller_jit)
    robot = ctrl.coordinates.robot
    rng = np.random.default_rng(2)
    for k in range(20):
        q = robot.integrate(q0, 0.05 * rng.normal(size=7))
        v = 0.3 * rng.normal(size=7)
        f = np.array([rng.uniform(5, 30)])
        t = 0.01 * k
        tau = ctrl.step(t, q, v, f)
        ref = reference_torque(ctrl, t, q, v, f, integral=ctrl.integral)
        scale = max(1.0, float(np.abs(ref).max()))
        assert np.max(np.abs(tau - ref)) <= 1e-10 * scale


def test_nominal_differs_from_vsc_by_the_switching_term(controller_jit):
    vsc = ums2_controller("vsc", jit=controller_jit)
    nominal = ums2_controller("nominal", jit=controller_jit)
    q, v, f = np.array([0.2, 0.02]), np.array([0.3, 0.1]), np.array([35.0])
    tau_v, tau_n = vsc.step(0.3, q, v, f), nominal.step(0.3, q, v, f)
    eps = vsc.log.eps
    assert eps > BOUNDS.delta_g / (1 - BOUNDS.gamma)
    state = vsc.coordinates.evaluate(q, v)
    expected = -eps * state.Jq.T @ law.switching_unit(vsc.log.s, vsc.gains.boundary_layer)
    assert np.allclose(tau_v - tau_n, expected, atol=1e-9)


def test_boundary_layer_is_continuous_at_delta():
    direction = np.array([0.6, -0.8])
    inside = law.switching_unit(direction * (0.1 - 1e-12), 0.1)
    outside = law.switching_unit(direction * (0.1 + 1e-12), 0.1)
    assert np.allclose(inside, outside, atol=1e-10)
    assert np.allclose(law.switching_unit(direction * 0.05, 0.1), direction * 0.5)
    assert np.allclose(law.switching_unit(direction * 3.0, 0.1), direction)


def test_integral_accumulates_trapezoid_and_resets(controller_jit):
    ctrl = ums2_controller(jit=controller_jit)
    q, v = np.array([0.0, 0.0]), np.zeros(2)
    f_d0 = 40.0
    ctrl.step(0.0, q, v, np.array([f_d0 + 2.0]))
    assert np.allclose(ctrl.integral, 0.0)
    dt = 0.00125
    ctrl.step(dt, q, v, np.array([ctrl.force_trajectory(dt)[0][0] + 4.0]))
    assert np.allclose(ctrl.integral, 0.5 * dt * (2.0 + 4.0))
    assert np.allclose(ctrl.log.s[0], 0.1 * ctrl.integral[0])
    ctrl.reset()
    assert np.allclose(ctrl.integral, 0.0)
    ctrl.step(0.0, q, v, np.array([f_d0 + 2.0]))
    assert np.allclose(ctrl.integral, 0.0)


def test_bad_inputs():
    with pytest.raises(InvalidInput, match="Kp must have length 1"):
        Gains.build(1, 2, [0.1], [20.0, 1.0], [10.0, 10.0], 1.0, 0.1)
    with pytest.raises(InvalidInput, match="boundary_layer"):
        Gains.build(1, 2, [0.1], [20.0], [10.0, 10.0], 1.0, 0.0)
    with pytest.raises(InvalidInput, match="Ks must be > 0"):
        Gains.build(1, 2, [0.1], [20.0], [10.0, -1.0], 1.0, 0.1)
    with pytest.raises(AssumptionViolated, match=r"Eq\. \(20\)"):
        RobustBounds(gamma=1.0).check()
    ctrl = ums2_controller()
    with pytest.raises(InvalidInput, match=r"\(m = 1\) must have length 1"):
        ctrl.step(0.0, np.zeros(2), np.zeros(2), np.array([1.0, 2.0]))
    with pytest.raises(InvalidInput, match="kind"):
        VscController(ctrl.coordinates, ctrl.force_selection, ctrl.gains, BOUNDS,
                      ctrl.position_trajectory, ctrl.force_trajectory, kind="pid")


def test_bad_state_gives_clear_errors_not_nan(controller_jit):
    jit = controller_jit
    base = ums2_controller()
    ctrl = VscController(base.coordinates, base.force_selection, base.gains, BOUNDS,
                         base.position_trajectory, base.force_trajectory, jit=jit)
    q, v, f = np.array([0.1, 0.0]), np.zeros(2), np.array([30.0])
    with pytest.raises(InvalidInput, match=r"q \(nq = 2\) must have length 2"):
        ctrl.step(0.0, np.zeros(3), v, f)
    with pytest.raises(InvalidInput, match=r"v \(nv = 2\) must have length 2"):
        ctrl.step(0.0, q, np.zeros(1), f)
    with pytest.raises(InvalidInput, match=r"v \(nv = 2\) must be finite"):
        ctrl.step(0.0, q, np.array([np.nan, 0.0]), f)
    with pytest.raises(InvalidInput, match=r"force reading f \(m = 1\) must be finite"):
        ctrl.step(0.0, q, v, np.array([np.inf]))
    # A Psi along the estimated normal makes J^_q singular: a clear error, not NaN.
    robot = base.coordinates.robot
    singular = ConstraintCoordinates(robot, "tool",
                                     SurfaceStack([Plane([0, 0, 0], [1, 0, 0])]),
                                     [PositionCoordinate([1, 0, 0])])
    bad = VscController(singular, base.force_selection, base.gains, BOUNDS,
                        base.position_trajectory, base.force_trajectory, jit=jit)
    with pytest.raises(SingularJacobian, match="singular"):
        bad.step(0.0, q, v, f)


# ---------------------------------------------------------------------- step inputs
BAD_STEPS = {
    "nan t": ((math.nan, [0.1, 0.0], [0.0, 0.0], [30.0]), r"t \[s\] must be finite"),
    "string t": (("0.1", [0.1, 0.0], [0.0, 0.0], [30.0]), r"t \[s\] must be a number"),
    "bool t": ((True, [0.1, 0.0], [0.0, 0.0], [30.0]), r"t \[s\] must be a number"),
    "q of shape (1, 2)": ((0.1, [[0.1, 0.0]], [0.0, 0.0], [30.0]),
                          r"q \(nq = 2\) must be a flat list .* shape \(1, 2\)"),
    "string q": ((0.1, "ab", [0.0, 0.0], [30.0]), r"q \(nq = 2\) must be a list"),
    "nan f": ((0.1, [0.1, 0.0], [0.0, 0.0], [math.nan]), "force reading f .* finite"),
    "huge f": ((0.1, [0.1, 0.0], [0.0, 0.0], [1e300]),
               r"force reading f \(m = 1\) has an entry of magnitude 1e\+300"),
    "huge v": ((0.1, [0.1, 0.0], [1e13, 0.0], [30.0]), r"v \(nv = 2\) has an entry"),
    "inf q": ((0.1, [math.inf, 0.0], [0.0, 0.0], [30.0]), r"q \(nq = 2\) must be finite"),
    "t backwards": ((0.0, [0.1, 0.0], [0.0, 0.0], [30.0]), "before the last sample"),
}


@pytest.mark.parametrize("case", list(BAD_STEPS))
def test_a_bad_step_changes_nothing_and_the_next_valid_step_works(case, controller_jit):
    """Every bad input raises the same InvalidInput on both paths before any state
    changes: the next valid step gives what a controller that never saw it gives."""
    args, message = BAD_STEPS[case]
    ctrl, twin = ums2_controller(jit=controller_jit), ums2_controller(jit=controller_jit)
    q, v, f = np.array([0.1, 0.01]), np.array([0.2, 0.05]), np.array([31.0])
    for c in (ctrl, twin):
        c.step(0.05, q, v, f)
    with pytest.raises(InvalidInput, match=message):
        ctrl.step(*args)
    np.testing.assert_array_equal(ctrl.integral, twin.integral)
    tau, expected = ctrl.step(0.1, q, v, f), twin.step(0.1, q, v, f)
    np.testing.assert_array_equal(tau, expected)
    np.testing.assert_array_equal(ctrl.integral, twin.integral)
    assert np.all(np.isfinite(tau)) and np.all(ctrl.integral != 0.0)


def test_lists_and_integers_give_the_same_torque_on_both_paths():
    numpy_ctrl = ums2_controller(jit=False)
    others = [ums2_controller()]  # the default path (compiled when numba is installed)
    for ctrl in (numpy_ctrl, *others):
        tau_list = ctrl.step(0, [0.1, 0.01], [0.2, 0.05], [31.0])
        ctrl.reset()
        tau_array = ctrl.step(0.0, np.array([0.1, 0.01]), np.array([0.2, 0.05]),
                              np.array([31.0]))
        np.testing.assert_array_equal(tau_list, tau_array)
        ctrl.reset()
        np.testing.assert_array_equal(ctrl.step(0.0, [0.1, 0.01], [0.2, 0.05], 31.0), tau_array)
    scale = max(1.0, float(np.abs(tau_array).max()))
    difference = (numpy_ctrl.step(0.001, [0.1, 0.01], [0.2, 0.05], [31.0])
                  - others[0].step(0.001, [0.1, 0.01], [0.2, 0.05], [31.0]))
    assert np.max(np.abs(difference)) <= 1e-10 * scale


def test_a_repeated_sample_time_is_accepted_and_adds_nothing(controller_jit):
    ctrl = ums2_controller(jit=controller_jit)
    q, v = np.array([0.1, 0.01]), np.array([0.2, 0.05])
    ctrl.step(0.0, q, v, np.array([35.0]))
    ctrl.step(0.0, q, v, np.array([36.0]))  # dt = 0: the trapezoid adds 0
    np.testing.assert_array_equal(ctrl.integral, [0.0])


def test_both_paths_refuse_with_the_same_message():
    """One check in front of both implementations: the same words, not two dialects."""
    paths = [False] + ([True] if ums2_controller().path == "compiled" else [])
    for case, (args, _) in BAD_STEPS.items():
        messages = set()
        for jit in paths:
            ctrl = ums2_controller(jit=jit)
            ctrl.step(0.05, np.array([0.1, 0.01]), np.array([0.2, 0.05]), np.array([31.0]))
            with pytest.raises(InvalidInput) as err:
                ctrl.step(*args)
            messages.add(str(err.value))
        assert len(messages) == 1, (case, messages)
