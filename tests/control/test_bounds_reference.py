"""Bounds of Eq. (14) with C ≠ 0: a UR5 whose true links are 1.5x the estimate.

The references are computed here directly with Pinocchio (``crba``,
``computeCoriolisMatrix``, ``computeGeneralizedGravity``) at the states
:func:`compute_bounds` samples, which are rebuilt independently: Φ = z - z0 (a horizontal
plane), Ψ = five joint angles (all but the shoulder lift), so that

    J_q = [nᵀ J_p(q); the five unit rows],   dJ_q/dt = [nᵀ dJ_p/dt; 0]

with dJ_p/dt by central differences along v. The r-space terms follow Eqs. (10) and (17):
M(r) = J_q⁻ᵀ M J_q⁻¹, C(r) = J_q⁻ᵀ C J_q⁻¹ - M(r) dJ_q/dt J_q⁻¹, g(r) = J_q⁻ᵀ g, and the
bound of one world sample is Remark 1's ‖E‖ with E = |Δ| entry-wise (Eq. 15).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vsc_force import (
    ConstraintCoordinates,
    ForceSelection,
    JointCoordinate,
    Plane,
    Robot,
    SurfaceStack,
)
from vsc_force.control.bounds import WorldSample, compute_bounds
from vsc_force.model.trajectories import Cosine

FRAME = "tool0"
PSI_JOINTS = (0, 2, 3, 4, 5)          # every joint but the shoulder lift (index 1)
Q0 = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.2])
TIMES = np.linspace(0.0, 2.0, 9)
SCALE = 1.5
NORMAL = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def setup():
    estimate = Robot.load("ur5")
    true = estimate.with_link_masses(scales={name: SCALE for name in estimate.link_names})
    z0 = float(estimate.frame_position(Q0, FRAME)[2])
    surfaces = SurfaceStack([Plane([0.0, 0.0, z0], NORMAL)])
    psi = [JointCoordinate(estimate.joint_names[j]) for j in PSI_JOINTS]
    traj = Cosine(Q0[list(PSI_JOINTS)], [0.2, -0.15, 0.1, 0.2, 0.3], [1.3, 2.0, 1.1, 1.7, 0.9])
    report = compute_bounds(
        [WorldSample(ConstraintCoordinates(true, FRAME, surfaces, psi))],
        ConstraintCoordinates(estimate, FRAME, surfaces, psi), ForceSelection(kind="normal"),
        traj, TIMES, Q0)
    return estimate, true, z0, traj, report


def tool_jacobian(model, q):
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    fid = model.getFrameId(FRAME)
    return (data.oMf[fid].translation.copy(),
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3].copy())


def jq_of(model, q):
    Jq = np.zeros((6, 6))
    Jq[0] = NORMAL @ tool_jacobian(model, q)[1]
    for row, j in enumerate(PSI_JOINTS, start=1):
        Jq[row, j] = 1.0
    return Jq


def state_on_track(model, z0, traj, t):
    """q with z(q) = z0 and the Ψ joints at r_pd(t) (1-D Newton on the shoulder lift)."""
    r, dr, _ = traj(t)
    q = Q0.copy()
    q[list(PSI_JOINTS)] = r
    for _ in range(50):
        p, J = tool_jacobian(model, q)
        q[1] -= (p[2] - z0) / J[2, 1]
        if abs(p[2] - z0) < 1e-13:
            break
    v = np.linalg.solve(jq_of(model, q), np.concatenate([[0.0], dr]))
    return q, v


def r_space(model, q, v, dJq):
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, v).copy()
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    Jinv = np.linalg.inv(jq_of(model, q))
    Mr = Jinv.T @ M @ Jinv                                          # Eq. 10
    return Mr, Jinv.T @ C @ Jinv - Mr @ dJq @ Jinv, Jinv.T @ g


def references(estimate, true, z0, traj):
    out = {"dC": [], "dg": [], "dM": [], "C": [], "eig": []}
    for t in TIMES:
        q, v = state_on_track(true.model, z0, traj, t)
        h = 1e-6
        dJp = (tool_jacobian(true.model, pin.integrate(true.model, q, h * v))[1]
               - tool_jacobian(true.model, pin.integrate(true.model, q, -h * v))[1]) / (2 * h)
        dJq = np.zeros((6, 6))
        dJq[0] = NORMAL @ dJp
        M, C, g = r_space(true.model, q, v, dJq)
        Mh, Ch, gh = r_space(estimate.model, q, v, dJq)
        out["dC"].append(np.linalg.norm(np.abs(C - Ch), 2))        # Remark 1, Eq. 15
        out["dg"].append(np.linalg.norm(g - gh))
        out["dM"].append(np.linalg.norm(np.abs(M - Mh), 2))
        out["C"].append(np.linalg.norm(C, 2))
        out["eig"].extend(np.linalg.eigvalsh(M)[[0, -1]])
    return {k: np.array(v) for k, v in out.items()}


def test_delta_c_and_delta_g_against_pinocchio(setup):
    estimate, true, z0, traj, report = setup
    ref = references(estimate, true, z0, traj)
    b = report.bounds
    assert ref["dC"].max() > 0.05                  # C ≠ 0: δ_C is not a zero to match
    assert b.delta_C == pytest.approx(ref["dC"].max(), rel=1e-5)
    assert b.delta_g == pytest.approx(ref["dg"].max(), rel=1e-9)
    assert b.delta_M == pytest.approx(ref["dM"].max(), rel=1e-9)
    assert report.norm_C == pytest.approx(ref["C"].max(), rel=1e-5)
    assert report.k_r_min == pytest.approx(ref["eig"].min(), rel=1e-9)
    assert report.k_r_max == pytest.approx(ref["eig"].max(), rel=1e-9)
    assert report.where["delta_C"] == TIMES[int(np.argmax(ref["dC"]))]


def test_scaled_links_scale_every_term(setup):
    # A uniform 1.5x of every link scales M, C, g, hence ΔX = 0.5 X̂ (a closed form).
    _, _, _, _, report = setup
    b = report.bounds
    assert b.delta_g == pytest.approx((SCALE - 1) * report.norm_g_hat, rel=1e-9)
    assert b.delta_C >= (SCALE - 1) * report.norm_C_hat * (1 - 1e-9)
    assert report.norm_C == pytest.approx(SCALE * report.norm_C_hat, rel=1e-9)
    assert b.gamma == pytest.approx(0.0, abs=1e-12)     # Φ̂ = Φ: Ĵ_q = J_q
    assert b.delta_B == pytest.approx(0.0, abs=1e-12) and b.delta_F == 0.0
