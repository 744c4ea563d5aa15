"""Constraint coordinates r = [Φ(p(q)); Ψ(q)] and J_q (Eqs. 6-8, 45).

J_q and J̇_q q̇ are checked against central finite differences taken along
``pin.integrate`` on the UMS-2, the Panda, the UR5 and the Kinova (nq = 9 ≠ nv = 6), with
planes, spheres, cylinders and two planes (m = 2) through the contact point.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from support.cases import (
    CASES,
    SURFACE_KINDS,
    fd_along,
    fd_jacobian,
    random_configuration,
    random_coordinate_states,
    rel_err,
    robot_of,
    ums2_state_on_wall,
    ums2_wall,
)

from vsc_force import (
    ConstraintCoordinates,
    JointCoordinate,
    Plane,
    PositionCoordinate,
    RpyCoordinate,
    SurfaceStack,
    VscForceError,
)
from vsc_force.exceptions import (
    InvalidCoordinates,
    InvalidInput,
    SingularJacobian,
    UnknownFrame,
    UnknownJoint,
)
from vsc_force.model.coordinates import coordinate_from_spec

ALPHAS = (-0.2, 0.0, 0.3)


def ums2_coordinates(ums2, alpha: float) -> ConstraintCoordinates:
    """r = [x - α y, y] of Eq. (45): the wall and Ψ = y."""
    return ConstraintCoordinates(ums2, "tool", SurfaceStack([ums2_wall(alpha)]),
                                 [PositionCoordinate([0.0, 1.0, 0.0])])


# ---------------------------------------------------------------------------- UMS-2, Eq. 45
@pytest.mark.parametrize("alpha", ALPHAS)
def test_ums2_coordinates_match_eq45(ums2, alpha):
    coords = ums2_coordinates(ums2, alpha)
    for y, x, y_dot, x_dot in [(0.2, 0.5, 0.3, -0.1), (-0.4, 0.1, -0.7, 0.2)]:
        q, v = np.array([y, x]), np.array([y_dot, x_dot])
        s = coords.evaluate(q, v)
        np.testing.assert_allclose(s.r, [x - alpha * y, y], rtol=1e-12, atol=1e-12)
        # J_q = [[1, -α], [0, 1]] J(q) with J = [[0, 1], [1, 0]].
        np.testing.assert_allclose(s.Jq, [[-alpha, 1.0], [1.0, 0.0]], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(s.r_dot, [x_dot - alpha * y_dot, y_dot], atol=1e-12)
        np.testing.assert_allclose(s.dJq, np.zeros((2, 2)), atol=1e-12)
        np.testing.assert_allclose(s.dJq_v, np.zeros(2), atol=1e-12)
        assert s.m == 1
        np.testing.assert_allclose(s.phi, [x - alpha * y], atol=1e-12)
        np.testing.assert_allclose(s.psi, [y], atol=1e-12)


def test_ums2_state_on_wall_has_zero_constraint_coordinate(ums2):
    coords = ums2_coordinates(ums2, 0.3)
    q, v = ums2_state_on_wall(0.3, y=0.25, y_dot=-0.4)
    s = coords.evaluate(q, v)
    np.testing.assert_allclose(s.r, [0.0, 0.25], atol=1e-15)
    np.testing.assert_allclose(s.r_dot, [0.0, -0.4], atol=1e-15)


# ---------------------------------------------------------------------------- all robots
@pytest.mark.parametrize("kind", SURFACE_KINDS)
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_Jq_and_dJq_match_fd_along_the_manifold(request, case, kind):
    robot = robot_of(request, case)
    for coords, q, v in random_coordinate_states(robot, case, kind, seed=SURFACE_KINDS.index(kind)):
        s = coords.evaluate(q, v)
        assert np.linalg.norm(s.phi) < 1e-9  # the surfaces pass through p(q)
        Jq_fd = fd_jacobian(robot, coords.value, q, wrap_angles=True)
        assert rel_err(s.Jq, Jq_fd) <= 1e-6, (case.id, kind)
        dJq_fd = fd_along(robot, lambda qq, c=coords, v=v: c.evaluate(qq, v, check=False).Jq,
                          q, v)
        assert rel_err(s.dJq_v, dJq_fd @ v) <= 1e-6, (case.id, kind)
        assert rel_err(s.dJq, dJq_fd) <= 1e-6, (case.id, kind)
        np.testing.assert_allclose(s.r_dot, s.Jq @ v, atol=1e-12)
        np.testing.assert_allclose(s.dJq_v, s.dJq @ v, atol=1e-12)
        # ṙ really is the rate of r along the motion.
        r_rate = fd_along(robot, coords.value, q, v, wrap_angles=True)
        assert rel_err(s.r_dot, r_rate) <= 1e-6


def test_rpy_of_another_frame_matches_fd(panda):
    # Orientation of panda_link7 (not the contact frame) via the on-demand angular path.
    rng = np.random.default_rng(3)
    q = random_configuration(panda, 3)
    p = panda.frame_position(q, "panda_hand_tcp")
    coords = ConstraintCoordinates(
        panda, "panda_hand_tcp", SurfaceStack([Plane(point=p, normal=[0.0, 0.0, 1.0])]),
        [PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0])]
        + [RpyCoordinate(a, frame="panda_link7") for a in ("roll", "pitch", "yaw")]
        + [JointCoordinate("panda_joint3")])
    v = rng.normal(size=panda.nv)
    s = coords.evaluate(q, v)
    assert rel_err(s.Jq, fd_jacobian(panda, coords.value, q, wrap_angles=True)) <= 1e-6
    dJq = fd_along(panda, lambda qq: coords.evaluate(qq, v, check=False).Jq, q, v)
    assert rel_err(s.dJq, dJq) <= 1e-6
    assert coords.labels()[4] == "pitch of panda_link7"


def test_joint_coordinate_reads_angles_of_continuous_joints(kinova):
    q = kinova.configuration({"j2s6s200_joint_4": 2.9, "j2s6s200_joint_5": 1.1,
                              "j2s6s200_joint_6": -3.0})
    p = kinova.frame_position(q, "j2s6s200_end_effector")
    coords = ConstraintCoordinates(
        kinova, "j2s6s200_end_effector", SurfaceStack([Plane(point=p, normal=[0, 0, 1])]),
        [PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0])]
        + [JointCoordinate(f"j2s6s200_joint_{i}") for i in (4, 5, 6)])
    np.testing.assert_allclose(coords.value(q)[3:], [2.9, 1.1, -3.0], atol=1e-12)
    assert coords.labels() == ["phi_0", "position along [1.0, 0.0, 0.0]",
                               "position along [0.0, 1.0, 0.0]", "joint j2s6s200_joint_4",
                               "joint j2s6s200_joint_5", "joint j2s6s200_joint_6"]


def test_solve_projects_onto_the_surface(ums2, panda):
    coords = ums2_coordinates(ums2, 0.3)
    q, residual = coords.solve(np.array([0.0, 0.4]), np.array([0.0, 0.0]))
    assert residual < 1e-12
    np.testing.assert_allclose(q, [0.4, 0.12], atol=1e-12)
    # Only the constraint row on the Panda: the minimal-norm correction.
    q0 = random_configuration(panda, 5)
    p = panda.frame_position(q0, "panda_hand_tcp")
    wall = SurfaceStack([Plane(point=p + np.array([0.0, 0.0, 0.05]), normal=[0, 0, 1])])
    psi = ([PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0])]
           + [RpyCoordinate(a) for a in ("roll", "pitch", "yaw")]
           + [JointCoordinate("panda_joint3")])
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", wall, psi)
    q, residual = coords.solve(np.zeros(7), q0, rows=[0])
    assert residual < 1e-12
    assert panda.frame_position(q, "panda_hand_tcp")[2] == pytest.approx(p[2] + 0.05)


def test_with_surfaces_keeps_psi(ums2):
    true = ums2_coordinates(ums2, 0.3)
    estimate = true.with_surfaces(SurfaceStack([ums2_wall(0.0)]),
                                  robot=ums2.with_link_masses({"arm": 8.0}))
    q = np.array([0.2, 0.5])
    np.testing.assert_allclose(estimate.value(q), [0.5, 0.2])
    np.testing.assert_allclose(true.value(q), [0.5 - 0.06, 0.2])


def test_one_psi_list_serves_two_contact_frames(panda):
    # Binding must not leak from one ConstraintCoordinates into another.
    q = random_configuration(panda, 8)
    wall = SurfaceStack([Plane(point=[0, 0, 0], normal=[0, 0, 1])])
    psi = ([PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0])]
           + [RpyCoordinate(a) for a in ("roll", "pitch", "yaw")]
           + [JointCoordinate("panda_joint3")])
    at_tcp = ConstraintCoordinates(panda, "panda_hand_tcp", wall, psi)
    at_link5 = ConstraintCoordinates(panda, "panda_link5", wall, psi)
    for coords, frame in ((at_tcp, "panda_hand_tcp"), (at_link5, "panda_link5")):
        rpy = pin.rpy.matrixToRpy(panda.frame_placement(q, frame).rotation)
        np.testing.assert_allclose(coords.value(q)[3:6], rpy, atol=1e-12)


def test_coordinate_specs_round_trip():
    for c in (JointCoordinate("lift"), PositionCoordinate([0, 2.0, 0], origin=[1, 0, 0]),
              RpyCoordinate("yaw", frame="tool"), RpyCoordinate("roll")):
        again = coordinate_from_spec(c.spec())
        assert type(again) is type(c) and again.spec() == c.spec()


# ---------------------------------------------------------------------------- bad input
def test_wrong_number_of_psi_components_states_nv_m_and_count(panda):
    wall = SurfaceStack([Plane(point=[0, 0, 0], normal=[0, 0, 1])])
    with pytest.raises(InvalidCoordinates) as err:
        ConstraintCoordinates(panda, "panda_hand_tcp", wall,
                              [PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0])])
    assert isinstance(err.value, VscForceError)
    message = str(err.value)
    assert "nv = 7" in message and "1 surface" in message
    assert "nv - m = 7 - 1 = 6" in message and "got 2" in message


@pytest.mark.parametrize("normal, psi", [
    # Ψ = the position along the wall's own normal: r_p duplicates r_f.
    ([1.0, -0.3, 0.0], PositionCoordinate([1.0, -0.3, 0.0])),
    # The wall x = 0 is reach = q2 = 0, and Ψ = q2 again.
    ([1.0, 0.0, 0.0], JointCoordinate("reach")),
], ids=["position-along-normal", "joint-duplicates-phi"])
def test_singular_Jq_is_refused(ums2, normal, psi):
    coords = ConstraintCoordinates(ums2, "tool",
                                   SurfaceStack([Plane(point=[0, 0, 0], normal=normal)]), [psi])
    q = np.array([0.1, 0.03])
    with pytest.raises(SingularJacobian) as err:
        coords.evaluate(q, np.zeros(2))
    assert isinstance(err.value, VscForceError)
    assert err.value.condition_number > coords.max_condition
    assert "condition number" in str(err.value) and "0.1, 0.03" in str(err.value)
    coords.evaluate(q, np.zeros(2), check=False)  # asked not to check: no error


def test_unknown_contact_frame_lists_the_frames(ums2):
    with pytest.raises(UnknownFrame) as err:
        ConstraintCoordinates(ums2, "gripper", SurfaceStack([ums2_wall(0.3)]),
                              [PositionCoordinate([0, 1, 0])])
    assert "'gripper'" in str(err.value) and "'tool'" in str(err.value)


def test_unknown_psi_names_are_refused(ums2):
    wall = SurfaceStack([ums2_wall(0.3)])
    with pytest.raises(UnknownJoint, match=r"'elbow'.*'lift', 'reach'"):
        ConstraintCoordinates(ums2, "tool", wall, [JointCoordinate("elbow")])
    with pytest.raises(UnknownFrame, match=r"'wrist'"):
        ConstraintCoordinates(ums2, "tool", wall, [RpyCoordinate("yaw", frame="wrist")])
    with pytest.raises(InvalidCoordinates, match=r"'twist'") as err:
        ConstraintCoordinates(ums2, "tool", wall, [RpyCoordinate("twist")])
    assert "'roll', 'pitch', 'yaw'" in str(err.value)
    with pytest.raises(InvalidCoordinates, match=r"direction"):
        ConstraintCoordinates(ums2, "tool", wall, [PositionCoordinate([0, 0, 0])])
    with pytest.raises(InvalidInput, match=r"max_condition"):
        ConstraintCoordinates(ums2, "tool", wall, [PositionCoordinate([0, 1, 0])],
                              max_condition=1.0)


def test_coordinate_spec_errors_list_the_alternatives():
    with pytest.raises(InvalidCoordinates) as err:
        coordinate_from_spec({"kind": "angle"})
    assert "'angle'" in str(err.value)
    assert all(f"'{k}'" in str(err.value) for k in ("joint", "position", "rpy"))
    with pytest.raises(InvalidCoordinates, match=r"unknown key 'axis'.*'direction', 'origin'"):
        coordinate_from_spec({"kind": "position", "axis": [0, 1, 0]})
    with pytest.raises(InvalidCoordinates, match=r"missing key 'joint'"):
        coordinate_from_spec({"kind": "joint"})
    with pytest.raises(InvalidCoordinates, match=r"\['rpy'\]"):
        coordinate_from_spec({"kind": ["rpy"]})
