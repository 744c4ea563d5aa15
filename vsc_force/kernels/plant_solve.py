"""The plant kernel's contact terms and constraint solve (numba, compiled on request).

After a WORLD-convention ``pin.aba``: the contact point p, its Jacobian J = J_v + J_ω × p,
ṗ and p̈_free; Φ, D, w_i = ‖∇φ_i‖ and κ_i = ṗᵀ∇²φ_i ṗ from the primitives; the k x k
Baumgarte system (A Y) λ = Φ̈_free + 2ζωΦ̇ + ω²Φ with A = D_I J, Y = M⁻¹ Jᵀ L_I, Coulomb
friction with the sign search of the numpy plant, q̈ = q̈_free - Y λ, and its active-set
loop. :mod:`~vsc_force.kernels.plant_stage` calls them; offsets are those of
:mod:`~vsc_force.kernels.plant_layout`.
"""

from __future__ import annotations

import math

import numpy as np

from . import primitives as prim
from .jit import LazyKernels
from .layout import SURF_STRIDE
from .plant_layout import (
    F_ACC,
    F_E,
    F_FP,
    F_G,
    F_HV,
    F_KD,
    F_KP,
    F_LAM,
    F_LAMS,
    F_MU,
    F_P,
    F_PDOT,
    F_PIV,
    F_RHS,
    F_RHS2,
    F_SGN,
    F_SGNS,
    F_TH,
    F_VREG,
    F_WI,
    I_M,
    I_NSUP,
    I_NV,
    O_A,
    O_D,
    O_EV,
    O_EVF,
    O_J,
    O_KAP,
    O_PHI,
    O_SKIND,
    O_SUP,
    O_SURF,
    O_TJ,
    O_W,
    O_X,
    O_Y,
    O_YS,
    P_DDQ,
    P_FW,
    P_IW,
    P_J,
    P_MINV,
    P_NFW,
    P_NIW,
    P_OA,
    P_OV,
    P_R,
    P_T,
    SINGULAR,
    SURFACE_BASE,
)

kernel = LazyKernels(globals())
# numba is imported by ensure_compiled() only: until then these are placeholders.
_voidptr = _carray = _farray = None
# Constants passed to other kernels through these, never as literals: numba would compile
# the callee once more for each literal value (and for each intermediate type of a
# variable that starts as a literal), which only lengthens the first compilation.
ZERO = np.int64(0)


def ensure_compiled() -> None:
    """Compile the primitives and these kernels (or load them from the cache), once."""
    global _voidptr, _carray, _farray
    if kernel.compiled:
        return
    import numba
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic

    @intrinsic
    def voidptr(typingctx, address):
        """The integer ``address`` as a void pointer (to view Pinocchio's buffers)."""
        if not isinstance(address, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], cgutils.voidptr_t)

        return types.voidptr(address), codegen

    _voidptr, _carray, _farray = voidptr, numba.carray, numba.farray
    prim.ensure_compiled()
    kernel.compile()


@kernel(inline="always")
def seg(fw, iw, slot, n):
    """The segment of n floats whose offset is in iw[slot]."""
    o = iw[slot]
    return fw[o:o + n]


@kernel(inline="always")
def mat(fw, offset, rows, cols):
    """fw[offset:offset + rows * cols] as a rows x cols C-order matrix."""
    return _carray(_voidptr(fw.ctypes.data + 8 * offset), (rows, cols), np.float64)


@kernel
def symv(Minv, x, out, nv):
    """M⁻¹ x into out, from the upper triangle of M⁻¹."""
    for i in range(nv):
        s = 0.0
        for j in range(i):
            s += Minv[j, i] * x[j]
        for j in range(i, nv):
            s += Minv[i, j] * x[j]
        out[i] = s


@kernel
def dot(a, b, n):
    """aᵀ b over n entries."""
    s = 0.0
    for i in range(n):
        s += a[i] * b[i]
    return s


@kernel
def copy(src, dst, n):
    """dst[:n] = src[:n]."""
    for i in range(n):
        dst[i] = src[i]


