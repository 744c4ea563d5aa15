"""The VSC law (Eqs. 21-25, Remark 6): fast path against the literal reference."""

from __future__ import annotations

import numpy as np
import pytest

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
from vsc_force.control.bounds import RobustBounds
from vsc_force.control.controller import Gains, VscController, reference_torque
from vsc_force.exceptions import AssumptionViolated, InvalidInput, SingularJacobian
from vsc_force.model.trajectories import Constant, Cosine

BOUNDS = RobustBounds(delta_M=5.49, delta_C=0.3, delta_g=19.6, delta_B=0.232, delta_F=19.6,
                      gamma=0.3)


def ums2_controller(kind="vsc", boundary_layer=0.1):
    robot = Robot.load("ums2", gravity=[0, -9.8, 0]).with_link_masses({"arm": 8.0})
    coords = ConstraintCoordinates(robot, "tool", SurfaceStack([Plane([0, 0, 0], [1, -0.1, 0])]),
                                   [PositionCoordinate([0, 1, 0])])
    gains = Gains.build(1, 2, [0.1], [20.0], [10.0, 10.0], 1.0, boundary_layer)
    return VscController(coords, ForceSelection.along([1, 0, 0]), gains, BOUNDS,
                         Cosine([0.3], [-0.3], np.pi / 2), Cosine([30.0], [10.0], np.pi),
                         kind=kind)


def panda_controller(kind="vsc"):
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
                         Constant([20.0]), kind=kind), q


@pytest.mark.parametrize("kind", ["vsc", "nominal", "none"])
def test_ums2_step_matches_literal_equations(kind):
    ctrl = ums2_controller(kind)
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
def test_panda_step_matches_literal_equations(kind):
    ctrl, q0 = panda_controller(kind)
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


def test_nominal_differs_from_vsc_by_the_switching_term():
    vsc, nominal = ums2_controller("vsc"), ums2_controller("nominal")
    q, v, f = np.array([0.2, 0.02]), np.array([0.3, 0.1]), np.array([35.0])
    tau_v, tau_n = vsc.step(0.3, q, v, f), nominal.step(0.3, q, v, f)
    eps = vsc.log.eps
    assert eps > BOUNDS.delta_g / (1 - BOUNDS.gamma)
    state = vsc.coordinates.evaluate(q, v)
    expected = -eps * state.Jq.T @ vsc.switching_unit(vsc.log.s)
    assert np.allclose(tau_v - tau_n, expected, atol=1e-9)


def test_boundary_layer_is_continuous_at_delta():
    ctrl = ums2_controller(boundary_layer=0.1)
    direction = np.array([0.6, -0.8])
    inside = ctrl.switching_unit(direction * (0.1 - 1e-12))
    outside = ctrl.switching_unit(direction * (0.1 + 1e-12))
    assert np.allclose(inside, outside, atol=1e-10)
    assert np.allclose(ctrl.switching_unit(direction * 0.05), direction * 0.5)
    assert np.allclose(ctrl.switching_unit(direction * 3.0), direction)


def test_integral_accumulates_trapezoid_and_resets():
    ctrl = ums2_controller()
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
    with pytest.raises(InvalidInput, match="Ks must be positive"):
        Gains.build(1, 2, [0.1], [20.0], [10.0, -1.0], 1.0, 0.1)
    with pytest.raises(AssumptionViolated, match=r"Eq\. \(20\)"):
        RobustBounds(gamma=1.0).check()
    ctrl = ums2_controller()
    with pytest.raises(InvalidInput, match="m = 1"):
        ctrl.step(0.0, np.zeros(2), np.zeros(2), np.array([1.0, 2.0]))
    with pytest.raises(InvalidInput, match="kind"):
        VscController(ctrl.coordinates, ctrl.force_selection, ctrl.gains, BOUNDS,
                      ctrl.position_trajectory, ctrl.force_trajectory, kind="pid")


@pytest.mark.parametrize("jit", [None, False])
def test_bad_state_gives_clear_errors_not_nan(jit):
    base = ums2_controller()
    ctrl = VscController(base.coordinates, base.force_selection, base.gains, BOUNDS,
                         base.position_trajectory, base.force_trajectory, jit=jit)
    q, v, f = np.array([0.1, 0.0]), np.zeros(2), np.array([30.0])
    with pytest.raises(InvalidInput, match="q must have length nq = 2"):
        ctrl.step(0.0, np.zeros(3), v, f)
    with pytest.raises(InvalidInput, match="v must have length nv = 2"):
        ctrl.step(0.0, q, np.zeros(1), f)
    with pytest.raises(InvalidInput, match="v must be finite"):
        ctrl.step(0.0, q, np.array([np.nan, 0.0]), f)
    with pytest.raises(InvalidInput, match="force reading f must be finite"):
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
