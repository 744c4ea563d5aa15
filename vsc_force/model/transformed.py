"""Dynamics in constraint coordinates r (Eqs. 9-10), reference implementation.

Multiplying Eq. (1) by J_q⁻ᵀ with q̇ = J_q⁻¹ ṙ gives (Eq. 9)

    M(r) r̈ + C(r, ṙ) ṙ + g(r) + F̃(r, t) + B(r) f = J_q⁻ᵀ τ,

with (Eq. 10)

    M(r) = J_q⁻ᵀ M J_q⁻¹
    C(r, ṙ) = J_q⁻ᵀ C J_q⁻¹ - M(r) J̇_q J_q⁻¹
    g(r) = J_q⁻ᵀ g,   F̃(r, t) = J_q⁻ᵀ f̄(t)
    B(r) = J_q⁻ᵀ Jᵀ L (T L)⁻¹.

These functions form every matrix explicitly; they serve analysis (robust bounds,
certificates) and tests. The controller's fast path never forms them and is tested
against them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coordinates import CoordinateState


@dataclass(frozen=True)
class TransformedDynamics:
    """The terms of Eq. (9) at one state.

    Attributes:
        M: M(r) (nv x nv), symmetric positive definite (Property 3).
        C: C(r, ṙ) (nv x nv), with Ṁ(r) - 2 C(r, ṙ) skew-symmetric (Property 4).
        g: g(r) (nv).
        F_tilde: F̃(r, t) = J_q⁻ᵀ f̄(t) (nv).
        B: B(r) (nv x m).
        Jq_inv: J_q⁻¹ (nv x nv).
    """

    M: np.ndarray
    C: np.ndarray
    g: np.ndarray
    F_tilde: np.ndarray
    B: np.ndarray | None
    Jq_inv: np.ndarray


def transformed_dynamics(state: CoordinateState, L: np.ndarray | None = None,
                         T: np.ndarray | None = None,
                         disturbance: np.ndarray | None = None) -> TransformedDynamics:
    """M(r), C(r, ṙ), g(r), F̃(r, t) and B(r) of Eq. (10) at a coordinate state.

    Args:
        state: Coordinates and robot terms at (q, v).
        L: Interaction matrix L (3 x m) of Eq. (3); B is None when L or T is missing.
        T: Force selection T (m x 3) of Eq. (4).
        disturbance: Joint-space disturbance f̄(t) (nv); zero when None.

    Returns:
        The transformed terms.
    """
    t = state.terms
    Jq_inv = np.linalg.inv(state.Jq)
    Jq_inv_T = Jq_inv.T
    M_r = Jq_inv_T @ t.M @ Jq_inv
    M_r = 0.5 * (M_r + M_r.T)
    C_r = Jq_inv_T @ t.C @ Jq_inv - M_r @ state.dJq @ Jq_inv
    g_r = Jq_inv_T @ t.g
    fbar = np.zeros(len(t.g)) if disturbance is None else np.asarray(disturbance, float)
    F_tilde = Jq_inv_T @ fbar
    B = None
    if L is not None and T is not None:
        B = Jq_inv_T @ t.J.T @ L @ np.linalg.inv(T @ L)
    return TransformedDynamics(M=M_r, C=C_r, g=g_r, F_tilde=F_tilde, B=B, Jq_inv=Jq_inv)