@kernel
def finite(x, n):
    """Whether x[:n] is finite."""
    for i in range(n):  # noqa: SIM110 - a plain loop, for numba
        if not math.isfinite(x[i]):
            return False
    return True


@kernel
def work(ptrs):
    """The work arrays fw and iw, viewed through their addresses."""
    fw = _carray(_voidptr(ptrs[P_FW]), (ptrs[P_NFW],), np.float64)
    iw = _carray(_voidptr(ptrs[P_IW]), (ptrs[P_NIW],), np.int64)
    return fw, iw


@kernel
def frame_position(ptrs, fw):
    """The contact point p = R_i p_f + t_i (p_f: the frame in its joint), into fw[F_P:]."""
    t = _carray(_voidptr(ptrs[P_T]), (3,), np.float64)
    R = _farray(_voidptr(ptrs[P_R]), (3, 3), np.float64)
    fp = fw[F_FP:F_FP + 3]
    p = fw[F_P:F_P + 3]
    for r in range(3):
        p[r] = (R[r, 0] * fp[0] + R[r, 1] * fp[1] + R[r, 2] * fp[2]) + t[r]
    return p


@kernel
def geometry(fw, iw, p, pdot):
    """Φ, D, w and κ = ṗᵀ∇²φ ṗ of every surface at p, ṗ; 0 or a failure code."""
    m = iw[I_M]
    phi = seg(fw, iw, O_PHI, m)
    D = mat(fw, iw[O_D], m, 3)
    w = seg(fw, iw, O_W, m)
    kappa = seg(fw, iw, O_KAP, m)
    o_s = iw[O_SURF]
    codes = iw[iw[O_SKIND]:iw[O_SKIND] + m]
    hv = fw[F_HV:F_HV + 3]
    for i in range(m):
        status, phi[i], w[i] = prim.surface_terms(codes[i], fw[o_s + SURF_STRIDE * i:], p, pdot,
                                                   D[i], hv)
        if status:
            return SURFACE_BASE + status
        kappa[i] = prim.dot3(pdot, hv)
    return 0


@kernel
def contact(ptrs, fw, iw, v):
    """p, J, ṗ, p̈_free and the surface terms after a WORLD-convention ABA."""
    nv = iw[I_NV]
    p = frame_position(ptrs, fw)
    J6 = _farray(_voidptr(ptrs[P_J]), (6, nv), np.float64)
    J = mat(fw, iw[O_J], 3, nv)
    # J = J_v + J_ω × p on the supporting columns; the other columns stay zero.
    prim.point_jacobian(J6, p, iw[iw[O_SUP]:iw[O_SUP] + iw[I_NSUP]], J)
    pdot = fw[F_PDOT:F_PDOT + 3]
    for r in range(3):
        pdot[r] = dot(J[r], v, nv)
    ov = _carray(_voidptr(ptrs[P_OV]), (6,), np.float64)
    oa = _carray(_voidptr(ptrs[P_OA]), (6,), np.float64)
    # Velocity of the body point at p, then p̈ = a + α × p + ω × ṗ.
    wx, wy, wz = ov[3], ov[4], ov[5]
    u0 = ov[0] + (wy * p[2] - wz * p[1])
    u1 = ov[1] + (wz * p[0] - wx * p[2])
    u2 = ov[2] + (wx * p[1] - wy * p[0])
    ax, ay, az = oa[3], oa[4], oa[5]
    acc = fw[F_ACC:F_ACC + 3]
    acc[0] = oa[0] + (ay * p[2] - az * p[1]) + (wy * u2 - wz * u1)
    acc[1] = oa[1] + (az * p[0] - ax * p[2]) + (wz * u0 - wx * u2)
    acc[2] = oa[2] + (ax * p[1] - ay * p[0]) + (wx * u1 - wy * u0)
    return geometry(fw, iw, p, pdot)


