"""The paper's Section 5 reproduced: acceptance of the controller on the UMS-2."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force import Scenario, build_experiment, simulate


def run(name, *overrides):
    return simulate(build_experiment(Scenario.load(name, list(overrides))))


@pytest.fixture(scope="module")
def paper():
    return run("ums2_paper")


@pytest.fixture(scope="module")
def nominal():
    return run("ums2_paper", "controller.kind=nominal")


@pytest.fixture(scope="module")
def reaching():
    return run("ums2_paper_reaching")


def torque_reversals(tau):
    """Samples where a torque's increment changes sign: chattering flips every sample."""
    d = np.diff(tau, axis=0)
    significant = np.abs(d) > 1e-6 * np.abs(tau).max(axis=0)
    flips = (d[1:] * d[:-1] < 0) & significant[1:] & significant[:-1]
    return flips.sum(axis=0)


def test_position_tracking(paper):
    # Measured 0.909 mm (max |e_p|, both paths); the limit leaves a 30 % margin.
    assert np.max(np.abs(paper.e_p)) <= 1.2e-3


def test_force_tracking_outside_transients(paper):
    t, e_f = paper.t, np.abs(paper.e_f[:, 0])
    outside = ~((t < 0.1) | ((t >= 1.9) & (t <= 2.1)))
    # Measured max 0.246 N outside the transients and rms 0.179 N over the whole run
    # (the README's 0.18 N); the limits leave about 40 % margin.
    assert np.max(e_f[outside]) <= 0.35
    assert np.sqrt(np.mean(paper.e_f[:, 0] ** 2)) <= 0.25
    # The friction reversal at t = 2 s is visible (the paper's "sudden changes").
    assert np.max(e_f[(t >= 1.9) & (t <= 2.1)]) > 5 * np.max(e_f[outside & (t > 1.0)])


def test_contact_kept_and_surface_held(paper):
    s = paper.summary()
    assert s["contact_lost"] is False and not s["events"]
    assert s["max_constraint_residual"] <= 1e-8
    assert s["min_force"] > 0


def test_no_chattering(paper):
    assert np.all(torque_reversals(paper.tau) < 0.01 * len(paper.t))


def test_thin_boundary_layer_chatters():
    # The chattering measure can fail: without a real boundary layer the torque flips.
    thin = run("ums2_paper", "controller.boundary_layer=0.0001", "duration=1.0")
    assert np.any(torque_reversals(thin.tau) > 0.05 * len(thin.t))


def test_robust_term_earns_its_place(paper, nominal):
    assert np.max(np.abs(nominal.e_p)) >= 10 * np.max(np.abs(paper.e_p))


def test_reaching_before_bound(reaching):
    s = reaching.summary()
    assert np.linalg.norm(reaching.s[0]) > 10 * reaching.boundary_layer
    assert s["reaching_time"] is not None
    assert 0 < s["reaching_time"] < s["reaching_time_bound"]
    # After reaching, s stays in (a level set around) the boundary layer.
    after = reaching.t >= s["reaching_time"]
    assert np.max(np.linalg.norm(reaching.s[after], axis=1)) <= 2 * reaching.boundary_layer
    # The reaching transient: a large initial position error that decays.
    assert np.max(np.abs(reaching.e_p[:10])) == pytest.approx(0.1, abs=1e-3)
    assert np.max(np.abs(reaching.e_p[reaching.t > 1.0])) < 5e-3


def test_reaching_envelope_holds(reaching):
    from vsc_force.scenarios.experiment import build_experiment as build

    exp = build(Scenario.load("ums2_paper_reaching"))
    cert = exp.check().reaching
    s_norm = np.linalg.norm(reaching.s, axis=1)
    before = reaching.t < reaching.summary()["reaching_time"]
    assert np.all(s_norm[before] <= cert.envelope(reaching.t[before]) + 1e-9)


def test_check_reproduces_paper_bounds():
    report = build_experiment(Scenario.load("ums2_paper")).check()
    b = report.bounds_computed
    assert b.delta_M == pytest.approx(5.49, abs=0.01)
    assert b.delta_C == pytest.approx(0.0, abs=1e-9)
    assert b.delta_g == pytest.approx(19.6, abs=0.01)
    assert b.delta_B == pytest.approx(0.232, abs=0.001)
    assert b.gamma == pytest.approx(0.300, abs=0.001)
    assert b.delta_F == pytest.approx(16.4, abs=0.05)
    assert report.gamma_ok
    assert report.reaching.t_r == 0.0
    d = report.as_dict()
    assert set(d["bounds_configured"]) == set(d["bounds_computed"]) == {
        "delta_M", "delta_C", "delta_g", "delta_B", "delta_F", "gamma"}
    assert set(d["contact_certificate"]) >= {"c5_max", "c6", "holds"}
