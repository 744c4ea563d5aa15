"""The compiled controller step: Eqs. (6)-(8) and (21)-(25) in one numba kernel.

:func:`vsc_step` does, after Pinocchio has filled M, C, g, the world joint Jacobians J and
their time variation J̇ (``crba``, ``computeGeneralizedGravity``,
``computeCoriolisMatrix``), everything else of one controller sample:

1. the contact frame's position p, its world-aligned Jacobian J_p = J_lin + J_ang x p and
   J̇_p = J̇_lin + J̇_ang x p + J_ang x ṗ (what ``getFrameJacobian`` and
   ``getFrameJacobianTimeVariation`` return in ``LOCAL_WORLD_ALIGNED``), and the rotation
   and angular Jacobians of every frame an RPY component reads;
2. the surfaces φ_i, ∇φ_i and Ḋ_i = (∇²φ_i ṗ)ᵀ of planes, spheres and cylinders (Eq. 3);
3. r = [Φ; Ψ], J_q = [D J_p; J_qp] and J̇_q (Eqs. 6-8), with the Ψ rows of joint, position
   and RPY components (``pin.rpy`` conventions, reference orientation, scale);
4. r_pd(t) and f_d(t) for cosine, constant, circle, minimum-jerk and cubic-spline tables;
5. e_p, e_f, the trapezoidal ∫e_f, s (Eq. 21), ṙ_eq and r̈_eq (Eq. 24);
6. τ = M b + C a + g + J_pᵀ F̂ - J_qᵀ K_s s (Eq. 23 without forming the r-space matrices:
   a = J_q⁻¹ ṙ_eq, b = J_q⁻¹ (r̈_eq - J̇_q a), F̂ = Dᵀ (T Dᵀ)⁻¹ f), T1 = J_q⁻ᵀ (J_qᵀ T1),
   ε of Eq. (25) and the boundary layer of Remark 6.

Every parameter comes packed in ``ipar`` (int64) and ``fpar`` (float64) and every
intermediate lives in rows of the work matrix ``W``, laid out by
:mod:`vsc_force.kernels.packing` with the constants below: the kernel allocates nothing.

All kernels live in this one module on purpose: numba's ``cache=True`` invalidates a
cached kernel when *its own file* changes, not when a function it calls in another file
does.
"""

from __future__ import annotations

import math

import numba
from numba import types

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}

# ---------------------------------------------------------------- ipar header
H_NV = 0          # nv
H_NQ = 1          # nq
H_M = 2           # m
H_KIND = 3        # KIND_*
H_SEL = 4         # SEL_*
H_NSLOT = 5       # frames read: slot 0 is the contact frame
H_SURF_I = 6      # ipar offset of the m surface codes
H_SURF_F = 7      # fpar offset of the m surface records
H_PSI_I = 8       # ipar offset of the nv - m Ψ records
H_PSI_F = 9       # fpar offset of the nv - m Ψ records
H_MASK_I = 10     # ipar offset of NSLOT x nv column masks (the frames' supports)
H_SLOT_F = 11     # fpar offset of the slot records (local placement of each frame)
H_TRP_I = 12      # ipar offset of the position trajectory record
H_TRF_I = 13      # ipar offset of the force trajectory record
H_GAIN_F = 14     # fpar offset of Kf (m), Kp (nv - m), Ks (nv), ε1, Δ
H_BOUND_F = 15    # fpar offset of δ_M, δ_C, δ_g, δ_B, δ_F, γ
H_SEL_F = 16      # fpar offset of T (m x 3, row-major) for SEL_DIRECTION
H_ROW_I = 17      # ipar offset of the row table of W
HEADER = 18

KIND_VSC, KIND_NOMINAL, KIND_NONE = 0, 1, 2
SEL_NORMAL, SEL_DIRECTION = 0, 1

SURF_PLANE, SURF_SPHERE, SURF_CYLINDER = 0, 1, 2
SURF_STRIDE = 8   # plane: p0, n; sphere: c, -, -, -, R, sign; cylinder: point, axis, R, sign

