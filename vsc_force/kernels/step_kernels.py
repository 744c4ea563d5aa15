"""The compiled controller step: Eqs. (6)-(8) and (21)-(25) in one numba kernel.

:func:`vsc_step` does, after Pinocchio has filled M, C, g, the world joint Jacobians J and
their time variation J̇ (``crba``, ``computeGeneralizedGravity``,
``computeCoriolisMatrix``), the rest of one controller sample: the contact point and its
Jacobians, the surfaces (Eq. 3), r, J_q, J̇_q (Eqs. 6-8) with the Ψ rows, the
trajectories, s (Eq. 21), ṙ_eq and r̈_eq (Eq. 24), τ (Eq. 23) and ε (Eq. 25). The shared
math is in :mod:`~vsc_force.kernels.primitives`; every parameter comes packed in ``ipar``
and ``fpar`` and every intermediate lives in rows of the work matrix ``W``, at the offsets
of :data:`STEP` (filled by :mod:`vsc_force.kernels.packing`): the kernel allocates nothing.
"""

from __future__ import annotations

import math

from . import primitives as prim
from . import trajectory_kernels as traj
from .jit import LazyKernels
from .layout import (
    INPUT_MAX,
    PSI_FSTRIDE,
    PSI_ISTRIDE,
    PSI_JOINT,
    PSI_POSITION,
    SURF_STRIDE,
    SURFACE_OK,
    Layout,
)

kernel = LazyKernels(globals())

# ---------------------------------------------------------------- ipar header
STEP = Layout(arrays=("f", "w"))
"""ipar's header: scalars, then the offsets of the ipar/fpar segments and W's regions."""
H_NV, H_NQ, H_M = STEP.scalar("nv"), STEP.scalar("nq"), STEP.scalar("m")
H_KIND, H_SEL = STEP.scalar("kind"), STEP.scalar("selection")   # KIND_*, SEL_*
H_NSLOT = STEP.scalar("slots")        # frames read: slot 0 is the contact frame
H_SURF_I = STEP.segment("i", "surface codes")         # m SURF_* codes
H_SURF_F = STEP.segment("f", "surfaces")              # m records of SURF_STRIDE
H_PSI_I = STEP.segment("i", "psi ints")               # nv - m records of PSI_ISTRIDE
H_PSI_F = STEP.segment("f", "psi floats")             # nv - m records of PSI_FSTRIDE
H_MASK_I = STEP.segment("i", "slot masks")            # NSLOT x nv (the frames' supports)
H_SUP_I = STEP.segment("i", "contact columns")        # columns moving the contact frame
H_NSUP = STEP.scalar("contact column count")
H_SLOT_F = STEP.segment("f", "slot placements")       # local rotation, translation
H_TRP_I = STEP.segment("i", "position trajectory")    # TRAJ_ISTRIDE
H_TRP_F = STEP.segment("f", "position trajectory floats")
H_TRF_I = STEP.segment("i", "force trajectory")
H_TRF_F = STEP.segment("f", "force trajectory floats")
H_GAIN_F = STEP.segment("f", "gains")                 # Kf (m), Kp (nv - m), Ks (nv), ε1, Δ
H_BOUND_F = STEP.segment("f", "bounds")               # δ_M, δ_C, δ_g, δ_B, δ_F, γ
H_SEL_F = STEP.segment("f", "selection directions")   # T (m x 3) for SEL_DIRECTION

KIND_VSC, KIND_NOMINAL, KIND_NONE = 0, 1, 2
SEL_NORMAL, SEL_DIRECTION = 0, 1
SLOT_FSTRIDE = 12  # local rotation (row-major), local translation
MAX_SLOTS = 4      # the rotation tuple always has this length (one compiled signature)

STATUS_OK, STATUS_NOT_FINITE, STATUS_BAD_INPUT = SURFACE_OK, 3, 4  # or a layout.SURFACE_* code
ROW_SIZES: dict[str, tuple[int, int, int, int]] = {}
"""Rows of each region of W as (a, b, c, d): a + b nv + c m + d NSLOT."""


