"""Theorem 2 (Eqs. 35-38, 55) with every term alive, against a hand derivation.

``test_certificates.py`` checks c5 and c6 where ‖C‖, ‖Ĉ‖, δ_C and the reference motion
vanish; here they do not: ‖C‖ > 0, ‖Ĉ‖ > 0, δ_C > 0, a cosine r_pd(t) and f_d(t), a
non-zero s(0) (so the envelope of Eq. 28 is active before the boundary layer) and vector
gains (k_f = min K_f, k_p = max K_p in c8 and c9 and min K_p as the decay rate of Eq. 55,
k_s = max K_s in c9, λ_min(K_s) in c3). The a-priori ‖e_p‖ bound of Eq. (55) is
integrated in closed form, piece by piece, not by the library's quadrature.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsc_force.control.bounds import BoundsReport, RobustBounds
from vsc_force.control.certificates import contact_certificate, reaching_certificate
from vsc_force.control.controller import Gains
from vsc_force.model.trajectories import Cosine

# Model norms and bounds, all terms non-zero.
K1, K2 = 20.0, 30.0                 # k_r', k_r''
NORM_M_HAT, NORM_C_HAT, NORM_G_HAT, NORM_B_HAT, NORM_C = 25.0, 1.5, 80.0, 1.0, 5.0
DM, DC, DG, DB, DF, GAMMA = 0.5, 0.4, 2.0, 0.02, 1.5, 0.05
KF, KP, KS, EPS1, DELTA = [0.5], [4.0, 6.0], [30.0, 40.0, 50.0], 0.6, 0.2
POS = dict(offset=[0.1, -0.2], amplitude=[0.2, 0.1], omega=3.0)    # r_pd(t)
FORCE = dict(offset=[40.0], amplitude=[5.0], omega=2.0)            # f_d(t) [N]
S0 = np.array([0.3, -0.4, 0.5])
M0 = np.array([[22.0, 1.0, 0.0], [1.0, 25.0, 2.0], [0.0, 2.0, 28.0]])
E_P0 = 0.05
TIMES = np.linspace(0.0, 2.0, 4001)


def report(k1=K1, bounds=None):
    return BoundsReport(bounds=bounds or RobustBounds(), k_r_min=k1, k_r_max=K2,
                        norm_M_hat=NORM_M_HAT, norm_C_hat=NORM_C_HAT,
                        norm_g_hat=NORM_G_HAT, norm_B_hat=NORM_B_HAT, norm_C=NORM_C,
                        worst_condition=1.0, worst_condition_time=0.0, n_world_samples=1,
                        n_time_samples=1)


def bounds(delta_M=DM):
    return RobustBounds(delta_M=delta_M, delta_C=DC, delta_g=DG, delta_B=DB, delta_F=DF,
                        gamma=GAMMA)


def gains():
    return Gains.build(1, 3, KF, KP, KS, EPS1, DELTA)


def hand_c5(t, k1=K1, delta_M=DM, kf=KF[0]):
    """(c5(t), c6) of Eqs. (35)-(36) with Eq. (28) and the closed-form Eq. (55)."""
    K = 2.0 / (1.0 - GAMMA)
    A_M, A_C = delta_M + GAMMA * NORM_M_HAT, DC + GAMMA * NORM_C_HAT
    A_g, A_B = DG + GAMMA * NORM_G_HAT, DB + GAMMA * NORM_B_HAT
    kp, ks, kp_decay = max(KP), max(KS), min(KP)
    c6 = (k1 - K * A_M) * kf - K * A_B
    w, amp = POS["omega"], np.array(POS["amplitude"])
    dr = np.linalg.norm(-amp * w * np.sin(w * t))
    ddr = np.linalg.norm(-amp * w * w * np.cos(w * t))
    fd = FORCE["offset"][0] + FORCE["amplitude"][0] * math.cos(FORCE["omega"] * t)
    c7 = K * (A_M * ddr + A_C * dr + A_g + DF + A_B * abs(fd) + EPS1) - EPS1
    c8 = K * (A_C * kp + A_M * kp**2)
    c9 = K * (A_C + GAMMA * ks + A_M * kp) + NORM_C + ks
    # Eq. (27)-(28): c3, c4, V0, and the layer level kbar Δ after the envelope meets it.
    c3 = min(KS) / K2
    c4 = EPS1 / min(KS) * math.sqrt(K2 / k1)
    V0 = 0.5 * S0 @ M0 @ S0
    A = math.sqrt(2 * V0 / k1) + c4
    b = math.sqrt(K2 / k1) * DELTA
    t1 = max(math.log(A / (b + c4)) / c3, 0.0)
    s_bound = max(A * math.exp(-c3 * t) - c4, b)
    # Eq. (55): e^(-k t) e_p(0) + ∫ e^(-k (t - v)) s(v) dv, the integral in closed form.
    k, u = kp_decay, min(t, t1)
    e_bound = math.exp(-k * t) * (E_P0 + A * (math.exp((k - c3) * u) - 1) / (k - c3)
                                  - c4 * (math.exp(k * u) - 1) / k)
    if t > t1:
        e_bound += b * (1 - math.exp(-k * (t - t1))) / k
    return (c7 + c8 * e_bound + c9 * s_bound) / c6, c6, fd


def certify(k1=K1, delta_M=DM):
    rep = report(k1)
    reach = reaching_certificate(rep, gains(), S0, M0)
    return contact_certificate(rep, bounds(delta_M), gains(), reach, Cosine(**POS),
                               Cosine(**FORCE), TIMES, E_P0), reach


def test_reaching_constants_by_hand():
    _, reach = certify()
    c3, c4 = 30.0 / K2, EPS1 / 30.0 * math.sqrt(K2 / K1)
    V0 = 0.5 * S0 @ M0 @ S0
    assert reach.c3 == pytest.approx(c3, rel=1e-14)
    assert reach.c4 == pytest.approx(c4, rel=1e-14)
    assert pytest.approx(V0, rel=1e-14) == reach.V0
    assert reach.t_r == pytest.approx(math.log(1 + math.sqrt(2 * V0 / K1) / c4) / c3, rel=1e-13)
    # The envelope of Eq. (28) meets the layer level kbar Δ inside TIMES (both pieces).
    assert reach.t_r > 0.5 and reach.envelope(TIMES[-1]) < math.sqrt(K2 / K1) * DELTA
    assert reach.envelope(0.0) > 2 * math.sqrt(K2 / K1) * DELTA


def test_every_term_alive_c6_positive():
    out, _ = certify()
    rows = np.array([hand_c5(t) for t in TIMES])
    c5, c6, fd = rows[:, 0], rows[0, 1], rows[:, 2]
    assert c6 > 0 and out.c6 == pytest.approx(c6, rel=1e-13)
    margin = fd - c5
    k = int(np.argmin(margin))
    # The library integrates Eq. (55) numerically on TIMES: agreement to 1e-6 N.
    assert out.c5_max == pytest.approx(np.max(c5), abs=1e-6)
    assert out.margin == pytest.approx(margin[k], abs=1e-6)
    assert out.worst_time == pytest.approx(TIMES[k], abs=2 * (TIMES[1] - TIMES[0]))
    assert out.holds is bool(margin[k] >= 0) and out.holds
    # Each of ‖C‖ (c9), A_M ‖r̈_pd‖ (c7) and the envelope moves the margin by > 1e-3 N.
    K = 2 / (1 - GAMMA)
    A_M = DM + GAMMA * NORM_M_HAT
    assert NORM_C * math.sqrt(K2 / K1) * DELTA / c6 > 1e-3
    assert K * A_M * 0.2 * 9.0 * abs(math.cos(3.0 * TIMES[k])) / c6 > 1e-3


def test_c6_positive_but_not_certified_margin_value():
    # A weaker k_r': c6 stays positive but f_d < c5 somewhere; the margin is a number.
    out, _ = certify(k1=8.0)
    rows = np.array([hand_c5(t, k1=8.0) for t in TIMES])
    margin = rows[:, 2] - rows[:, 0]
    assert rows[0, 1] > 0 and out.c6 == pytest.approx(rows[0, 1], rel=1e-13)
    assert margin.min() < 0 and not out.holds
    assert out.margin == pytest.approx(margin.min(), rel=1e-6)
    assert out.c5_max == pytest.approx(rows[:, 0].max(), rel=1e-6)


def test_c6_negative_gives_no_certificate():
    out, _ = certify(k1=2.0)
    K = 2 / (1 - GAMMA)
    c6 = (2.0 - K * (DM + GAMMA * NORM_M_HAT)) * KF[0] - K * (DB + GAMMA * NORM_B_HAT)
    assert c6 < 0 and out.c6 == pytest.approx(c6, rel=1e-13)
    assert out.holds is False
    assert out.margin == -math.inf
    assert out.c5_max == math.inf
    assert f"{c6:.4g}" in out.reason
    d = out.as_dict()
    assert d["margin"] is None
    assert d["c5_max"] is None
