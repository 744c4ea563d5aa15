"""Dynamics in constraint coordinates (Eqs. 9-10) against Eq. (46) and Properties 3-4.

Independent facts used: the paper's closed forms (Eq. 46) for the UMS-2; Eq. (1) itself,
transformed by hand (J_qᵀ M(r) J_q = M, and Eq. 9 holds for any q̈ once τ is taken from
Eq. 1); Ṁ(r) by finite differences along the motion.
"""

from __future__ import annotations

import numpy as np
import pytest
from support.cases import (
    CASES,
    SURFACE_KINDS,
    fd_along,
    random_coordinate_states,
    robot_of,
    ums2_state_on_wall,
    ums2_wall,
)

from vsc_force import ConstraintCoordinates, ForceSelection, PositionCoordinate, SurfaceStack
from vsc_force.model.forces import interaction_matrix
from vsc_force.model.transformed import transformed_dynamics

G = 9.8
ALPHAS = (-0.2, 0.0, 0.3)
MUS = (0.0, 0.2)
SIGNS = (-1.0, 1.0)
T_X = np.array([[1.0, 0.0, 0.0]])  # f = F_x


def ums2_terms(robot, alpha, mu, sign, t=0.37):
    """Eq. (10) on the UMS-2 wall x - α y = 0 with Ψ = y, T = [1, 0, 0]."""
    coords = ConstraintCoordinates(robot, "tool", SurfaceStack([ums2_wall(alpha)]),
                                   [PositionCoordinate([0.0, 1.0, 0.0])])
    q, v = ums2_state_on_wall(alpha, y=0.2, y_dot=0.3 * sign)
    state = coords.evaluate(q, v)
    L = interaction_matrix(state.D, state.terms.J @ v, mu)
    disturbance = np.array([10.0, 10.0]) * np.sin(np.pi * t)
    return state, transformed_dynamics(state, L=L, T=T_X, disturbance=disturbance)


def eq46(alpha, mu, sign, beta1, beta2, t=0.37):
    """The closed forms of Eq. (46)."""
    M = np.array([[beta1, alpha * beta1], [alpha * beta1, beta2 + alpha**2 * beta1]])
    g = np.array([0.0, beta2 * G])
    B = np.array([[1.0], [(1 + alpha**2) * mu * sign / (1 + alpha * mu * sign)]])
    F = np.array([10.0, 10.0 * (1 + alpha)]) * np.sin(np.pi * t)
    return M, g, B, F


# ---------------------------------------------------------------------------- UMS-2, Eq. 46
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("sign", SIGNS, ids=["ydot<0", "ydot>0"])
def test_ums2_transformed_dynamics_match_eq46(ums2, alpha, mu, sign):
    _, dyn = ums2_terms(ums2, alpha, mu, sign)
    M, g, B, F = eq46(alpha, mu, sign, beta1=10.0, beta2=20.0)
    np.testing.assert_allclose(dyn.M, M, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.C, np.zeros((2, 2)), atol=1e-12)
    np.testing.assert_allclose(dyn.g, g, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.B, B, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.F_tilde, F, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_ums2_estimated_arm_mass_gives_beta_8_18(ums2, alpha):
    _, dyn = ums2_terms(ums2.with_link_masses({"arm": 8.0}), alpha, 0.2, 1.0)
    M, g, B, F = eq46(alpha, 0.2, 1.0, beta1=8.0, beta2=18.0)
    np.testing.assert_allclose(dyn.M, M, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.g, g, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.B, B, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.F_tilde, F, rtol=1e-12, atol=1e-12)


def test_ums2_paper_estimate_is_eq48(ums2):
    # α̂ = 0, μ̂ = 0, m̂2 = 8 kg: M̂ = diag(8, 18), ĝ = [0, 18 g], B̂ = [1, 0].
    _, dyn = ums2_terms(ums2.with_link_masses({"arm": 8.0}), 0.0, 0.0, 1.0)
    np.testing.assert_allclose(dyn.M, np.diag([8.0, 18.0]), atol=1e-12)
    np.testing.assert_allclose(dyn.g, [0.0, 18.0 * G], atol=1e-12)
    np.testing.assert_allclose(dyn.B, [[1.0], [0.0]], atol=1e-12)


def test_missing_force_model_gives_no_B_and_no_disturbance(ums2):
    state, _ = ums2_terms(ums2, 0.3, 0.2, 1.0)
    dyn = transformed_dynamics(state)
    assert dyn.B is None
    np.testing.assert_array_equal(dyn.F_tilde, np.zeros(2))
    np.testing.assert_allclose(dyn.Jq_inv @ state.Jq, np.eye(2), atol=1e-12)


# ---------------------------------------------------------------------------- all robots
@pytest.mark.parametrize("kind", SURFACE_KINDS)
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_properties_3_and_4(request, case, kind):
    """M(r) s.p.d. and Ṁ(r) - 2 C(r, ṙ) skew-symmetric, Ṁ(r) by FD along the motion."""
    robot = robot_of(request, case)
    for coords, q, v in random_coordinate_states(robot, case, kind, seed=11):
        state = coords.evaluate(q, v)
        dyn = transformed_dynamics(state)
        # Property 3, and M(r) really is M transformed: J_qᵀ M(r) J_q = M.
        np.testing.assert_array_equal(dyn.M, dyn.M.T)
        assert np.linalg.eigvalsh(dyn.M).min() > 0
        M = state.terms.M
        assert np.linalg.norm(state.Jq.T @ dyn.M @ state.Jq - M) <= 1e-9 * np.linalg.norm(M)
        # Property 4.
        Mdot = fd_along(robot, lambda qq, c=coords, v=v: transformed_dynamics(
            c.evaluate(qq, v, check=False)).M, q, v)
        N = Mdot - 2.0 * dyn.C
        scale = max(np.linalg.norm(Mdot), 2.0 * np.linalg.norm(dyn.C), 1e-300)
        assert np.linalg.norm(N + N.T) <= 1e-5 * scale, (case.id, kind)


@pytest.mark.parametrize("kind", ["plane", "two-planes"])
@pytest.mark.parametrize("case", CASES[1:4], ids=[c.id for c in CASES[1:4]])
def test_eq9_is_eq1_in_constraint_coordinates(request, case, kind):
    """With τ from Eq. (1) for any q̈, Eq. (9) holds with r̈ = J_q q̈ + J̇_q q̇."""
    robot = robot_of(request, case)
    rng = np.random.default_rng(5)
    for coords, q, v in random_coordinate_states(robot, case, kind, seed=12, n=5):
        state = coords.evaluate(q, v)
        t = state.terms
        L = interaction_matrix(state.D, t.J @ v, mu=0.3)
        T = ForceSelection().matrix(state.D)
        f = rng.uniform(1.0, 5.0, size=coords.m)
        F = L @ np.linalg.solve(T @ L, f)            # Eq. (5)
        fbar = rng.normal(size=robot.nv)
        qdd = rng.normal(size=robot.nv)
        tau = t.M @ qdd + t.C @ v + t.g + t.J.T @ F + fbar   # Eq. (1)
        dyn = transformed_dynamics(state, L=L, T=T, disturbance=fbar)
        r_dd = state.Jq @ qdd + state.dJq_v
        lhs = dyn.M @ r_dd + dyn.C @ state.r_dot + dyn.g + dyn.F_tilde + dyn.B @ f
        rhs = np.linalg.solve(state.Jq.T, tau)
        assert np.linalg.norm(lhs - rhs) <= 1e-8 * max(np.linalg.norm(rhs), 1.0)
        np.testing.assert_allclose(T @ F, f, rtol=1e-12)