def _rows(name: str, a: int = 0, nv: int = 0, m: int = 0, slots: int = 0) -> int:
    ROW_SIZES[name] = (a, nv, m, slots)
    return STEP.segment("w", name)


R_JQ, R_DJQ, R_LU = _rows("Jq", nv=1), _rows("dJq", nv=1), _rows("LU", nv=1)
R_JL, R_DJL, R_ROT = _rows("J_lin", a=3), _rows("dJ_lin", a=3), _rows("rotation", a=3)
R_JA, R_DJA, R_RF = _rows("J_ang", slots=3), _rows("dJ_ang", slots=3), _rows("R", slots=3)
R_D, R_DD, R_TD = _rows("D", m=1), _rows("dD", m=1), _rows("TD", m=1)
(R_R, R_RDOT, R_P, R_PDOT, R_PIV, R_A, R_B, R_TMP, R_TAU1, R_T1, R_TAU, R_S, R_RDEQ,
 R_RDDEQ, R_RPD, R_DRPD, R_DDRPD, R_FD, R_FD1, R_FD2, R_EP, R_DEP, R_EF, R_INT, R_LEF,
 R_UNIT, R_FH, R_Y, R_SC, R_V3) = (_rows(name, a=1) for name in (
     "r", "r_dot", "p", "p_dot", "pivots", "a", "b", "tmp", "tau1", "T1", "tau", "s",
     "r_dot_eq", "r_ddot_eq", "r_pd", "r_pd'", "r_pd''", "f_d", "f_d'", "f_d''", "e_p",
     "e_p'", "e_f", "integral", "last e_f", "unit", "F_hat", "y", "scalars", "v3"))
SC_LAST_T, SC_HAS_LAST, SC_EPS = 0, 1, 2   # entries of the scalar row R_SC


@kernel
def _norm(x, n):
    """‖x[:n]‖."""
    acc = 0.0
    for i in range(n):
        acc += x[i] * x[i]
    return math.sqrt(acc)


@kernel
def matrix_to_rpy(R, out):
    """``pin.rpy.matrixToRpy``: Eigen's eulerAngles(2, 1, 0) reversed, pitch in [-π/2, π/2]."""
    pi = math.pi
    a0 = math.atan2(R[1, 0], R[0, 0])
    c2 = math.sqrt(R[2, 2] * R[2, 2] + R[2, 1] * R[2, 1])
    if a0 < 0.0:
        a0 += pi
        a1 = math.atan2(-R[2, 0], -c2)
    else:
        a1 = math.atan2(-R[2, 0], c2)
    s1 = math.sin(a0)
    c1 = math.cos(a0)
    a2 = math.atan2(s1 * R[0, 2] - c1 * R[1, 2], c1 * R[1, 1] - s1 * R[0, 1])
    roll, pitch, yaw = a2, a1, a0
    if pitch < -pi / 2:
        pitch += 2 * pi
    if pitch > pi / 2:
        pitch = pi - pitch
        roll = roll + pi if roll < 0.0 else roll - pi
        yaw -= pi
    out[0], out[1], out[2] = roll, pitch, yaw