PSI_JOINT, PSI_POSITION, PSI_RPY = 0, 1, 2
PSI_ISTRIDE = 4   # code, then joint: idx_q, idx_v, nq; rpy: angle, slot
PSI_FSTRIDE = 10  # joint: k; position: k d, o; rpy: k, R0ᵀ (row-major)

SLOT_FSTRIDE = 12  # local rotation (row-major), local translation
MAX_SLOTS = 4      # the rotation tuple always has this length (one compiled signature)

TRAJ_EXTERNAL, TRAJ_COSINE, TRAJ_CONSTANT, TRAJ_CIRCLE, TRAJ_MINJERK, TRAJ_TABLE = range(6)
TRAJ_ISTRIDE = 5  # kind, dim, fpar offset, i0, i1 (circle axes; table breakpoints)

STATUS_OK, STATUS_SPHERE_CENTRE, STATUS_CYLINDER_AXIS, STATUS_NOT_FINITE = 0, 1, 2, 3

# ---------------------------------------------------------------- rows of W
# Index k of a region; its first row is ipar[ipar[H_ROW_I] + k]. ROW_SIZES gives its row
# count as (a, b, c, d): a + b nv + c m + d NSLOT.
(R_JQ, R_DJQ, R_LU, R_JL, R_DJL, R_JA, R_DJA, R_RF, R_D, R_DD, R_TD, R_ROT, R_R, R_RDOT,
 R_P, R_PDOT, R_PIV, R_A, R_B, R_TMP, R_TAU1, R_T1, R_TAU, R_S, R_RDEQ, R_RDDEQ, R_RPD,
 R_DRPD, R_DDRPD, R_FD, R_FD1, R_FD2, R_EP, R_DEP, R_EF, R_INT, R_LEF, R_UNIT, R_FH, R_Y,
 R_SC, R_V3) = range(42)
ROW_SIZES = ((0, 1, 0, 0), (0, 1, 0, 0), (0, 1, 0, 0), (3, 0, 0, 0), (3, 0, 0, 0),
             (0, 0, 0, 3), (0, 0, 0, 3), (0, 0, 0, 3), (0, 0, 1, 0), (0, 0, 1, 0),
             (0, 0, 1, 0), (3, 0, 0, 0)) + ((1, 0, 0, 0),) * 30
SC_LAST_T, SC_HAS_LAST, SC_EPS = 0, 1, 2   # entries of the scalar row R_SC


_W = types.Array(types.float64, 2, "C")
_I1 = types.Array(types.int64, 1, "C")


# ---------------------------------------------------------------- linear algebra
@numba.njit(**_JIT)
def lu_factor(A, n, piv):
    """In-place LU with partial pivoting of A[:n, :n] (P A = L U, as LAPACK getrf)."""
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            A[i, k] *= inv
            lik = A[i, k]
            if lik != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= lik * A[k, j]


@numba.njit(**_JIT)
def lu_solve(A, n, piv, x):
    """Overwrite x with A⁻¹ x from :func:`lu_factor`."""
    for k in range(n):
        p = int(piv[k])
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(n):
        acc = x[i]
        for j in range(i):
            acc -= A[i, j] * x[j]
        x[i] = acc
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]


@numba.njit(**_JIT)
def lu_solve_transposed(A, n, piv, x):
    """Overwrite x with A⁻ᵀ x from :func:`lu_factor` (Uᵀ Lᵀ P x' = x)."""
    for i in range(n):
        acc = x[i]
        for j in range(i):
            acc -= A[j, i] * x[j]
        x[i] = acc / A[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= A[j, i] * x[j]
        x[i] = acc
    for k in range(n - 1, -1, -1):
        p = int(piv[k])
        if p != k:
            x[k], x[p] = x[p], x[k]


@numba.njit(**_JIT)
def _norm(x, n):
    acc = 0.0
    for i in range(n):
        acc += x[i] * x[i]
    return math.sqrt(acc)


# ---------------------------------------------------------------- rotations
@numba.njit(**_JIT)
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


# ---------------------------------------------------------------- trajectories
@numba.njit(**_JIT)
def _smooth_step(tau):
    """h(τ) = 10τ³ - 15τ⁴ + 6τ⁵ and its first two derivatives in τ."""
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3)


