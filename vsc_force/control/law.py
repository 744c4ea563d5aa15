"""The VSC law of Theorem 1 written literally: Eqs. (21)-(25) with Remark 6's boundary layer.

This is the controller's numpy path: it forms the r-space terms of Eq. (10) with
:func:`~vsc_force.model.transformed.transformed_dynamics` and applies each equation as
printed (with ε of Eq. 25 as corrected in docs/errata.md). The compiled path
(:mod:`vsc_force.control.compiled`) computes the same torque without forming them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..exceptions import SingularJacobian
from ..model.coordinates import CoordinateState
from ..model.transformed import transformed_dynamics
from .bounds import RobustBounds


class Errors(NamedTuple):
    """Tracking errors and reference motion of one sample (Eqs. 19, 21, 24).

    Attributes:
        e_p: r_p - r_pd (nv - m).
        de_p: ṙ_p - ṙ_pd (nv - m).
        e_f: f - f_d (m) [N].
        integral: ∫e_f dt up to this sample (m) [N s].
        s: Switching function (nv), Eq. (21).
        rdot_eq: ṙ_eq (nv), Eq. (24).
        rddot_eq: r̈_eq (nv), Eq. (24).
    """

    e_p: np.ndarray
    de_p: np.ndarray
    e_f: np.ndarray
    integral: np.ndarray
    s: np.ndarray
    rdot_eq: np.ndarray
    rddot_eq: np.ndarray


def errors(Kf, Kp, r_p, r_dot_p, f, r_pd, dr_pd, ddr_pd, f_d, integral, dt: float,
           e_f_last) -> Errors:
    """e_p, e_f (Eq. 19), ∫e_f, s (Eq. 21) and ṙ_eq, r̈_eq (Eq. 24), diagonal K_f, K_p.

    Args:
        Kf: Diagonal of K_f (m).
        Kp: Diagonal of K_p (nv - m).
        r_p: Ψ(q) (nv - m).
        r_dot_p: Ψ̇ (nv - m).
        f: Force reading (m) [N].
        r_pd: The desired Ψ (nv - m).
        dr_pd: Its rate (nv - m).
        ddr_pd: Its acceleration (nv - m).
        f_d: Desired force (m) [N].
        integral: ∫e_f dt up to the previous sample (m) [N s].
        dt: Time since the previous sample [s].
        e_f_last: e_f of the previous sample (m), or None at the first sample.
    """
    e_p = r_p - r_pd                                                # Eq. 19
    de_p = r_dot_p - dr_pd
    e_f = f - f_d                                                   # Eq. 19
    if e_f_last is not None:  # the trapezoidal rule over the controller's samples
        integral = integral + 0.5 * dt * (e_f + e_f_last)
    s = np.concatenate([Kf * integral, de_p + Kp * e_p])            # Eq. 21
    rdot_eq = np.concatenate([-s[: len(f)], dr_pd - Kp * e_p])      # Eq. 24
    rddot_eq = np.concatenate([-Kf * e_f, ddr_pd - Kp * de_p])      # Eq. 24
    return Errors(e_p, de_p, e_f, integral, s, rdot_eq, rddot_eq)


def epsilon(bounds: RobustBounds, eps1: float, rdot_eq, rddot_eq, f, T1) -> float:
    """ε of Eq. (25) at its lower bound, δ_M multiplying ‖r̈_eq‖ (docs/errata.md)."""
    b = bounds
    return (b.delta_M * np.linalg.norm(rddot_eq) + b.delta_C * np.linalg.norm(rdot_eq)
            + b.delta_g + b.delta_F + b.delta_B * np.linalg.norm(f)
            + b.gamma * np.linalg.norm(T1) + eps1) / (1.0 - b.gamma)        # Eq. 25


def switching_unit(s: np.ndarray, boundary_layer: float) -> np.ndarray:
    """s/‖s‖ outside the boundary layer ‖s‖ > Δ, s/Δ inside (Remark 6)."""
    norm = float(np.linalg.norm(s))
    return s / norm if norm > boundary_layer else s / boundary_layer


def torque(kind: str, state: CoordinateState, T: np.ndarray, f: np.ndarray, err: Errors,
           Ks, bounds: RobustBounds, eps1: float, boundary_layer: float):
    """τ of Eq. (23) and ε (0 unless ``kind == "vsc"``).

    Args:
        kind: ``"vsc"`` (T1 + T2), ``"nominal"`` (T1 only) or ``"none"`` (τ = 0).
        state: The estimated coordinates at the measured (q, v): Ĵ_q, the robot terms.
        T: Force selection T (m x 3) of Eq. (4).
        f: Force reading (m) [N].
        err: The errors and reference motion of :func:`errors`.
        Ks: Diagonal of K_s (nv).
        bounds: δ_M, δ_C, δ_g, δ_B, δ_F, γ.
        eps1: ε1 of Eq. (25).
        boundary_layer: Δ of Remark 6.

    Raises:
        SingularJacobian: Ĵ_q is singular (Eq. 8), so M̂(r) of Eq. (10) does not exist.
    """
    nv = state.Jq.shape[0]
    if kind == "none":
        return np.zeros(nv), 0.0
    try:
        td = transformed_dynamics(state, L=state.D.T, T=T)          # Eq. 10, L̂ = D̂ᵀ
    except np.linalg.LinAlgError:
        raise SingularJacobian("the estimated J^_q is singular (Eq. 8)", float("inf")) \
            from None
    T1 = (td.M @ err.rddot_eq + td.C @ err.rdot_eq + td.g + td.B @ f
          - Ks * err.s)                                             # Eq. 23
    if kind == "nominal":
        return state.Jq.T @ T1, 0.0
    eps = epsilon(bounds, eps1, err.rdot_eq, err.rddot_eq, f, T1)  # Eq. 25
    T2 = -eps * switching_unit(err.s, boundary_layer)              # Eq. 23, Remark 6
    return state.Jq.T @ (T1 + T2), eps                              # Eq. 23