@kernel
def _ys(Minv, A, w, s, tJ, k, nv, x, Y):
    """Y (k rows) = M⁻¹ (A + (w ∘ s) tJ)ᵀ, the columns of M⁻¹ Jᵀ L_I."""
    for r in range(k):
        ws = w[r] * s[r]
        for c in range(nv):
            x[c] = A[r, c] + ws * tJ[c]
        symv(Minv, x, Y[r], nv)


@kernel
def _lu_solve(G, rhs, k, piv, out):
    """G⁻¹ rhs into out (k ≤ 3); False when G is exactly singular (G, rhs overwritten)."""
    if not prim.lu_factor(G, k, piv):
        return False
    prim.lu_solve(G, k, piv, rhs)
    copy(rhs, out, k)
    return True


@kernel
def _gram(A, Y, k, nv, G):
    for r in range(k):
        for s in range(k):
            G[r, s] = dot(A[r], Y[s], nv)


@kernel
def solve(ptrs, fw, iw, k, idx, v, a):
    """q̈ (into a) and λ (fw[F_LAM:]) with the k constraints idx imposed; 0 or SINGULAR."""
    nv = iw[I_NV]
    m = iw[I_M]
    Minv = _carray(_voidptr(ptrs[P_MINV]), (nv, nv), np.float64)
    a0 = free_acceleration(ptrs, nv)
    J = mat(fw, iw[O_J], 3, nv)
    A = mat(fw, iw[O_A], 3, nv)
    Y = mat(fw, iw[O_Y], 3, nv)
    x = seg(fw, iw, O_X, nv)
    tJ = seg(fw, iw, O_TJ, nv)
    phi = seg(fw, iw, O_PHI, m)
    D = mat(fw, iw[O_D], m, 3)
    w = seg(fw, iw, O_W, m)
    kappa = seg(fw, iw, O_KAP, m)
    pdot, acc = fw[F_PDOT:F_PDOT + 3], fw[F_ACC:F_ACC + 3]
    rhs, lam, sgn = fw[F_RHS:F_RHS + 3], fw[F_LAM:F_LAM + 3], fw[F_SGN:F_SGN + 3]
    kd, kp, mu = fw[F_KD], fw[F_KP], fw[F_MU]
    for r in range(k):
        i = idx[r]
        n = D[i]
        for c in range(nv):
            A[r, c] = n[0] * J[0, c] + n[1] * J[1, c] + n[2] * J[2, c]
        phid = dot(A[r], v, nv)
        rhs[r] = prim.dot3(n, acc) + kappa[i] + kd * phid + kp * phi[i]
        sgn[r] = 1.0
    if k == 1:
        i = idx[0]
        if mu == 0.0:
            symv(Minv, A[0], Y[0], nv)
            lam[0] = rhs[0] / dot(A[0], Y[0], nv)
        else:
            wi = w[i]
            th = fw[F_TH:F_TH + 3]
            prim.tangential_velocity(D, idx, k, pdot, mat(fw, F_E, 3, 3), th)
            speed = max(math.sqrt(prim.dot3(th, th)), fw[F_VREG])
            for r in range(3):
                th[r] = th[r] / speed
            muw = mu * wi
            for c in range(nv):
                tJ[c] = muw * (th[0] * J[0, c] + th[1] * J[1, c] + th[2] * J[2, c])
                x[c] = A[0, c] + tJ[c]
            symv(Minv, x, Y[0], nv)
            lam[0] = rhs[0] / dot(A[0], Y[0], nv)
            if lam[0] < 0.0:  # friction grows with |λ|: s = -1 if self-consistent
                Yp = seg(fw, iw, O_YS, nv)
                for c in range(nv):
                    x[c] = A[0, c] - tJ[c]
                symv(Minv, x, Yp, nv)
                lam_pull = rhs[0] / dot(A[0], Yp, nv)
                if lam_pull <= 0.0:
                    copy(Yp, Y[0], nv)
                    lam[0] = lam_pull
                    sgn[0] = -1.0
        for c in range(nv):
            a[c] = a0[c] - lam[0] * Y[0, c]
        return 0
    G = mat(fw, F_G, 3, 3)
    g = fw[F_RHS2:F_RHS2 + 3]  # a copy of the right-hand side (the solve overwrites it)
    wI = fw[F_WI:F_WI + 3]
    if mu == 0.0:
        for r in range(k):
            symv(Minv, A[r], Y[r], nv)
    else:
        th = fw[F_TH:F_TH + 3]
        prim.tangential_velocity(D, idx, k, pdot, mat(fw, F_E, 3, 3), th)
        speed = max(math.sqrt(prim.dot3(th, th)), fw[F_VREG])
        for r in range(3):
            th[r] = th[r] / speed
        for c in range(nv):
            tJ[c] = mu * (th[0] * J[0, c] + th[1] * J[1, c] + th[2] * J[2, c])
        for r in range(k):
            wI[r] = w[idx[r]]
        _ys(Minv, A, wI, sgn, tJ, k, nv, x, Y)
    _gram(A, Y, k, nv, G)
    copy(rhs, g, k)
    if not _lu_solve(G, g, k, fw[F_PIV:F_PIV + 3], lam):
        return SINGULAR
    if mu != 0.0:
        pull = False
        for r in range(k):
            pull = pull or lam[r] < 0.0
        if pull:
            # Self-consistent signs s = sgn λ: first the pattern the all-push solution
            # suggests, then the others in itertools.product((1, -1)) order.
            Ys = mat(fw, iw[O_YS], 3, nv)
            s, lam_s = fw[F_SGNS:F_SGNS + 3], fw[F_LAMS:F_LAMS + 3]
            first = 0
            for r in range(k):
                if lam[r] < 0.0:
                    first |= 1 << (k - 1 - r)
            for trial in range(1 << k):
                code = first if trial == 0 else trial
                if trial != 0 and (code == first or code == 0):
                    continue
                for r in range(k):
                    s[r] = -1.0 if (code >> (k - 1 - r)) & 1 else 1.0
                _ys(Minv, A, wI, s, tJ, k, nv, x, Ys)
                _gram(A, Ys, k, nv, G)
                copy(rhs, g, k)
                if not _lu_solve(G, g, k, fw[F_PIV:F_PIV + 3], lam_s):
                    return SINGULAR
                ok = True
                for r in range(k):
                    ok = ok and ((lam_s[r] < 0.0) == (s[r] < 0.0))
                if ok:
                    for r in range(k):
                        copy(Ys[r], Y[r], nv)
                        lam[r] = lam_s[r]
                        sgn[r] = s[r]
                    break
    for c in range(nv):
        sacc = 0.0
        for r in range(k):
            sacc += Y[r, c] * lam[r]
        a[c] = a0[c] - sacc
    return 0