@numba.njit(**_JIT)
def trajectory(t, ipar, fpar, rec, x, dx, ddx):
    """Value and two derivatives of a packed trajectory (a shifted base, module doc)."""
    kind = ipar[rec]
    dim = ipar[rec + 1]
    o = ipar[rec + 2]
    if kind == TRAJ_EXTERNAL:
        return
    b = o + dim  # the base's parameters follow the shift
    if kind == TRAJ_COSINE:
        for i in range(dim):
            a, w = fpar[b + dim + i], fpar[b + 2 * dim + i]
            arg = w * t + fpar[b + 3 * dim + i]
            c, s = math.cos(arg), math.sin(arg)
            x[i] = fpar[b + i] + a * c
            dx[i] = -a * w * s
            ddx[i] = -a * w * w * c
    elif kind == TRAJ_CONSTANT:
        for i in range(dim):
            x[i] = fpar[b + i]
            dx[i] = 0.0
            ddx[i] = 0.0
    elif kind == TRAJ_CIRCLE:
        radius, period = fpar[b + dim], fpar[b + dim + 1]
        phase, ramp = fpar[b + dim + 2], fpar[b + dim + 3]
        w = 2 * math.pi / period
        if t <= 0.0 and ramp > 0.0:
            th, dth, ddth = phase, 0.0, 0.0
        elif t >= ramp or ramp == 0.0:
            th, dth, ddth = phase + w * (t - 0.5 * ramp), w, 0.0
        else:
            tau = t / ramp
            th = phase + w * ramp * (2.5 * tau**4 - 3 * tau**5 + tau**6)
            h, dh, _ = _smooth_step(tau)
            dth = w * h
            ddth = w * dh / ramp
        for i in range(dim):
            x[i] = fpar[b + i]
            dx[i] = 0.0
            ddx[i] = 0.0
        i, j = ipar[rec + 3], ipar[rec + 4]
        c, s = math.cos(th), math.sin(th)
        x[i] += radius * c
        x[j] += radius * s
        dx[i], dx[j] = -radius * s * dth, radius * c * dth
        ddx[i] = -radius * c * dth * dth - radius * s * ddth
        ddx[j] = -radius * s * dth * dth + radius * c * ddth
    elif kind == TRAJ_MINJERK:
        duration, t0 = fpar[b + 2 * dim], fpar[b + 2 * dim + 1]
        tau = (t - t0) / duration
        for i in range(dim):
            start, goal = fpar[b + i], fpar[b + dim + i]
            if tau <= 0:
                x[i], dx[i], ddx[i] = start, 0.0, 0.0
            elif tau >= 1:
                x[i], dx[i], ddx[i] = goal, 0.0, 0.0
            else:
                h, dh, ddh = _smooth_step(tau)
                d = goal - start
                x[i] = start + d * h
                dx[i] = d * (dh / duration)
                ddx[i] = d * (ddh / duration**2)
    elif kind == TRAJ_TABLE:
        # A cubic spline as scipy's PPoly: breakpoints x_k, coefficients c[k, i, :] of
        # (t - x_i)^(3-k); held constant outside [x_0, x_K-1] (Table.__call__).
        nb = ipar[rec + 3]
        lo, hi = fpar[b], fpar[b + nb - 1]
        outside = t <= lo or t >= hi
        tc = min(max(t, lo), hi)
        k = 0
        top = nb - 2
        while k < top:  # binary search of x_k <= tc < x_k+1 (last interval at hi)
            mid = (k + top + 1) // 2
            if fpar[b + mid] <= tc:
                k = mid
            else:
                top = mid - 1
        s = tc - fpar[b + k]
        c0 = b + nb
        stride = (nb - 1) * dim
        for i in range(dim):
            a3 = fpar[c0 + k * dim + i]
            a2 = fpar[c0 + stride + k * dim + i]
            a1 = fpar[c0 + 2 * stride + k * dim + i]
            a0 = fpar[c0 + 3 * stride + k * dim + i]
            x[i] = ((a3 * s + a2) * s + a1) * s + a0
            if outside:
                dx[i] = 0.0
                ddx[i] = 0.0
            else:
                dx[i] = (3 * a3 * s + 2 * a2) * s + a1
                ddx[i] = 6 * a3 * s + 2 * a2
    for i in range(dim):
        x[i] += fpar[o + i]


