"""The paper's a-priori guarantees: reaching time (Eqs. 26-28) and contact (Theorem 2).

Reaching (Theorem 1). With V = ½ sᵀ M(r) s and k_r' I ≤ M(r) ≤ k_r'' I (Property 3):

    c3 = λ_min(K_s)/k_r'',   c4 = ε1/λ_min(K_s) (k_r''/k_r')^½,   V0 = ½ s(0)ᵀ M(r(0)) s(0)
    t_r ≤ (1/c3) ln(1 + (2 V0/k_r')^½ / c4)                                   (Eq. 26)
    ‖s(t)‖ ≤ ((2 V0/k_r')^½ + c4) e^(-c3 t) - c4      for t < t_r               (Eq. 28)

Contact (Theorem 2, Eqs. 35-36 with the errata). With K = 2/(1 - γ) and
A_M = δ_M + γ‖M̂‖, A_C = δ_C + γ‖Ĉ‖, A_g = δ_g + γ‖ĝ‖, A_B = δ_B + γ‖B̂‖:

    c6 = (k_r' - K A_M) k_f - K A_B
    c7 = K [A_M ‖r̈_pd‖ + A_C ‖ṙ_pd‖ + A_g + δ_F + A_B ‖f_d‖ + ε1] - ε1
    c8 = K [A_C k_p + A_M k_p²]
    c9 = K [A_C + γ k_s + A_M k_p] + ‖C‖ + k_s
    ‖e_f‖ ≤ c5 = (c7 + c8 ‖e_p‖ + c9 ‖s‖)/c6      if c6 > 0                      (Eq. 35)

and the robot keeps contact if c6 > 0 and f_d,i(t) ≥ c5(t) for all t and i (Eq. 39).
‖s‖ and ‖e_p‖ are bounded a priori: ‖s‖ by Eq. (28) before t_r and, because the law uses a
boundary layer Δ (Remark 6), by (k_r''/k_r')^½ Δ afterwards (the smallest level set of V
containing the layer, which the reaching condition makes invariant); ‖e_p‖ by Eq. (55),
‖e_p(t)‖ ≤ e^(-k_p t) ‖e_p(0)‖ + ∫₀ᵗ e^(-k_p (t - v)) ‖s(v)‖ dv (the errata: the decay rate
is k_p), integrated numerically. Matrix gains enter as scalars on the safe side:
k_f = min K_f, k_p = max K_p in c8 and c9 but min K_p as the decay rate, k_s = max K_s in
c9 and λ_min(K_s) in c3.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ..model.trajectories import Trajectory
from .bounds import BoundsReport, RobustBounds
from .controller import Gains


@dataclass(frozen=True)
class ReachingCertificate:
    """Reaching-time bound of Eq. (26) and the envelope of Eq. (28).

    Attributes:
        c3: c3 of Eq. (27) [1/s].
        c4: c4 of Eq. (27).
        V0: V0 = ½ s(0)ᵀ M(r(0)) s(0).
        k_r_min: k_r'.
        k_r_max: k_r''.
        s0_norm: ‖s(0)‖.
        t_r: Bound on the reaching time [s] (0 when s(0) = 0).
    """

    c3: float
    c4: float
    V0: float
    k_r_min: float
    k_r_max: float
    s0_norm: float
    t_r: float

    def envelope(self, t: np.ndarray | float) -> np.ndarray:
        """Upper bound on ‖s(t)‖ of Eq. (28), clipped at zero after t_r."""
        t = np.asarray(t, dtype=float)
        a = np.sqrt(2.0 * self.V0 / self.k_r_min)
        return np.maximum((a + self.c4) * np.exp(-self.c3 * t) - self.c4, 0.0)

    def as_dict(self) -> dict:
        """JSON-ready dictionary."""
        return {k: float(v) for k, v in asdict(self).items()}


def reaching_certificate(report: BoundsReport, gains: Gains, s0: np.ndarray,
                         M_r0: np.ndarray) -> ReachingCertificate:
    """Reaching-time bound t_r of Eq. (26) with c3, c4, V0 of Eq. (27).

    Args:
        report: Computed bounds with k_r', k_r''.
        gains: Controller gains (K_s, ε1).
        s0: Switching function at t = 0 (nv).
        M_r0: True M(r) at the initial state (nv x nv).
    """
    ks_min = float(np.min(gains.Ks))
    k1, k2 = report.k_r_min, report.k_r_max
    c3 = ks_min / k2
    c4 = gains.eps1 / ks_min * np.sqrt(k2 / k1)
    s0 = np.asarray(s0, dtype=float)
    V0 = 0.5 * float(s0 @ M_r0 @ s0)
    t_r = float(np.log1p(np.sqrt(2.0 * V0 / k1) / c4) / c3)
    return ReachingCertificate(c3=float(c3), c4=float(c4), V0=V0, k_r_min=k1, k_r_max=k2,
                               s0_norm=float(np.linalg.norm(s0)), t_r=t_r)


@dataclass(frozen=True)
class ContactCertificate:
    """Theorem 2's sufficient condition for keeping contact.

    Attributes:
        c5_max: Largest c5(t) along the run [N] (inf when c6 ≤ 0).
        c6: c6 of Eq. (36); the theorem applies only when c6 > 0.
        holds: Whether c6 > 0 and f_d,i(t) ≥ c5(t) at every sample.
        margin: min over t, i of f_d,i(t) - c5(t) [N] (-inf when c6 ≤ 0).
        worst_time: Time of the smallest margin [s].
        reason: A sentence explaining the verdict.
    """

    c5_max: float
    c6: float
    holds: bool
    margin: float
    worst_time: float
    reason: str

    def as_dict(self) -> dict:
        """JSON-ready dictionary (infinities as None)."""
        out = asdict(self)
        for key in ("c5_max", "margin"):
            if not np.isfinite(out[key]):
                out[key] = None
        return out


def error_envelopes(reaching: ReachingCertificate, gains: Gains, e_p0: float,
                    times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A-priori bounds on ‖s(t)‖ (Eq. 28 plus the boundary layer) and ‖e_p(t)‖ (Eq. 55).

    Args:
        reaching: Reaching certificate.
        gains: Gains (K_p, Δ).
        e_p0: ‖e_p(0)‖.
        times: Increasing sample times starting at 0 [s].

    Returns:
        (s_bound, e_p_bound) at ``times``.
    """
    kbar = np.sqrt(reaching.k_r_max / reaching.k_r_min)
    s_bound = np.maximum(reaching.envelope(times), kbar * gains.boundary_layer)
    kp = float(np.min(gains.Kp))
    e_bound = np.empty_like(times)
    e_bound[0] = e_p0
    for i in range(1, len(times)):
        h = times[i] - times[i - 1]
        decay = np.exp(-kp * h)
        e_bound[i] = decay * e_bound[i - 1] + 0.5 * h * (decay * s_bound[i - 1] + s_bound[i])
    return s_bound, e_bound