@kernel
def release(ptrs, fw, iw, idx, k, v, a):
    """Active-set loop of ``Plant._release`` on the k constraints idx.

    Drops the most negative λ_i until every λ ≥ 0 (idx compacted in place), noting each
    drop in EV, EVF.

    Returns:
        (0 or a failure code, the remaining k, the number of drops).
    """
    m = iw[I_M]
    ev = iw[iw[O_EV]:iw[O_EV] + m]
    evf = seg(fw, iw, O_EVF, m)
    lam = fw[F_LAM:F_LAM + 3]
    nev = ZERO
    while k > 0:
        code = solve(ptrs, fw, iw, k, idx, v, a)
        if code:
            return code, k, nev
        j = 0
        if k > 1:  # np.argmin: the first minimum, or the first NaN
            for r in range(1, k):
                if lam[j] != lam[j]:
                    break
                if lam[r] < lam[j] or lam[r] != lam[r]:
                    j = r
        if lam[j] >= 0.0:
            break
        ev[nev] = idx[j]
        evf[nev] = lam[j]
        nev += 1
        for r in range(j, k - 1):
            idx[r] = idx[r + 1]
        k -= 1
    if k == 0:
        copy(free_acceleration(ptrs, iw[I_NV]), a, iw[I_NV])
    return 0, k, nev