# ---------------------------------------------------------------- kinematics
@numba.njit(**_JIT)
def _frames(v, J, dJ, rots, trans, ipar, fpar, W):
    """p, J_p, J̇_p of the contact frame and R, J_ang, J̇_ang of every slot (module doc)."""
    rb = ipar[H_ROW_I]
    nv = ipar[H_NV]
    ns = ipar[H_NSLOT]
    mask = ipar[H_MASK_I]
    sf = ipar[H_SLOT_F]
    p = W[ipar[rb + R_P]]
    pdot = W[ipar[rb + R_PDOT]]
    Jl = W[ipar[rb + R_JL]:ipar[rb + R_JL] + 3]
    dJl = W[ipar[rb + R_DJL]:ipar[rb + R_DJL] + 3]
    R0 = rots[0]
    for i in range(3):
        acc = trans[i]
        for k in range(3):
            acc += R0[i, k] * fpar[sf + 9 + k]
        p[i] = acc
    for j in range(nv):
        if ipar[mask + j]:
            wx, wy, wz = J[3, j], J[4, j], J[5, j]
            Jl[0, j] = J[0, j] + (wy * p[2] - wz * p[1])
            Jl[1, j] = J[1, j] + (wz * p[0] - wx * p[2])
            Jl[2, j] = J[2, j] + (wx * p[1] - wy * p[0])
        else:
            Jl[0, j] = 0.0
            Jl[1, j] = 0.0
            Jl[2, j] = 0.0
    for i in range(3):
        acc = 0.0
        for j in range(nv):
            acc += Jl[i, j] * v[j]
        pdot[i] = acc
    for j in range(nv):
        if ipar[mask + j]:
            wx, wy, wz = J[3, j], J[4, j], J[5, j]
            ax, ay, az = dJ[3, j], dJ[4, j], dJ[5, j]
            dJl[0, j] = dJ[0, j] + (ay * p[2] - az * p[1]) + (wy * pdot[2] - wz * pdot[1])
            dJl[1, j] = dJ[1, j] + (az * p[0] - ax * p[2]) + (wz * pdot[0] - wx * pdot[2])
            dJl[2, j] = dJ[2, j] + (ax * p[1] - ay * p[0]) + (wx * pdot[1] - wy * pdot[0])
        else:
            dJl[0, j] = 0.0
            dJl[1, j] = 0.0
            dJl[2, j] = 0.0
    Ja = W[ipar[rb + R_JA]:ipar[rb + R_JA] + 3 * ns]
    dJa = W[ipar[rb + R_DJA]:ipar[rb + R_DJA] + 3 * ns]
    Rf = W[ipar[rb + R_RF]:ipar[rb + R_RF] + 3 * ns]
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


