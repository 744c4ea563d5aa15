"""Certificates: Eq. (26)-(28) by hand, and Theorem 2 (Eqs. 35-36) both ways."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force import Scenario, build_experiment
from vsc_force.control.bounds import BoundsReport, RobustBounds
from vsc_force.control.certificates import (
    contact_certificate,
    error_envelopes,
    reaching_certificate,
)
from vsc_force.control.controller import Gains
from vsc_force.model.trajectories import Constant

WELL_MODELLED = [
    "controller.bounds={}", "controller.surfaces.0.normal=[1.0,-0.3,0.0]",
    "controller.link_masses.arm=10.0", "uncertainty={}", "uncertainty.friction=[0.0,0.02]",
    "uncertainty.disturbance.amplitude=[0.0,1.0]", "plant.friction=0.02",
    "plant.disturbance.amplitude=[1.0,1.0]", "controller.Kf=[1.0]",
]


def report(k1=2.0, k2=8.0, **norms):
    values = dict(norm_M_hat=5.0, norm_C_hat=0.0, norm_g_hat=10.0, norm_B_hat=1.0, norm_C=0.0)
    values.update(norms)
    return BoundsReport(bounds=RobustBounds(), k_r_min=k1, k_r_max=k2, worst_condition=1.0,
                        worst_condition_time=0.0, n_world_samples=1, n_time_samples=1,
                        **values)


def test_reaching_time_by_hand():
    gains = Gains.build(1, 2, [0.5], [4.0], [3.0, 6.0], 0.6, 0.1)
    s0 = np.array([0.0, 2.0])
    M0 = np.array([[4.0, 1.0], [1.0, 5.0]])
    cert = reaching_certificate(report(2.0, 8.0), gains, s0, M0)
    c3 = 3.0 / 8.0
    c4 = 0.6 / 3.0 * np.sqrt(8.0 / 2.0)
    V0 = 0.5 * 4.0 * 5.0
    assert cert.c3 == pytest.approx(c3)
    assert cert.c4 == pytest.approx(c4)
    assert pytest.approx(V0) == cert.V0
    assert cert.t_r == pytest.approx(np.log(1 + np.sqrt(2 * V0 / 2.0) / c4) / c3)
    # Eq. (28) starts at sqrt(2 V0/k_r') and vanishes at t_r.
    assert cert.envelope(0.0) == pytest.approx(np.sqrt(2 * V0 / 2.0))
    assert cert.envelope(cert.t_r) == pytest.approx(0.0, abs=1e-12)
    assert cert.envelope(2 * cert.t_r) == 0.0


def test_error_envelope_integrates_eq55():
    gains = Gains.build(1, 2, [0.5], [4.0], [3.0, 6.0], 0.6, 0.1)
    cert = reaching_certificate(report(), gains, np.zeros(2), np.eye(2))
    t = np.linspace(0, 3, 3001)
    s_b, e_b = error_envelopes(cert, gains, 0.2, t)
    kbar = np.sqrt(8.0 / 2.0)
    assert np.allclose(s_b, kbar * 0.1)
    # e' = -kp e + s with constant s: closed form.
    exact = 0.2 * np.exp(-4 * t) + kbar * 0.1 / 4 * (1 - np.exp(-4 * t))
    assert np.allclose(e_b, exact, atol=1e-6)


def test_c5_c6_by_hand():
    gains = Gains.build(1, 2, [0.5], [4.0], [3.0, 6.0], 0.6, 0.1)
    bounds = RobustBounds(delta_M=0.1, delta_g=0.5, delta_B=0.02, delta_F=0.3, gamma=0.1)
    rep = report(2.0, 8.0)
    cert = reaching_certificate(rep, gains, np.zeros(2), np.eye(2))
    out = contact_certificate(rep, bounds, gains, cert, Constant([0.0]), Constant([30.0]),
                              np.linspace(0, 1, 1001), 0.0)
    K = 2 / 0.9
    A_M, A_C, A_g, A_B = 0.1 + 0.1 * 5.0, 0.0, 0.5 + 0.1 * 10.0, 0.02 + 0.1 * 1.0
    c6 = (2.0 - K * A_M) * 0.5 - K * A_B
    assert out.c6 == pytest.approx(c6)
    c7 = K * (A_g + 0.3 + A_B * 30.0 + 0.6) - 0.6
    c8 = K * (A_C * 4.0 + A_M * 16.0)
    c9 = K * (A_C + 0.1 * 6.0 + A_M * 4.0) + 0.0 + 6.0
    s_bound = np.sqrt(8.0 / 2.0) * 0.1            # inside the boundary layer from t = 0
    e_bound = s_bound / 4.0 * (1 - np.exp(-4.0))  # Eq. (55) at t = 1 s
    assert out.c5_max == pytest.approx((c7 + c8 * e_bound + c9 * s_bound) / c6, rel=1e-5)
    assert out.holds == (out.c5_max <= 30.0)


def test_paper_case_is_not_certified():
    rep = build_experiment(Scenario.load("ums2_paper")).check()
    assert rep.contact.c6 < 0 and not rep.contact.holds
    assert "Remark 8" in rep.contact.reason


def test_well_modelled_case_is_certified():
    rep = build_experiment(Scenario.load("ums2_paper", WELL_MODELLED)).check()
    assert rep.contact.c6 > 0
    assert rep.contact.holds and rep.contact.margin > 0
    assert rep.gamma_ok and rep.bounds_computed.gamma == pytest.approx(0.0, abs=1e-12)