@kernel
def _frames(v, J, dJ, rots, trans, ipar, fpar, W):
    """p, J_p, J̇_p of the contact frame and R, J_ang, J̇_ang of every slot (module doc)."""
    nv = ipar[H_NV]
    ns = ipar[H_NSLOT]
    mask = ipar[H_MASK_I]
    sf = ipar[H_SLOT_F]
    p = W[ipar[R_P]]
    pdot = W[ipar[R_PDOT]]
    Jl = W[ipar[R_JL]:ipar[R_JL] + 3]
    dJl = W[ipar[R_DJL]:ipar[R_DJL] + 3]
    R0 = rots[0]
    for i in range(3):
        acc = trans[i]
        for k in range(3):
            acc += R0[i, k] * fpar[sf + 9 + k]
        p[i] = acc
    cols = ipar[ipar[H_SUP_I]:ipar[H_SUP_I] + ipar[H_NSUP]]
    prim.point_jacobian(J, p, cols, Jl)  # the other columns stay zero
    for i in range(3):
        acc = 0.0
        for j in range(nv):
            acc += Jl[i, j] * v[j]
        pdot[i] = acc
    prim.point_jacobian_rate(J, dJ, p, pdot, cols, dJl)
    Ja = W[ipar[R_JA]:ipar[R_JA] + 3 * ns]
    dJa = W[ipar[R_DJA]:ipar[R_DJA] + 3 * ns]
    Rf = W[ipar[R_RF]:ipar[R_RF] + 3 * ns]
    for s in range(ns):
        ms = mask + s * nv
        for j in range(nv):
            on = ipar[ms + j] != 0
            for i in range(3):
                Ja[3 * s + i, j] = J[3 + i, j] if on else 0.0
                dJa[3 * s + i, j] = dJ[3 + i, j] if on else 0.0
        Ri = rots[s]
        o = sf + s * SLOT_FSTRIDE
        for i in range(3):
            for k in range(3):
                acc = 0.0
                for c in range(3):
                    acc += Ri[i, c] * fpar[o + 3 * c + k]
                Rf[3 * s + i, k] = acc


@kernel
def _surfaces(ipar, fpar, W):
    """Φ, D, Ḋ at p, ṗ and the first m rows of r, J_q, J̇_q (Eqs. 3, 6, 8)."""
    nv = ipar[H_NV]
    m = ipar[H_M]
    p = W[ipar[R_P]]
    pdot = W[ipar[R_PDOT]]
    Jl = W[ipar[R_JL]:ipar[R_JL] + 3]
    dJl = W[ipar[R_DJL]:ipar[R_DJL] + 3]
    D = W[ipar[R_D]:ipar[R_D] + m]
    dD = W[ipar[R_DD]:ipar[R_DD] + m]
    r = W[ipar[R_R]]
    Jq = W[ipar[R_JQ]:ipar[R_JQ] + nv]
    dJq = W[ipar[R_DJQ]:ipar[R_DJQ] + nv]
    for i in range(m):
        o = ipar[H_SURF_F] + i * SURF_STRIDE
        status, phi, _ = prim.surface_terms(ipar[ipar[H_SURF_I] + i], fpar[o:], p, pdot,
                                            D[i], dD[i])
        if status != SURFACE_OK:
            return status
        r[i] = phi
        for j in range(nv):
            acc = 0.0
            dacc = 0.0
            for k in range(3):
                acc += D[i, k] * Jl[k, j]
                dacc += dD[i, k] * Jl[k, j] + D[i, k] * dJl[k, j]
            Jq[i, j] = acc
            dJq[i, j] = dacc
    return STATUS_OK