@numba.njit(**_JIT)
def _surfaces(ipar, fpar, W):
    """Φ, D, Ḋ at p, ṗ and the first m rows of r, J_q, J̇_q (Eqs. 3, 6, 8)."""
    rb = ipar[H_ROW_I]
    nv = ipar[H_NV]
    m = ipar[H_M]
    p = W[ipar[rb + R_P]]
    pdot = W[ipar[rb + R_PDOT]]
    Jl = W[ipar[rb + R_JL]:ipar[rb + R_JL] + 3]
    dJl = W[ipar[rb + R_DJL]:ipar[rb + R_DJL] + 3]
    D = W[ipar[rb + R_D]:ipar[rb + R_D] + m]
    dD = W[ipar[rb + R_DD]:ipar[rb + R_DD] + m]
    r = W[ipar[rb + R_R]]
    Jq = W[ipar[rb + R_JQ]:ipar[rb + R_JQ] + nv]
    dJq = W[ipar[rb + R_DJQ]:ipar[rb + R_DJQ] + nv]
    for i in range(m):
        code = ipar[ipar[H_SURF_I] + i]
        o = ipar[H_SURF_F] + i * SURF_STRIDE
        if code == SURF_PLANE:
            phi = 0.0
            for k in range(3):
                phi += fpar[o + 3 + k] * (p[k] - fpar[o + k])
                D[i, k] = fpar[o + 3 + k]
                dD[i, k] = 0.0
        else:
            dx, dy, dz = p[0] - fpar[o], p[1] - fpar[o + 1], p[2] - fpar[o + 2]
            radius, sign = fpar[o + 6], fpar[o + 7]
            ap = 0.0
            if code == SURF_CYLINDER:
                ax, ay, az = fpar[o + 3], fpar[o + 4], fpar[o + 5]
                ad = ax * dx + ay * dy + az * dz
                dx, dy, dz = dx - ad * ax, dy - ad * ay, dz - ad * az
                ap = ax * pdot[0] + ay * pdot[1] + az * pdot[2]
            rho = math.sqrt(dx * dx + dy * dy + dz * dz)
            if rho < 1e-12:
                status = STATUS_CYLINDER_AXIS
                if code == SURF_SPHERE:
                    status = STATUS_SPHERE_CENTRE
                return status
            phi = sign * (radius - rho)
            ux, uy, uz = dx / rho, dy / rho, dz / rho
            D[i, 0], D[i, 1], D[i, 2] = -sign * dx / rho, -sign * dy / rho, -sign * dz / rho
            up = ux * pdot[0] + uy * pdot[1] + uz * pdot[2]
            for k in range(3):
                u = (ux, uy, uz)[k]
                a = 0.0 if code == SURF_SPHERE else fpar[o + 3 + k] * ap
                dD[i, k] = -sign * (pdot[k] - a - u * up) / rho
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


@numba.njit(**_JIT)
def _psi(q, v, ipar, fpar, W):
    """Rows m..nv-1 of r, J_q and J̇_q: the Ψ components (vsc_force.model.coordinates)."""
    rb = ipar[H_ROW_I]
    nv = ipar[H_NV]
    m = ipar[H_M]
    r = W[ipar[rb + R_R]]
    Jq = W[ipar[rb + R_JQ]:ipar[rb + R_JQ] + nv]
    dJq = W[ipar[rb + R_DJQ]:ipar[rb + R_DJQ] + nv]
    Jl = W[ipar[rb + R_JL]:ipar[rb + R_JL] + 3]
    dJl = W[ipar[rb + R_DJL]:ipar[rb + R_DJL] + 3]
    p = W[ipar[rb + R_P]]
    Ja = W[ipar[rb + R_JA]:ipar[rb + R_JA] + 3 * ipar[H_NSLOT]]
    dJa = W[ipar[rb + R_DJA]:ipar[rb + R_DJA] + 3 * ipar[H_NSLOT]]
    Rf = W[ipar[rb + R_RF]:ipar[rb + R_RF] + 3 * ipar[H_NSLOT]]
    Rr = W[ipar[rb + R_ROT]:ipar[rb + R_ROT] + 3]
    v3 = W[ipar[rb + R_V3]]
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
_F2 = types.Array(types.float64, 2, "F")
_F1 = types.Array(types.float64, 1, "C")
STEP_SIGNATURE = types.int64(types.float64, _F1, _F1, _F1, _F2, _F2, _F1, _F2, _F2,
                             types.UniTuple(_F2, MAX_SLOTS), _F1, _I1, _F1, _W)


@numba.njit(**_JIT)
def _finite_status(x, n):
    """STATUS_OK when x[:n] is finite, else STATUS_NOT_FINITE."""
    for i in range(n):
        if not math.isfinite(x[i]):
            return STATUS_NOT_FINITE
    return STATUS_OK