@kernel
def clear_rank(fw, iw, idx, k):
    """Whether A = D_I J clearly has full rank: σ_min(A) > 1e-6 max(w_I) ‖J‖_F.

    From the Gram matrix G = A Aᵀ (k ≤ 3): λ_min(G) ≥ det G / (tr G)^(k-1). Where this
    bound says so, the SVD test of ``Plant._check_rank`` (σ_min > 1e-9 max(w_I) ‖J‖₂)
    passes too, whatever the round-off of the bound; otherwise the compiled engine
    (plant/backends/compiled.py) runs that test.
    """
    if k == 0:
        return 1
    nv, m = iw[I_NV], iw[I_M]
    J = mat(fw, iw[O_J], 3, nv)
    A = mat(fw, iw[O_A], 3, nv)
    D = mat(fw, iw[O_D], m, 3)
    w = seg(fw, iw, O_W, m)
    G = mat(fw, F_G, 3, 3)
    top = 0.0
    for r in range(k):
        n = D[idx[r]]
        top = max(top, w[idx[r]])
        for c in range(nv):
            A[r, c] = n[0] * J[0, c] + n[1] * J[1, c] + n[2] * J[2, c]
    _gram(A, A, k, nv, G)
    jf = 0.0
    for r in range(3):
        jf += dot(J[r], J[r], nv)
    tr = 0.0
    for r in range(k):
        tr += G[r, r]
    if k == 1:
        bound = G[0, 0]
    elif k == 2:
        bound = (G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]) / tr
    else:
        det = (G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
               - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
               + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]))
        bound = det / (tr * tr)
    return 1 if bound > 1e-12 * top * top * jf else 0


@kernel
def free_acceleration(ptrs, nv):
    """q̈_free of the last ``pin.aba`` (``data.ddq``), viewed in place."""
    return _carray(_voidptr(ptrs[P_DDQ]), (nv,), np.float64)


@kernel
def inverse_mass(ptrs, nv):
    """M⁻¹ of the last ``pin.computeMinverse`` (``data.Minv``, upper triangle), in place."""
    return _carray(_voidptr(ptrs[P_MINV]), (nv, nv), np.float64)


@kernel
def shift_free(ptrs, fw, iw, dtau, dd):
    """The last ``pin.aba``'s outputs for an effective torque changed by Δτ at the same (q, v).

    ABA is affine in τ: q̈_free += M⁻¹ Δτ (dd := M⁻¹ Δτ) and the contact joint's spatial
    acceleration += J dd over its supporting columns. ``computeMinverse`` must have run at
    this q.
    """
    nv = iw[I_NV]
    symv(inverse_mass(ptrs, nv), dtau, dd, nv)
    ddq = free_acceleration(ptrs, nv)
    for c in range(nv):
        ddq[c] += dd[c]
    J6 = _farray(_voidptr(ptrs[P_J]), (6, nv), np.float64)
    oa = _carray(_voidptr(ptrs[P_OA]), (6,), np.float64)
    sup = iw[iw[O_SUP]:iw[O_SUP] + iw[I_NSUP]]
    for r in range(6):
        f = 0.0
        for c in sup:
            f += J6[r, c] * dd[c]
        oa[r] += f


@kernel
def rates(fw, iw, a, a0, phid, phidd):
    """Φ̇ = D ṗ and Φ̈ = D p̈ + κ, p̈ = p̈_free + J (q̈ - q̈_free), after :func:`contact`."""
    nv, m = iw[I_NV], iw[I_M]
    J, D = mat(fw, iw[O_J], 3, nv), mat(fw, iw[O_D], m, 3)
    kappa = seg(fw, iw, O_KAP, m)
    pdot, acc = fw[F_PDOT:F_PDOT + 3], fw[F_ACC:F_ACC + 3]
    pddot = fw[F_TH:F_TH + 3]  # t̂ is no longer needed
    for r in range(3):
        f = 0.0
        for c in range(nv):
            f += J[r, c] * (a[c] - a0[c])
        pddot[r] = acc[r] + f
    for i in range(m):
        phid[i] = prim.dot3(D[i], pdot)
        phidd[i] = prim.dot3(D[i], pddot) + kappa[i]