def contact_certificate(report: BoundsReport, bounds: RobustBounds, gains: Gains,
                        reaching: ReachingCertificate, position_trajectory: Trajectory,
                        force_trajectory: Trajectory, times: Sequence[float],
                        e_p0: float) -> ContactCertificate:
    """Check Theorem 2 (Eqs. 35-36, 39) along the desired trajectory.

    Args:
        report: Model norms and k_r' from the bound computation.
        bounds: The bounds the controller uses.
        gains: Controller gains.
        reaching: Reaching certificate (for the ‖s‖ envelope).
        position_trajectory: r_pd(t).
        force_trajectory: f_d(t) [N].
        times: Sample times, increasing from 0 [s].
        e_p0: ‖e_p(0)‖.
    """
    times = np.asarray(times, dtype=float)
    b = bounds
    K = 2.0 / (1.0 - b.gamma)
    A_M = b.delta_M + b.gamma * report.norm_M_hat
    A_C = b.delta_C + b.gamma * report.norm_C_hat
    A_g = b.delta_g + b.gamma * report.norm_g_hat
    A_B = b.delta_B + b.gamma * report.norm_B_hat
    k_f = float(np.min(gains.Kf))
    k_p = float(np.max(gains.Kp))
    k_s = float(np.max(gains.Ks))
    c6 = (report.k_r_min - K * A_M) * k_f - K * A_B
    if not c6 > 0:
        return ContactCertificate(
            c5_max=float("inf"), c6=float(c6), holds=False, margin=float("-inf"),
            worst_time=0.0,
            reason=(f"c6 = {c6:.4g} <= 0: Theorem 2 gives no guarantee (it needs k_r' = "
                    f"{report.k_r_min:.4g} > 2/(1-gamma)(delta_M + gamma||M^||) = {K * A_M:.4g} "
                    "and k_f large enough, Remark 8); contact is not certified a priori"))
    c8 = K * (A_C * k_p + A_M * k_p**2)
    c9 = K * (A_C + b.gamma * k_s + A_M * k_p) + report.norm_C + k_s
    s_bound, e_bound = error_envelopes(reaching, gains, e_p0, times)
    c5 = np.empty_like(times)
    margin = np.empty_like(times)
    for i, t in enumerate(times):
        _, dr_pd, ddr_pd = position_trajectory(t)
        f_d = force_trajectory(t)[0]
        c7 = K * (A_M * np.linalg.norm(ddr_pd) + A_C * np.linalg.norm(dr_pd) + A_g + b.delta_F
                  + A_B * np.linalg.norm(f_d) + gains.eps1) - gains.eps1
        c5[i] = (c7 + c8 * e_bound[i] + c9 * s_bound[i]) / c6
        margin[i] = float(np.min(f_d)) - c5[i]
    k = int(np.argmin(margin))
    holds = bool(margin[k] >= 0)
    reason = (f"f_d >= c5 at every sample (smallest margin {margin[k]:.4g} N at t = "
              f"{times[k]:.3g} s)" if holds else
              f"f_d < c5 at t = {times[k]:.3g} s (margin {margin[k]:.4g} N): Theorem 2 does "
              "not certify contact (it is only sufficient)")
    return ContactCertificate(c5_max=float(np.max(c5)), c6=float(c6), holds=holds,
                              margin=float(margin[k]), worst_time=float(times[k]),
                              reason=reason)
