"""The control law against a hand-derived UMS-2 reference (Eqs. 19, 21-25, Remark 6).

The reference below is written from the paper alone, with numpy and no library code. For
the estimate of Section 5 (α̂ = 0, m̂2 = 8 kg, Eqs. 47-48) and r = [x, y] (q = [y, x]):

    M̂(r) = diag(8, 18),  Ĉ = 0,  ĝ(r) = [0, 18·9.8] = [0, 176.4],  B̂(r) = [1, 0]ᵀ,
    Ĵ_q = [[0, 1], [1, 0]],  dĴ_q/dt = 0,

so τ = Ĵ_qᵀ (T1 + T2) only swaps the two components of T1 + T2. Both controller paths
(numpy and compiled) are held to it over steps of uneven length, inside and outside the
boundary layer, and the force integral of Eq. (21) to an independent trapezoid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsc_force import (
    ConstraintCoordinates,
    ForceSelection,
    Plane,
    PositionCoordinate,
    Robot,
    SurfaceStack,
)
from vsc_force.control.bounds import RobustBounds
from vsc_force.control.controller import build_controller
from vsc_force.model.trajectories import Cosine

# Hand-written constants of Section 5 (Eqs. 41, 47-49), not read from the library.
M_HAT = np.diag([8.0, 18.0])
G_HAT = np.array([0.0, 18.0 * 9.8])
B_HAT = np.array([1.0, 0.0])
JQ = np.array([[0.0, 1.0], [1.0, 0.0]])
KF, KP, KS, EPS1 = 0.1, 20.0, 10.0, 1.0
# δ_C > 0 although C ≡ 0 on the UMS-2, so that every term of Eq. (25) is alive.
DM, DC, DG, DB, DF, GAMMA = 5.49, 0.7, 19.6, 0.232, 19.6, 0.3
BOUNDS = RobustBounds(delta_M=DM, delta_C=DC, delta_g=DG, delta_B=DB, delta_F=DF,
                      gamma=GAMMA)


def r_pd(t):
    """r_pd = 0.3 (1 - cos(π t / 2)) [m] and its two derivatives (Section 5)."""
    w = 0.5 * math.pi
    return 0.3 - 0.3 * math.cos(w * t), 0.3 * w * math.sin(w * t), 0.3 * w * w * math.cos(w * t)


def f_d(t):
    """f_d = 30 + 10 cos(π t) [N] (Section 5)."""
    return 30.0 + 10.0 * math.cos(math.pi * t)


def hand_torque(t, q, v, f, integral, delta):
    """τ of Eqs. (21)-(25) with the boundary layer Δ; returns (τ, s, ε)."""
    y = q[0]
    y_dot = v[0]
    rp, drp, ddrp = r_pd(t)
    e_p = y - rp                                         # Eq. 19
    de_p = y_dot - drp
    e_f = f - f_d(t)
    s = np.array([KF * integral, de_p + KP * e_p])        # Eq. 21
    rdot_eq = np.array([-s[0], drp - KP * e_p])           # Eq. 24
    rddot_eq = np.array([-KF * e_f, ddrp - KP * de_p])
    T1 = M_HAT @ rddot_eq + G_HAT + B_HAT * f - KS * s    # Eq. 23 (Ĉ = 0)
    eps = (DM * np.linalg.norm(rddot_eq) + DC * np.linalg.norm(rdot_eq) + DG + DF
           + DB * abs(f) + GAMMA * np.linalg.norm(T1) + EPS1) / (1.0 - GAMMA)   # Eq. 25
    ns = np.linalg.norm(s)
    T2 = -eps * s / (ns if ns > delta else delta)         # Eq. 23, Remark 6
    return JQ.T @ (T1 + T2), s, eps


@pytest.fixture(params=["numpy", "compiled"])
def path(request):
    return request.param


def controller(path: str, delta: float):
    robot = Robot.load("ums2", gravity=[0.0, -9.8, 0.0]).with_link_masses({"arm": 8.0})
    coords = ConstraintCoordinates(robot, "tool", SurfaceStack([Plane([0, 0, 0], [1, 0, 0])]),
                                   [PositionCoordinate([0, 1, 0])])
    ctrl = build_controller(coords, ForceSelection.along([1, 0, 0]),
                            Cosine([0.3], [-0.3], np.pi / 2), Cosine([30.0], [10.0], np.pi),
                            BOUNDS, Kf=KF, Kp=KP, Ks=KS, eps1=EPS1, boundary_layer=delta,
                            jit=False if path == "numpy" else None, conditioned=False)
    if path == "compiled" and ctrl.path != "compiled":
        pytest.skip(f"compiled controller unavailable: {ctrl.jit_reason}")
    return ctrl


def uneven_times(n, rng):
    return np.concatenate([[0.0], np.cumsum(rng.uniform(0.0003, 0.004, size=n - 1))])


def near_track(t, rng, scale):
    """A state (q, v) whose errors are about ``scale`` (0.02 stays inside Δ = 0.1)."""
    rp, drp, _ = r_pd(t)
    y = rp + scale * rng.uniform(-1, 1) * 1e-2
    y_dot = drp + scale * rng.uniform(-1, 1)
    return np.array([y, 1e-3 * rng.uniform(-1, 1)]), np.array([y_dot, 0.05 * rng.normal()])


@pytest.mark.parametrize("delta", [0.1, 1e3])
def test_torque_matches_hand_derivation(path, delta):
    ctrl = controller(path, delta)
    rng = np.random.default_rng(17)
    times = uneven_times(40, rng)
    integral, last = 0.0, None
    inside = outside = 0
    for k, t in enumerate(times):
        q, v = near_track(t, rng, 0.02 if k % 2 else 1.0)
        f = f_d(t) + rng.uniform(-8.0, 8.0)
        e_f = f - f_d(t)
        if last is not None:
            integral += 0.5 * (t - last[0]) * (e_f + last[1])
        last = (t, e_f)
        tau_ref, s_ref, eps_ref = hand_torque(t, q, v, f, integral, delta)
        tau = ctrl.step(t, q, v, np.array([f]))
        assert np.allclose(tau, tau_ref, rtol=1e-11, atol=1e-9), (k, tau, tau_ref)
        assert np.allclose(ctrl.log.s, s_ref, rtol=1e-11, atol=1e-13)
        assert ctrl.log.eps == pytest.approx(eps_ref, rel=1e-12)
        if np.linalg.norm(s_ref) > delta:
            outside += 1
        else:
            inside += 1
    assert inside >= 10                       # both sides of the layer were exercised
    assert outside >= 10 or delta > 1.0


def test_every_term_of_eq25_moves_the_torque(path):
    # An ε short of any term of Eq. (25) misses the reference by more than 1e-3 N.
    ctrl = controller(path, 0.1)
    t, q, v, f = 0.7, np.array([0.41, 0.002]), np.array([0.3, 0.01]), 27.0
    tau = ctrl.step(t, q, v, np.array([f]))
    tau_ref, s, _ = hand_torque(t, q, v, f, 0.0, 0.1)
    assert np.allclose(tau, tau_ref, rtol=1e-12)
    unit = JQ.T @ (s / max(np.linalg.norm(s), 0.1))
    for term in (GAMMA * np.linalg.norm(tau_ref), DB * f, DG, DF, EPS1):
        assert np.linalg.norm(term / (1 - GAMMA) * unit) > 1e-3


def test_force_integral_is_a_trapezoid_over_uneven_samples(path):
    ctrl = controller(path, 0.1)
    rng = np.random.default_rng(5)
    times = uneven_times(60, rng)
    e_f = rng.uniform(-5.0, 5.0, size=times.size) + 3.0 * np.sin(7.0 * times)
    for t, e in zip(times, e_f, strict=True):
        rp, drp, _ = r_pd(t)
        ctrl.step(float(t), np.array([rp, 0.0]), np.array([drp, 0.0]), np.array([f_d(t) + e]))
    trapezoid = float(np.sum(0.5 * np.diff(times) * (e_f[1:] + e_f[:-1])))
    rectangle = float(np.sum(np.diff(times) * e_f[1:]))
    assert abs(trapezoid - rectangle) > 1e-3  # the two rules are told apart
    assert ctrl.integral[0] == pytest.approx(trapezoid, rel=1e-12, abs=1e-14)
    assert ctrl.log.s[0] == pytest.approx(KF * trapezoid, rel=1e-12, abs=1e-14)
    ctrl.reset()
    assert ctrl.integral[0] == 0.0
