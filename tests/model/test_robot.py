"""Robot layer: Eq. (1) terms against the paper's UMS-2 (Eq. 41) and against physics.

Independent facts used: the closed forms of Eq. (41); g = ∂U/∂q with U Pinocchio's
potential energy; ½ vᵀ M v = kinetic energy; Lagrange's C(q, v) v = Ṁ v - ½ ∂(vᵀ M v)/∂q;
Property 2 (Ṁ - 2C skew); Jacobians against finite differences along ``pin.integrate``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from support.cases import (
    PANDA_FINGERS,
    UMS2_GRAVITY,
    fd_along,
    fd_jacobian,
    random_configuration,
    random_states,
    rel_err,
)

from vsc_force import Robot, VscForceError
from vsc_force.exceptions import InvalidInput, UnknownFrame, UnknownJoint, UnknownLink, UnknownRobot
from vsc_force.model.robot import robots_dir

G = 9.8
M1 = M2 = 10.0
FRAMES = {"ums2": "tool", "panda": "panda_hand_tcp", "ur5": "tool0",
          "kinova": "j2s6s200_end_effector"}


@pytest.fixture(params=sorted(FRAMES))
def robot(request) -> Robot:
    return request.getfixturevalue(request.param)


# ---------------------------------------------------------------------------- UMS-2, Eq. 41
def test_ums2_joint_space_terms_match_eq41(ums2):
    beta1, beta2 = M2, M1 + M2
    assert ums2.joint_names == ["lift", "reach"]
    for q, v in random_states(ums2, seed=1):
        t = ums2.terms(q, v, "tool")
        np.testing.assert_allclose(t.M, np.diag([beta2, beta1]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(t.g, [beta2 * G, 0.0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(t.C, np.zeros((2, 2)), atol=1e-12)
        np.testing.assert_allclose(t.nle, t.g, atol=1e-12)
        # x = q2, y = q1: J = [[0, 1], [1, 0]] in the xy-plane, nothing along z.
        np.testing.assert_allclose(t.J, [[0, 1], [1, 0], [0, 0]], atol=1e-12)
        np.testing.assert_allclose(t.p, [q[1], q[0], 0.0], atol=1e-12)
        np.testing.assert_allclose(t.dJ, np.zeros((3, 2)), atol=1e-12)
        np.testing.assert_allclose(t.dJ_v, np.zeros(3), atol=1e-12)


def test_ums2_link_masses_are_the_papers(ums2):
    assert ums2.link_names == ["carriage", "arm"]
    assert ums2.link_mass("carriage") == M1
    assert ums2.link_mass("arm") == M2
    np.testing.assert_array_equal(ums2.gravity, UMS2_GRAVITY)


def test_ums2_with_link_masses_gives_the_estimated_betas(ums2):
    # The controller's estimate of Section 5: m2 = 8 kg, so beta = [8, 18].
    estimate = ums2.with_link_masses({"arm": 8.0})
    q, v = np.array([0.1, -0.2]), np.array([0.3, 0.4])
    t = estimate.terms(q, v, "tool")
    np.testing.assert_allclose(t.M, np.diag([18.0, 8.0]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(t.g, [18.0 * G, 0.0], rtol=1e-12, atol=1e-12)
    assert estimate.link_mass("arm") == 8.0
    # The original shares nothing mutable with the copy.
    np.testing.assert_allclose(ums2.terms(q, v, "tool").M, np.diag([20.0, 10.0]), atol=1e-12)
    np.testing.assert_array_equal(estimate.gravity, UMS2_GRAVITY)


def test_with_link_masses_scales_and_payload(ums2):
    q, v = np.zeros(2), np.zeros(2)
    scaled = ums2.with_link_masses(scales={"carriage": 1.5})
    np.testing.assert_allclose(scaled.terms(q, v, "tool").M, np.diag([25.0, 10.0]), atol=1e-12)
    loaded = ums2.with_link_masses(payload=2.0, payload_frame="tool")
    t = loaded.terms(q, v, "tool")
    np.testing.assert_allclose(t.M, np.diag([22.0, 12.0]), atol=1e-12)
    np.testing.assert_allclose(t.g, [22.0 * G, 0.0], atol=1e-12)


def test_scaling_every_link_scales_M_and_g(ur5):
    # Mass and rotational inertia scale together with the centre of mass kept, so a
    # uniform factor k multiplies M(q) and g(q) by k (revolute joints feel the inertia).
    k = 1.7
    heavy = ur5.with_link_masses(scales={link: k for link in ur5.link_names})
    for q, v in random_states(ur5, seed=9, n=3):
        t, t_heavy = ur5.terms(q, v, "tool0"), heavy.terms(q, v, "tool0")
        np.testing.assert_allclose(t_heavy.M, k * t.M, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(t_heavy.g, k * t.g, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(t_heavy.C, k * t.C, rtol=1e-12, atol=1e-12)


def test_with_link_masses_rejects_non_positive_mass_and_orphan_payload(ums2):
    with pytest.raises(InvalidInput, match=r"'arm'.*positive"):
        ums2.with_link_masses({"arm": 0.0})
    with pytest.raises(InvalidInput, match=r"payload_frame"):
        ums2.with_link_masses(payload=1.0)


# ---------------------------------------------------------------------------- all robots
def test_gravity_is_the_gradient_of_potential_energy(robot):
    for q, _ in random_states(robot, seed=2):
        zero = np.zeros(robot.nv)
        g = robot.terms(q, zero, FRAMES[robot.name]).g
        dU = fd_jacobian(robot, lambda qq, zero=zero: robot.energy(qq, zero), q)
        assert rel_err(g, dU) <= 1e-6


def test_inertia_matrix_is_spd_and_gives_kinetic_energy(robot):
    for q, v in random_states(robot, seed=3):
        M = robot.terms(q, v, FRAMES[robot.name]).M
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        kinetic = robot.energy(q, v) - robot.energy(q, np.zeros(robot.nv))
        assert 0.5 * v @ M @ v == pytest.approx(kinetic, rel=1e-10)


def test_coriolis_matrix_skew_symmetry_and_lagrange_equation(robot):
    """Property 2 and C(q, v) v = Ṁ v - ½ ∂(vᵀ M v)/∂q, with Ṁ by FD along the motion."""
    frame = FRAMES[robot.name]
    for q, v in random_states(robot, seed=4):
        t = robot.terms(q, v, frame)
        Mdot = fd_along(robot, lambda qq, v=v: robot.terms(qq, v, frame).M, q, v)
        N = Mdot - 2.0 * t.C
        scale = max(np.linalg.norm(Mdot), 2.0 * np.linalg.norm(t.C), 1e-300)
        assert np.linalg.norm(N + N.T) <= 1e-5 * scale
        quad = fd_jacobian(robot, lambda qq, v=v: v @ robot.terms(qq, v, frame).M @ v, q)
        coriolis = Mdot @ v - 0.5 * quad
        assert np.linalg.norm(t.C @ v - coriolis) <= 1e-5 * max(np.linalg.norm(coriolis), 1.0)
        np.testing.assert_allclose(t.nle, t.C @ v + t.g, atol=1e-9)


def test_frame_jacobians_and_their_time_variation_match_fd(robot):
    frame = FRAMES[robot.name]

    def rotation(qq):
        return robot.frame_placement(qq, frame).rotation

    for q, v in random_states(robot, seed=5):
        t = robot.terms(q, v, frame, angular=True)
        np.testing.assert_allclose(t.p, robot.frame_position(q, frame), atol=1e-12)
        assert rel_err(t.J, fd_jacobian(robot, lambda qq: robot.frame_position(qq, frame), q)
                       ) <= 1e-6
        # World angular velocity: ω = log3(R(q + h e_i) R(q - h e_i)ᵀ) / 2h.
        h = 1e-6
        omega = []
        for i in range(robot.nv):
            e = np.zeros(robot.nv)
            e[i] = h
            Rp, Rm = rotation(robot.integrate(q, e)), rotation(robot.integrate(q, -e))
            omega.append(pin.log3(Rp @ Rm.T) / (2 * h))
        assert rel_err(t.J_ang, np.array(omega).T) <= 1e-6
        np.testing.assert_allclose(t.R, rotation(q), atol=1e-12)
        dJ = fd_along(robot, lambda qq, v=v: robot.terms(qq, v, frame).J, q, v)
        dJ_ang = fd_along(robot, lambda qq, v=v: robot.terms(qq, v, frame, angular=True).J_ang,
                          q, v)
        assert rel_err(t.dJ, dJ) <= 1e-6
        assert rel_err(t.dJ_ang, dJ_ang) <= 1e-6
        np.testing.assert_allclose(t.dJ_v, t.dJ @ v, atol=1e-12)


def test_terms_accept_a_frame_index(ur5):
    q, v = random_states(ur5, seed=6, n=1)[0]
    by_name = ur5.terms(q, v, "tool0")
    by_index = ur5.terms(q, v, ur5.frame_id("tool0"))
    np.testing.assert_array_equal(by_name.J, by_index.J)
    assert by_index.R is None and by_index.J_ang is None


def test_integrate_and_difference_are_inverse_on_continuous_joints(kinova):
    assert (kinova.nq, kinova.nv) == (9, 6)
    q = random_configuration(kinova, 7)
    dv = np.random.default_rng(7).normal(size=kinova.nv)
    q1 = kinova.integrate(q, dv)
    np.testing.assert_allclose(kinova.difference(q, q1), dv, atol=1e-12)
    # Continuous joints are stored as unit (cos, sin) pairs.
    for name in ("j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6"):
        j = kinova.model.joints[kinova.joint_id(name)]
        assert j.nq == 2
        assert np.hypot(*q1[j.idx_q: j.idx_q + 2]) == pytest.approx(1.0)


def test_configuration_sets_joint_values(kinova, ums2):
    q = kinova.configuration({"j2s6s200_joint_1": 2.5, "j2s6s200_joint_2": 3.0})
    assert q.shape == (9,)
    np.testing.assert_allclose(q[:2], [np.cos(2.5), np.sin(2.5)])
    assert kinova.joint_value(q, "j2s6s200_joint_1") == pytest.approx(2.5)
    assert kinova.joint_value(q, "j2s6s200_joint_2") == pytest.approx(3.0)
    q = ums2.configuration({"reach": 0.4})
    np.testing.assert_allclose(ums2.frame_position(q, "tool"), [0.4, 0.0, 0.0])


def test_locked_panda_fingers_leave_seven_arm_joints(panda):
    assert (panda.nq, panda.nv) == (7, 7)
    assert not set(PANDA_FINGERS) & set(panda.joint_names)
    assert "panda_hand_tcp" in panda.frame_names


def test_load_from_urdf_path_equals_load_by_name(ums2):
    by_path = Robot.load(robots_dir() / "ums2.urdf", gravity=UMS2_GRAVITY)
    assert by_path.name == "ums2"
    q, v = np.array([0.2, -0.1]), np.array([0.5, 0.1])
    np.testing.assert_array_equal(by_path.terms(q, v, "tool").M, ums2.terms(q, v, "tool").M)
    default = Robot.load("ums2")
    np.testing.assert_allclose(default.gravity, [0.0, 0.0, -9.81])
    np.testing.assert_allclose(default.terms(q, v, "tool").g, [0.0, 0.0], atol=1e-12)


def test_check_state_rejects_wrong_shapes(kinova):
    with pytest.raises(InvalidInput, match=r"nq = 9"):
        kinova.check_state(np.zeros(6))
    with pytest.raises(InvalidInput, match=r"nv = 6"):
        kinova.check_state(kinova.neutral(), np.zeros(9))
    with pytest.raises(InvalidInput, match=r"finite"):
        kinova.check_state(np.full(9, np.nan))


# ---------------------------------------------------------------------------- bad input
def test_unknown_robot_name_lists_the_known_ones():
    with pytest.raises(UnknownRobot) as err:
        Robot.load("umz2")
    assert isinstance(err.value, VscForceError)
    message = str(err.value)
    assert "'umz2'" in message
    assert "'ums2'" in message and "'panda'" in message


def test_missing_urdf_path_is_an_unknown_robot(tmp_path):
    with pytest.raises(UnknownRobot, match=r"nothing.urdf"):
        Robot.load(tmp_path / "nothing.urdf")


def test_invalid_gravity_is_refused():
    with pytest.raises(InvalidInput, match=r"gravity"):
        Robot.load("ums2", gravity=[0.0, -9.8])


def test_unknown_frame_lists_the_frames(ums2):
    with pytest.raises(UnknownFrame) as err:
        ums2.frame_id("tip")
    assert isinstance(err.value, VscForceError)
    assert "'tip'" in str(err.value) and "'tool'" in str(err.value)
    with pytest.raises(UnknownFrame, match=r"'tip'"):
        ums2.terms(np.zeros(2), np.zeros(2), "tip")


def test_unknown_joint_to_lock_lists_the_joints():
    with pytest.raises(UnknownJoint) as err:
        Robot.load("ums2", locked_joints=["elbow"])
    assert isinstance(err.value, VscForceError)
    message = str(err.value)
    assert "joint to lock 'elbow'" in message
    assert "'lift'" in message and "'reach'" in message


def test_unknown_joint_name_lists_the_joints(ums2):
    with pytest.raises(UnknownJoint, match=r"'elbow'.*'lift', 'reach'"):
        ums2.configuration({"elbow": 0.1})


def test_unknown_link_lists_the_links(ums2):
    with pytest.raises(UnknownLink) as err:
        ums2.with_link_masses({"forearm": 8.0})
    assert isinstance(err.value, VscForceError)
    message = str(err.value)
    assert "'forearm'" in message
    assert "'arm'" in message and "'carriage'" in message


def test_terms_with_a_wrong_state_length_names_it(ums2):
    with pytest.raises(VscForceError, match="q must have length nq = 2"):
        ums2.terms(np.zeros(3), np.zeros(2), "tool")
    with pytest.raises(VscForceError, match="v must have length nv = 2"):
        ums2.terms(np.zeros(2), np.zeros(5), "tool")