@numba.njit(STEP_SIGNATURE, **_JIT)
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
        ipar: Integer parameters (module doc).
        fpar: Float parameters.
        W: Work matrix (state, log, scratch).

    Returns:
        A STATUS_* code: 0, or the surface that is not differentiable at p.
    """
    rb = ipar[H_ROW_I]
    nv = ipar[H_NV]
    m = ipar[H_M]
    n = nv - m
    kind = ipar[H_KIND]
    _frames(v, J, dJ, rots, trans, ipar, fpar, W)
    status = _surfaces(ipar, fpar, W)
    if status != STATUS_OK:
        return status
    _psi(q, v, ipar, fpar, W)
    r = W[ipar[rb + R_R]]
    rdot = W[ipar[rb + R_RDOT]]
    Jq = W[ipar[rb + R_JQ]:ipar[rb + R_JQ] + nv]
    dJq = W[ipar[rb + R_DJQ]:ipar[rb + R_DJQ] + nv]
    for i in range(nv):
        acc = 0.0
        for j in range(nv):
            acc += Jq[i, j] * v[j]
        rdot[i] = acc
    # Trajectories (a TRAJ_EXTERNAL one was written into its rows by the caller).
    r_pd = W[ipar[rb + R_RPD]]
    dr_pd = W[ipar[rb + R_DRPD]]
    ddr_pd = W[ipar[rb + R_DDRPD]]
    f_d = W[ipar[rb + R_FD]]
    trajectory(t, ipar, fpar, ipar[H_TRP_I], r_pd, dr_pd, ddr_pd)
    trajectory(t, ipar, fpar, ipar[H_TRF_I], f_d, W[ipar[rb + R_FD1]], W[ipar[rb + R_FD2]])
    # Errors (Eq. 19), the force integral (trapezoid), s (Eq. 21), ṙ_eq, r̈_eq (Eq. 24).
    gf = ipar[H_GAIN_F]
    e_p = W[ipar[rb + R_EP]]
    de_p = W[ipar[rb + R_DEP]]
    e_f = W[ipar[rb + R_EF]]
    integral = W[ipar[rb + R_INT]]
    last_e_f = W[ipar[rb + R_LEF]]
    sc = W[ipar[rb + R_SC]]
    s = W[ipar[rb + R_S]]
    rdeq = W[ipar[rb + R_RDEQ]]
    rddeq = W[ipar[rb + R_RDDEQ]]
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
    tau = W[ipar[rb + R_TAU]]
    if kind == KIND_NONE:
        for i in range(nv):
            tau[i] = 0.0
        return _finite_status(s, nv)
    # a = J_q⁻¹ ṙ_eq, b = J_q⁻¹ (r̈_eq - J̇_q a) from one LU of J_q.
    LU = W[ipar[rb + R_LU]:ipar[rb + R_LU] + nv]
    piv = W[ipar[rb + R_PIV]]
    for i in range(nv):
        for j in range(nv):
            LU[i, j] = Jq[i, j]
    lu_factor(LU, nv, piv)
    a = W[ipar[rb + R_A]]
    b = W[ipar[rb + R_B]]
    for i in range(nv):
        a[i] = rdeq[i]
    lu_solve(LU, nv, piv, a)
    for i in range(nv):
        acc = rddeq[i]
        for j in range(nv):
            acc -= dJq[i, j] * a[j]
        b[i] = acc
    lu_solve(LU, nv, piv, b)
    # F̂ = Dᵀ (T Dᵀ)⁻¹ f (L̂ = D̂ᵀ, μ̂ = 0).
    D = W[ipar[rb + R_D]:ipar[rb + R_D] + m]
    TD = W[ipar[rb + R_TD]:ipar[rb + R_TD] + m]
    y = W[ipar[rb + R_Y]]
    fh = W[ipar[rb + R_FH]]
    tmp = W[ipar[rb + R_TMP]]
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
    lu_factor(TD, m, tmp)
    lu_solve(TD, m, tmp, y)
    for k in range(3):
        acc = 0.0
        for i in range(m):
            acc += D[i, k] * y[i]
        fh[k] = acc
    # Ĵ_qᵀ T1 = M b + C a + g + J_pᵀ F̂ - J_qᵀ K_s s.
    Jl = W[ipar[rb + R_JL]:ipar[rb + R_JL] + 3]
    tau1 = W[ipar[rb + R_TAU1]]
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
    T1 = W[ipar[rb + R_T1]]
    for i in range(nv):
        T1[i] = tau1[i]
    lu_solve_transposed(LU, nv, piv, T1)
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
    unit = W[ipar[rb + R_UNIT]]
    for i in range(nv):
        unit[i] = scale * s[i]
    for i in range(nv):
        acc = tau1[i]
        for j in range(nv):
            acc -= Jq[j, i] * unit[j]
        tau[i] = acc
    return _finite_status(tau, nv)
