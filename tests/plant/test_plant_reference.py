"""The plant's equations on an arm (UR5) against Pinocchio facts, on both paths.

- Constrained dynamics off the surface (φ = 1e-4, φ̇ ≠ 0), so that the Baumgarte terms
  count: the returned q̈ must satisfy Eq. (1), rnea(q, v, q̈) + Jᵀ F = τ with F along
  the plane's normal, and the stabilized constraint φ̈ = -2ζω φ̇ - ω² φ, with φ̈ = nᵀ p̈
  from Pinocchio's classical acceleration of the contact frame.
- A touch-down: the pre-impact state is one free RK4 step written here with ``pin.aba``;
  the plastic impact must leave A v⁺ = 0 with M (v⁺ - v⁻) in the range of Aᵀ (A = nᵀ J),
  and the position correction must be minimal in the M metric too.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vsc_force import Plane, Robot
from vsc_force.plant import Plant
from vsc_force.plant.events import TOUCH_DOWN

FRAME = "tool0"
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
Q0 = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.2])


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.fixture(params=["numpy", "compiled"])
def path(request):
    return request.param


def make_plant(robot, path, surfaces, **kw):
    plant = Plant(robot, FRAME, surfaces, jit=False if path == "numpy" else None, **kw)
    if path == "compiled" and plant.path != "compiled":
        pytest.skip(f"compiled plant unavailable: {plant.jit_reason}")
    return plant


def kinematics(robot, q, v=None, a=None):
    """(p, J, p̈) of the contact frame from Pinocchio (p̈ only with v and a)."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(FRAME)
    if v is None:
        pin.forwardKinematics(model, data, q)
    else:
        pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, fid, LWA)[:3]
    acc = None if v is None else pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear
    return data.oMf[fid].translation.copy(), J.copy(), acc


def mass_matrix(robot, q):
    M = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


@pytest.mark.parametrize("zeta, omega", [(0.7, 80.0), (1.0, 100.0)])
def test_baumgarte_dynamics_off_the_surface(ur5, path, zeta, omega):
    rng = np.random.default_rng(3)
    n = np.array([0.2, -0.3, -1.0])
    n /= np.linalg.norm(n)
    p, J, _ = kinematics(ur5, Q0)
    phi0 = 1e-4
    plant = make_plant(ur5, path, [Plane(p - phi0 * n, n)], unilateral=False,
                       baumgarte_damping=zeta, baumgarte_frequency=omega)
    v = 0.3 * rng.normal(size=6)
    tau = (pin.computeGeneralizedGravity(ur5.model, ur5.model.createData(), Q0)
           + 5 * rng.normal(size=6))
    out = plant.dynamics(0.0, Q0, v, tau, active=[True])
    phi, phi_dot = float(n @ (p - (p - phi0 * n))), float(n @ J @ v)
    assert out.phi[0] == pytest.approx(phi, rel=1e-9) and out.phi_dot[0] == pytest.approx(phi_dot)
    # Eq. (1) with F = L λ = n λ (μ = 0): rnea(q, v, q̈) + Jᵀ F = τ.
    rnea = pin.rnea(ur5.model, ur5.model.createData(), Q0, v, out.a)
    np.testing.assert_allclose(rnea + J.T @ out.F, tau, atol=1e-9 * np.abs(tau).max())
    assert np.linalg.norm(np.cross(out.F, n)) < 1e-12 * max(1.0, np.linalg.norm(out.F))
    # The stabilized constraint, with both Baumgarte terms far above round-off.
    _, _, pddot = kinematics(ur5, Q0, v, out.a)
    target = -2 * zeta * omega * phi_dot - omega**2 * phi
    assert n @ pddot == pytest.approx(target, rel=1e-8, abs=1e-9)
    assert omega**2 * phi > 0.4 and (omega**2 - omega) * phi > 0.4   # ω² vs ω: > 0.4 m/s²
    assert abs(2 * zeta * omega * phi_dot) > 1.0


def free_rk4(robot, q, v, tau, h):
    """One RK4 step of M q̈ + C v + g = τ on the Lie group (pin.aba, pin.integrate)."""
    model, data = robot.model, robot.model.createData()

    def acc(q_, v_):
        return pin.aba(model, data, q_, v_, tau).copy()

    a1 = acc(q, v)
    v2 = v + 0.5 * h * a1
    a2 = acc(pin.integrate(model, q, 0.5 * h * v), v2)
    v3 = v + 0.5 * h * a2
    a3 = acc(pin.integrate(model, q, 0.5 * h * v2), v3)
    v4 = v + h * a3
    a4 = acc(pin.integrate(model, q, h * v3), v4)
    q1 = pin.integrate(model, q, h / 6 * (v + 2 * (v2 + v3) + v4))
    return q1, v + h / 6 * (a1 + 2 * (a2 + a3) + a4)


def test_touch_down_impulse_is_normal_in_the_mass_metric(ur5, path):
    n = np.array([0.0, 0.0, -1.0])              # a table below the tool, into the table
    p, J, _ = kinematics(ur5, Q0)
    v0 = np.linalg.pinv(J) @ np.array([0.05, 0.1, -0.4])  # moving down and sideways
    h = 0.002
    gap = 0.5 * 0.4 * h                           # reached within the first step
    plant = make_plant(ur5, path, [Plane(p + gap * n, n)])
    plant.reset(Q0)
    assert not plant.active.any()
    tau = pin.computeGeneralizedGravity(ur5.model, ur5.model.createData(), Q0)
    q_minus, v_minus = free_rk4(ur5, Q0, v0, tau, h)
    q_plus, v_plus = plant.advance(0.0, Q0, v0, tau, h, substeps=1)
    assert [e.kind for e in plant.events] == [TOUCH_DOWN] and plant.active.all()
    p_plus, J_plus, _ = kinematics(ur5, q_plus)
    a = n @ J_plus                                                      # A = nᵀ J (1 x nv)
    assert abs(float(n @ p_plus) - float(n @ (p + gap * n))) < 1e-12   # on the table
    assert abs(float(a @ v_plus)) < 1e-12                               # no normal speed
    M = mass_matrix(ur5, q_plus)
    impulse = M @ (v_plus - v_minus)
    np.testing.assert_allclose(a * (a @ impulse) / (a @ a), impulse,
                               atol=1e-9 * np.abs(impulse).max())
    touch = plant.events[0]
    assert touch.impulse == pytest.approx(np.linalg.norm(impulse), rel=1e-9)
    assert touch.normal_speed == pytest.approx(float(n @ J_plus @ v_minus), rel=1e-3)
    # The identity metric gives a different velocity: the test can tell them apart.
    v_identity = v_minus - a * (a @ v_minus) / (a @ a)
    assert np.abs(v_identity - v_plus).max() > 1e-3
    # Position correction q⁻ → q⁺ is minimal in the M metric: M dq ∥ Aᵀ (to first order).
    dq = pin.difference(ur5.model, q_minus, q_plus)
    M_dq = mass_matrix(ur5, q_minus) @ dq
    a_minus = n @ kinematics(ur5, q_minus)[1]
    along = a_minus * (a_minus @ M_dq) / (a_minus @ a_minus)
    assert np.linalg.norm(dq) > 1e-6
    assert np.linalg.norm(M_dq - along) < 1e-5 * np.linalg.norm(M_dq)   # 4e-8 measured