@kernel
def _psi(q, v, ipar, fpar, W):
    """Rows m..nv-1 of r, J_q and J̇_q: the Ψ components (vsc_force.model.coordinates)."""
    nv = ipar[H_NV]
    m = ipar[H_M]
    r = W[ipar[R_R]]
    Jq = W[ipar[R_JQ]:ipar[R_JQ] + nv]
    dJq = W[ipar[R_DJQ]:ipar[R_DJQ] + nv]
    Jl = W[ipar[R_JL]:ipar[R_JL] + 3]
    dJl = W[ipar[R_DJL]:ipar[R_DJL] + 3]
    p = W[ipar[R_P]]
    Ja = W[ipar[R_JA]:ipar[R_JA] + 3 * ipar[H_NSLOT]]
    dJa = W[ipar[R_DJA]:ipar[R_DJA] + 3 * ipar[H_NSLOT]]
    Rf = W[ipar[R_RF]:ipar[R_RF] + 3 * ipar[H_NSLOT]]
    Rr = W[ipar[R_ROT]:ipar[R_ROT] + 3]
    v3 = W[ipar[R_V3]]
    for c in range(nv - m):
        row = m + c
        pi_ = ipar[H_PSI_I] + c * PSI_ISTRIDE
        o = ipar[H_PSI_F] + c * PSI_FSTRIDE
        code = ipar[pi_]
        k = fpar[o]
        if code == PSI_JOINT:
            iq, iv = ipar[pi_ + 1], ipar[pi_ + 2]
            value = math.atan2(q[iq + 1], q[iq]) if ipar[pi_ + 3] == 2 else q[iq]
            r[row] = k * value
            for j in range(nv):
                Jq[row, j] = 0.0
                dJq[row, j] = 0.0
            Jq[row, iv] = k
        elif code == PSI_POSITION:
            # k d stored at o..o+2, the origin at o+3..o+5
            acc = 0.0
            for i in range(3):
                acc += fpar[o + i] * (p[i] - fpar[o + 3 + i])
            r[row] = acc
            for j in range(nv):
                a = 0.0
                da = 0.0
                for i in range(3):
                    a += fpar[o + i] * Jl[i, j]
                    da += fpar[o + i] * dJl[i, j]
                Jq[row, j] = a
                dJq[row, j] = da
        else:
            axis, s = ipar[pi_ + 1], ipar[pi_ + 2]
            g0 = o + 1  # R0ᵀ, row-major
            # R' = R0ᵀ R_f and ω' = R0ᵀ (J_ang v)
            for i in range(3):
                for kk in range(3):
                    acc = 0.0
                    for cc in range(3):
                        acc += fpar[g0 + 3 * i + cc] * Rf[3 * s + cc, kk]
                    Rr[i, kk] = acc
            w0 = 0.0
            w1 = 0.0
            w2 = 0.0
            for j in range(nv):
                w0 += Ja[3 * s, j] * v[j]
                w1 += Ja[3 * s + 1, j] * v[j]
                w2 += Ja[3 * s + 2, j] * v[j]
            om = (fpar[g0] * w0 + fpar[g0 + 1] * w1 + fpar[g0 + 2] * w2,
                  fpar[g0 + 3] * w0 + fpar[g0 + 4] * w1 + fpar[g0 + 5] * w2,
                  fpar[g0 + 6] * w0 + fpar[g0 + 7] * w1 + fpar[g0 + 8] * w2)
            matrix_to_rpy(Rr, v3)
            sp, cp = math.sin(v3[1]), math.cos(v3[1])
            sy, cy = math.sin(v3[2]), math.cos(v3[2])
            tp = sp / cp
            # E⁻¹ (computeRpyJacobianInverse, LOCAL_WORLD_ALIGNED), row-major
            Ei = (cy / cp, sy / cp, 0.0, -sy, cy, 0.0, cy * tp, sy * tp, 1.0)
            dp = Ei[3] * om[0] + Ei[4] * om[1] + Ei[5] * om[2]
            dy = Ei[6] * om[0] + Ei[7] * om[1] + Ei[8] * om[2]
            # Ė (computeRpyJacobianTimeDerivative, LOCAL_WORLD_ALIGNED), row-major
            Ed = (-sp * cy * dp - cp * sy * dy, -cy * dy, 0.0,
                  cp * cy * dy - sp * sy * dp, -sy * dy, 0.0, -cp * dp, 0.0, 0.0)
            e0, e1, e2 = Ei[3 * axis], Ei[3 * axis + 1], Ei[3 * axis + 2]
            # w = (E⁻¹)_k Ė E⁻¹: row k of drows = (E⁻¹)_k J̇' - w J'
            f0 = e0 * Ed[0] + e1 * Ed[3] + e2 * Ed[6]
            f1 = e0 * Ed[1] + e1 * Ed[4] + e2 * Ed[7]
            f2 = e0 * Ed[2] + e1 * Ed[5] + e2 * Ed[8]
            h0 = f0 * Ei[0] + f1 * Ei[3] + f2 * Ei[6]
            h1 = f0 * Ei[1] + f1 * Ei[4] + f2 * Ei[7]
            h2 = f0 * Ei[2] + f1 * Ei[5] + f2 * Ei[8]
            # fold R0ᵀ in: a = (E⁻¹)_k R0ᵀ, b = w R0ᵀ
            a0 = e0 * fpar[g0] + e1 * fpar[g0 + 3] + e2 * fpar[g0 + 6]
            a1 = e0 * fpar[g0 + 1] + e1 * fpar[g0 + 4] + e2 * fpar[g0 + 7]
            a2 = e0 * fpar[g0 + 2] + e1 * fpar[g0 + 5] + e2 * fpar[g0 + 8]
            b0 = h0 * fpar[g0] + h1 * fpar[g0 + 3] + h2 * fpar[g0 + 6]
            b1 = h0 * fpar[g0 + 1] + h1 * fpar[g0 + 4] + h2 * fpar[g0 + 7]
            b2 = h0 * fpar[g0 + 2] + h1 * fpar[g0 + 5] + h2 * fpar[g0 + 8]
            r[row] = k * v3[axis]
            for j in range(nv):
                x0, x1, x2 = Ja[3 * s, j], Ja[3 * s + 1, j], Ja[3 * s + 2, j]
                Jq[row, j] = k * (a0 * x0 + a1 * x1 + a2 * x2)
                dJq[row, j] = k * ((a0 * dJa[3 * s, j] + a1 * dJa[3 * s + 1, j]
                                    + a2 * dJa[3 * s + 2, j]) - (b0 * x0 + b1 * x1 + b2 * x2))


# ---------------------------------------------------------------- the step
@kernel
def _finite_status(x, n):
    """STATUS_OK when x[:n] is finite, else STATUS_NOT_FINITE."""
    for i in range(n):
        if not math.isfinite(x[i]):
            return STATUS_NOT_FINITE
    return STATUS_OK


@kernel
def _inputs_status(q, v, f):
    """STATUS_BAD_INPUT when an entry of q, v or f is not finite or above INPUT_MAX."""
    for x in (q, v, f):
        for i in range(x.shape[0]):
            if not abs(x[i]) <= INPUT_MAX:  # NaN fails the comparison too
                return STATUS_BAD_INPUT
    return STATUS_OK


@kernel
def vsc_step(t, q, v, f, M, C, g, J, dJ, rots, trans, ipar, fpar, W):
    """One controller sample; τ is left in row R_TAU of W, the log in its rows.

    Args:
        t: Sample time [s].
        q: Configuration (nq).
        v: Velocity (nv).
        f: Force reading (m) [N].
        M: ``data.M`` after ``crba`` (upper triangle read).
        C: ``data.C`` after ``computeCoriolisMatrix``.
        g: ``data.g`` after ``computeGeneralizedGravity``.
        J: ``data.J``, world joint Jacobians (6 x nv).
        dJ: ``data.dJ``, their time variation (6 x nv).
        rots: World rotations of the slots' parent joints (``data.oMi[i].rotation``).
        trans: World translation of the contact frame's parent joint.
        ipar: Integer parameters (:data:`STEP`).
        fpar: Float parameters.
        W: Work matrix (state, log, scratch).

    Returns:
        A STATUS_* code: 0; STATUS_BAD_INPUT (nothing changed) for a non-finite or too large
        entry of q, v or f; or the surface that is not differentiable at p.
    """
    if _inputs_status(q, v, f) != STATUS_OK:
        return STATUS_BAD_INPUT
    nv, m, kind = ipar[H_NV], ipar[H_M], ipar[H_KIND]
    n = nv - m
    _frames(v, J, dJ, rots, trans, ipar, fpar, W)
    status = _surfaces(ipar, fpar, W)
    if status != STATUS_OK:
        return status
    _psi(q, v, ipar, fpar, W)
    r = W[ipar[R_R]]
    rdot = W[ipar[R_RDOT]]
    Jq = W[ipar[R_JQ]:ipar[R_JQ] + nv]
    dJq = W[ipar[R_DJQ]:ipar[R_DJQ] + nv]
    for i in range(nv):
        acc = 0.0
        for j in range(nv):
            acc += Jq[i, j] * v[j]
        rdot[i] = acc
    # Trajectories (a TRAJ_EXTERNAL one was written into its rows by the caller).
    r_pd = W[ipar[R_RPD]]
    dr_pd = W[ipar[R_DRPD]]
    ddr_pd = W[ipar[R_DDRPD]]
    f_d = W[ipar[R_FD]]
    traj.trajectory(t, ipar, fpar, ipar[H_TRP_I], ipar[H_TRP_F], r_pd, dr_pd, ddr_pd)
    traj.trajectory(t, ipar, fpar, ipar[H_TRF_I], ipar[H_TRF_F], f_d, W[ipar[R_FD1]],
               W[ipar[R_FD2]])
    # Errors (Eq. 19), the force integral (trapezoid), s (Eq. 21), ṙ_eq, r̈_eq (Eq. 24).
    gf = ipar[H_GAIN_F]
    e_p = W[ipar[R_EP]]
    de_p = W[ipar[R_DEP]]
    e_f = W[ipar[R_EF]]
    integral = W[ipar[R_INT]]
    last_e_f = W[ipar[R_LEF]]
    sc = W[ipar[R_SC]]
    s = W[ipar[R_S]]
    rdeq = W[ipar[R_RDEQ]]
    rddeq = W[ipar[R_RDDEQ]]
    for i in range(n):
        e_p[i] = r[m + i] - r_pd[i]
        de_p[i] = rdot[m + i] - dr_pd[i]
    for i in range(m):
        e_f[i] = f[i] - f_d[i]
    if sc[SC_HAS_LAST] != 0.0:
        half_dt = 0.5 * (t - sc[SC_LAST_T])
        for i in range(m):
            integral[i] = integral[i] + half_dt * (e_f[i] + last_e_f[i])
    sc[SC_LAST_T] = t
    sc[SC_HAS_LAST] = 1.0
    sc[SC_EPS] = 0.0
    for i in range(m):
        last_e_f[i] = e_f[i]
        s[i] = fpar[gf + i] * integral[i]
        rdeq[i] = -s[i]
        rddeq[i] = -fpar[gf + i] * e_f[i]
    for i in range(n):
        kp = fpar[gf + m + i]
        s[m + i] = de_p[i] + kp * e_p[i]
        rdeq[m + i] = dr_pd[i] - kp * e_p[i]
        rddeq[m + i] = ddr_pd[i] - kp * de_p[i]
    tau = W[ipar[R_TAU]]
    if kind == KIND_NONE:
        for i in range(nv):
            tau[i] = 0.0
        return _finite_status(s, nv)
    # a = J_q⁻¹ ṙ_eq, b = J_q⁻¹ (r̈_eq - J̇_q a) from one LU of J_q.
    LU = W[ipar[R_LU]:ipar[R_LU] + nv]
    piv = W[ipar[R_PIV]]
    for i in range(nv):
        for j in range(nv):
            LU[i, j] = Jq[i, j]
    prim.lu_factor(LU, nv, piv)
    a = W[ipar[R_A]]
    b = W[ipar[R_B]]
    for i in range(nv):
        a[i] = rdeq[i]
    prim.lu_solve(LU, nv, piv, a)
    for i in range(nv):
        acc = rddeq[i]
        for j in range(nv):
            acc -= dJq[i, j] * a[j]
        b[i] = acc
    prim.lu_solve(LU, nv, piv, b)
    # F̂ = Dᵀ (T Dᵀ)⁻¹ f (L̂ = D̂ᵀ, μ̂ = 0).
    D = W[ipar[R_D]:ipar[R_D] + m]
    TD = W[ipar[R_TD]:ipar[R_TD] + m]
    y = W[ipar[R_Y]]
    fh = W[ipar[R_FH]]
    tmp = W[ipar[R_TMP]]
    so = ipar[H_SEL_F]
    for i in range(m):
        if ipar[H_SEL] == SEL_NORMAL:
            w = math.sqrt(D[i, 0] * D[i, 0] + D[i, 1] * D[i, 1] + D[i, 2] * D[i, 2])
            t0, t1, t2 = D[i, 0] / w, D[i, 1] / w, D[i, 2] / w
        else:
            t0, t1, t2 = fpar[so + 3 * i], fpar[so + 3 * i + 1], fpar[so + 3 * i + 2]
        for j in range(m):
            TD[i, j] = t0 * D[j, 0] + t1 * D[j, 1] + t2 * D[j, 2]
        y[i] = f[i]
    prim.lu_factor(TD, m, tmp)
    prim.lu_solve(TD, m, tmp, y)
    for k in range(3):
        acc = 0.0
        for i in range(m):
            acc += D[i, k] * y[i]
        fh[k] = acc
    # Ĵ_qᵀ T1 = M b + C a + g + J_pᵀ F̂ - J_qᵀ K_s s.
    Jl = W[ipar[R_JL]:ipar[R_JL] + 3]
    tau1 = W[ipar[R_TAU1]]
    ks = gf + m + n
    for i in range(nv):
        tmp[i] = fpar[ks + i] * s[i]
    for i in range(nv):
        acc = g[i]
        for j in range(nv):
            mij = M[i, j] if i <= j else M[j, i]
            acc += mij * b[j] + C[i, j] * a[j]
        acc += Jl[0, i] * fh[0] + Jl[1, i] * fh[1] + Jl[2, i] * fh[2]
        for j in range(nv):
            acc -= Jq[j, i] * tmp[j]
        tau1[i] = acc
    if kind == KIND_NOMINAL:
        for i in range(nv):
            tau[i] = tau1[i]
        return _finite_status(tau, nv)
    # T1 = J_q⁻ᵀ (J_qᵀ T1), ε (Eq. 25), the boundary layer (Remark 6), τ (Eq. 23).
    T1 = W[ipar[R_T1]]
    for i in range(nv):
        T1[i] = tau1[i]
    prim.lu_solve_transposed(LU, nv, piv, T1)
    bo = ipar[H_BOUND_F]
    gamma = fpar[bo + 5]
    eps1 = fpar[ks + nv]
    delta = fpar[ks + nv + 1]
    eps = (fpar[bo] * _norm(rddeq, nv) + fpar[bo + 1] * _norm(rdeq, nv) + fpar[bo + 2]
           + fpar[bo + 4] + fpar[bo + 3] * _norm(f, m) + gamma * _norm(T1, nv)
           + eps1) / (1.0 - gamma)
    sc[SC_EPS] = eps
    ns = _norm(s, nv)
    scale = eps / ns if ns > delta else eps / delta
    unit = W[ipar[R_UNIT]]
    for i in range(nv):
        unit[i] = scale * s[i]
    for i in range(nv):
        acc = tau1[i]
        for j in range(nv):
            acc -= Jq[j, i] * unit[j]
        tau[i] = acc
    return _finite_status(tau, nv)


def ensure_compiled() -> None:
    """Compile (or load from the cache) the primitives and :func:`vsc_step`, once.

    vsc_step is compiled for its one signature and locked: other argument types raise
    TypeError (the caller converts and retries).
    """
    if kernel.compiled:
        return
    from numba import types

    prim.ensure_compiled()
    traj.ensure_compiled()
    kernel.compile()
    f1, f2 = types.Array(types.float64, 1, "C"), types.Array(types.float64, 2, "F")
    dispatcher = globals()["vsc_step"]
    dispatcher.compile(types.int64(types.float64, f1, f1, f1, f2, f2, f1, f2, f2,
                                   types.UniTuple(f2, MAX_SLOTS), f1,
                                   types.Array(types.int64, 1, "C"), f1,
                                   types.Array(types.float64, 2, "C")))
    dispatcher.disable_compile()
