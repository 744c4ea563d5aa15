"""The plant's compiled inner loop: everything of an RK4 stage after Pinocchio's ABA.

:meth:`vsc_force.plant.Plant.advance` spends each RK4 stage in two Pinocchio calls on the
plant's own ``pin.Data``

1. ``pin.aba(model, data, q, v, τ - f̄(t), Convention.WORLD)``: q̈_free in ``data.ddq``,
   and, as by-products of the WORLD convention, the joint placements ``data.oMi``, the
   world joint Jacobians ``data.J`` and each body's spatial velocity ``data.ov`` and
   acceleration ``data.oa`` (world frame, at the world origin, under q̈_free);
2. ``pin.computeMinverse(model, data)``: the upper triangle of M⁻¹, reusing that pass
   (only while a constraint is active),

and one call of :func:`stage`, compiled by numba, that reads those results in place
(through their addresses: no copy, no Python object per stage) and does the rest:

- the contact point p = R_i p_f + t_i, its linear Jacobian J = J_v + J_ω × p on the
  columns that support the frame, ṗ = J v, and the classical acceleration at q̈_free
  p̈_free = J q̈_free + J̇ v = a + α × p + ω × (v_o + ω × p), with (v_o, ω) and (a, α) the
  parent body's world spatial velocity and acceleration;
- Φ, D = ∂Φ/∂p, w_i = ‖∇φ_i‖ and κ_i = ṗᵀ∇²φ_i ṗ for planes, spheres and cylinders;
- the k x k Baumgarte system (A Y) λ = Φ̈_free + 2ζωΦ̇ + ω²Φ with A = D_I J and
  Y = M⁻¹ Jᵀ L_I, Coulomb friction with the regularized sliding direction and the sign
  search of ``Plant._solve``, and q̈ = q̈_free - Y λ;
- at the start of a substep the divergence check and the lift-off loop;
- the RK4 bookkeeping, τ - f̄(t) at the next stage time (constant and sine
  disturbances), and ⊕ = ``pin.integrate`` for the joints of the shipped robots
  (revolute and prismatic, nq = nv = 1: q + dq; continuous, nq = 2: the unit complex
  rotated by dq and renormalized to first order, as Pinocchio does).

It is the same mathematics, in the same order of operations where it matters, as the
numpy path of ``plant.py`` (the reference; the tests hold the two together to 1e-12).
Whatever the kernel cannot do (a touch-down, the events' Python objects, an error
message) it reports by a code and leaves to ``plant.py``.

numba is optional (the extra ``fast``). Without it, or with the environment variable
``VSC_FORCE_NO_JIT=1`` (read whenever a plant is built), the plant runs its numpy path.
The compiled functions are cached on disk (``cache=True``) next to this module.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin

from ..model.disturbances import ConstantDisturbance, Disturbance, SineDisturbance
from ..model.surfaces import Cylinder, Plane, Sphere

# numba is imported by ensure_compiled() only, so that ``import vsc_force`` stays quick:
# until then the functions marked @_njit are plain Python and these are placeholders.
_voidptr = _carray = _farray = None
_JITTED: dict[str, dict] = {}  # name -> numba.njit options


def _njit(fn=None, **options):
    """Mark a module-level function for compilation by :func:`ensure_compiled`."""
    if fn is None:
        return lambda f: _njit(f, **options)
    _JITTED[fn.__name__] = options
    return fn


def _numba_helpers():
    """(numba, the int-to-void-pointer intrinsic)."""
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

    return numba, voidptr


# ---------------------------------------------------------------------------- layout
# Pinocchio buffers, by address (ptrs): data.J (6 x nv, column-major), data.Minv (nv x nv,
# row-major, upper triangle), data.ddq (nv), and of the frame's parent joint
# oMi.translation (3), oMi.rotation (3 x 3, column-major), ov (6) and oa (6).
# Then the kernel's own work arrays fw and iw and their lengths: the entry points take
# only ptrs and view everything through it, so that no view carries a reference count
# (a numba array argument costs ~0.1 µs to unbox, and each of its slices two atomics).
_P_J, _P_MINV, _P_DDQ, _P_T, _P_R, _P_OV, _P_OA, _P_FW, _P_IW, _P_NFW, _P_NIW = range(11)

# Integer work array (iw): a header of sizes, flags and state, then the offsets of the
# segments (integer segments into iw, float segments into fw).
(_NV, _NQ, _M, _NJ, _NSUP, _UNI, _DIST, _PLANES, _STAGE, _SUB, _NSUB, _NACT, _NEV,
 _INFO) = range(14)
(_O_JKIND, _O_JQ, _O_JV, _O_SUP, _O_SKIND, _O_ACT, _O_EV, _O_IDX, _O_DACT) = range(14, 23)
(_O_Q, _O_V, _O_TAU, _O_QB, _O_VB, _O_TB, _O_QN, _O_VN, _O_AS, _O_V2, _O_V3, _O_V4,
 _O_DQ, _O_J, _O_A, _O_Y, _O_YS, _O_X, _O_TJ, _O_PHI, _O_D, _O_W, _O_KAP, _O_SURF,
 _O_DIST, _O_EVF, _O_DA, _O_DLAM, _O_DF, _O_DPHID, _O_DPHIDD, _O_DRES) = range(23, 55)
_RANK_OK = 55  # evaluate: D J of the given constraints clearly has full rank
_IW_HEADER = 56

# Float work array (fw): scalars at fixed places, then the segments.
_KD, _KP, _MU, _VREG, _MAXRES, _T0, _H, _INFOF = range(8)
(_FP, _P, _PDOT, _ACC, _TH, _RHS, _RHS2, _LAM, _LAMS, _SGN, _SGNS, _WI) = range(8, 44, 3)
_G = 44  # 3 x 3
_TK = 53  # start time of the current substep
_FW_HEADER = 54

# Surface kinds and the 10 parameters of each surface in the SURF segment.
PLANE, SPHERE, CYLINDER = 0, 1, 2
_SURF_STRIDE = 10
# Joint kinds: nq = nv = 1 vector space (q + dq); SO(2) as (cos, sin), nq = 2, nv = 1.
_VECTOR, _SO2 = 0, 1
# Disturbance kinds; _DIST_PYTHON: plant.py writes τ - f̄(t) before every stage.
_DIST_NONE, _DIST_CONSTANT, _DIST_SINE1, _DIST_SINE, _DIST_PYTHON = range(5)

# Return codes of begin/stage/guard. Below 16 a bit set: FREE (the next stage has no
# active constraint: no computeMinverse), LIFTED (lift-off events are in EV/EVF),
# TOUCH (the substep ended with a released constraint: plant.py checks touch-down).
FREE, LIFTED, TOUCH = 1, 2, 4
DIVERGED = 16     # an active |φ_i| > max_residual: i in iw[_INFO], |φ_i| in fw[_INFOF]
NON_FINITE = 17   # the state after the substep is not finite
AT_CENTRE = 18    # a sphere's φ is not differentiable at p
ON_AXIS = 19      # a cylinder's φ is not differentiable at p
SINGULAR = 20     # the k x k system is exactly singular
BAD_Q, BAD_V, BAD_TAU = 21, 22, 23  # begin: a wrong length or a non-finite entry

_JOINT_KINDS = {
    **{f"JointModel{k}{a}": _VECTOR for k in ("R", "P") for a in "XYZ"},
    "JointModelRevoluteUnaligned": _VECTOR,
    "JointModelPrismaticUnaligned": _VECTOR,
    **{f"JointModelRUB{a}": _SO2 for a in "XYZ"},
    "JointModelRevoluteUnboundedUnaligned": _SO2,
}


# ---------------------------------------------------------------------------- kernels
# Constants passed to other kernels through these, never as literals: numba would compile
# the callee once more for each literal value (and for each intermediate type of a
# variable that starts as a literal), which only lengthens the first compilation.
_ZERO = np.int64(0)
_TRUE, _FALSE = np.bool_(True), np.bool_(False)

@_njit(inline="always")
def _seg(fw, iw, slot, n):
    o = iw[slot]
    return fw[o:o + n]


@_njit(inline="always")
def _mat(fw, offset, rows, cols):
    """fw[offset:offset + rows * cols] as a rows x cols C-order matrix."""
    return _carray(_voidptr(fw.ctypes.data + 8 * offset), (rows, cols), np.float64)


@_njit
def _symv(Minv, x, out, nv):
    """M⁻¹ x into out, from the upper triangle of M⁻¹."""
    for i in range(nv):
        s = 0.0
        for j in range(i):
            s += Minv[j, i] * x[j]
        for j in range(i, nv):
            s += Minv[i, j] * x[j]
        out[i] = s


@_njit
def _dot(a, b, n):
    s = 0.0
    for i in range(n):
        s += a[i] * b[i]
    return s


@_njit
def _copy(src, dst, n):
    for i in range(n):
        dst[i] = src[i]


@_njit
def _finite(x, n):
    for i in range(n):  # noqa: SIM110 - a plain loop, for numba
        if not math.isfinite(x[i]):
            return False
    return True


@_njit
def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_njit
def _solve_small(G, rhs, k, out):
    """G⁻¹ rhs into out (k ≤ 3), by Gaussian elimination with partial pivoting.

    As LAPACK's gesv: False when a pivot is exactly zero. G and rhs are overwritten.
    """
    for c in range(k):
        piv = c
        for r in range(c + 1, k):
            if abs(G[r, c]) > abs(G[piv, c]):
                piv = r
        if G[piv, c] == 0.0:
            return False
        if piv != c:
            for j in range(k):
                G[c, j], G[piv, j] = G[piv, j], G[c, j]
            rhs[c], rhs[piv] = rhs[piv], rhs[c]
        for r in range(c + 1, k):
            f = G[r, c] / G[c, c]
            for j in range(c + 1, k):
                G[r, j] -= f * G[c, j]
            rhs[r] -= f * rhs[c]
    for c in range(k - 1, -1, -1):
        s = rhs[c]
        for j in range(c + 1, k):
            s -= G[c, j] * out[j]
        out[c] = s / G[c, c]
    return True


@_njit
def _geometry(fw, iw, p, pdot, with_rates):
    """Φ, D, w and (with_rates) κ of every surface at p, ṗ; 0 or a failure code."""
    m = iw[_M]
    phi = _seg(fw, iw, _O_PHI, m)
    D = _mat(fw, iw[_O_D], m, 3)
    w = _seg(fw, iw, _O_W, m)
    kappa = _seg(fw, iw, _O_KAP, m)
    sp = _mat(fw, iw[_O_SURF], m, _SURF_STRIDE)
    kinds = iw[iw[_O_SKIND]:iw[_O_SKIND] + m]
    planes = iw[_PLANES] != 0
    for i in range(m):
        s = sp[i]
        kind = kinds[i]
        if kind == PLANE:
            # s = [n, p0, nᵀp0, ‖n‖]: an all-plane stack takes Φ = N p - N p0.
            if planes:
                phi[i] = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) - s[6]
            else:
                phi[i] = (s[0] * (p[0] - s[3]) + s[1] * (p[1] - s[4])
                          + s[2] * (p[2] - s[5]))
            D[i, 0], D[i, 1], D[i, 2] = s[0], s[1], s[2]
            w[i] = s[7]
            kappa[i] = 0.0
        elif kind == SPHERE:
            # s = [c, R, sign]: φ = ±(R - ρ), ∇φ = ∓u, κ = ∓(‖ṗ‖² - (uᵀṗ)²)/ρ.
            d0, d1, d2 = p[0] - s[0], p[1] - s[1], p[2] - s[2]
            rho = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if rho < 1e-12:
                return AT_CENTRE
            sign = s[4]
            phi[i] = sign * (s[3] - rho)
            g = -sign / rho
            D[i, 0], D[i, 1], D[i, 2] = g * d0, g * d1, g * d2
            w[i] = 1.0
            if with_rates:
                radial = (d0 * pdot[0] + d1 * pdot[1] + d2 * pdot[2]) / rho
                kappa[i] = -sign * (_dot3(pdot, pdot) - radial * radial) / rho
        else:
            # s = [p0, a, R, sign]: w = d - (aᵀd) a, κ = ∓(‖Pṗ‖² - (uᵀṗ)²)/ρ.
            d0, d1, d2 = p[0] - s[0], p[1] - s[1], p[2] - s[2]
            ad = s[3] * d0 + s[4] * d1 + s[5] * d2
            r0, r1, r2 = d0 - ad * s[3], d1 - ad * s[4], d2 - ad * s[5]
            rho = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            if rho < 1e-12:
                return ON_AXIS
            sign = s[7]
            phi[i] = sign * (s[6] - rho)
            g = -sign / rho
            D[i, 0], D[i, 1], D[i, 2] = g * r0, g * r1, g * r2
            w[i] = 1.0
            if with_rates:
                along = s[3] * pdot[0] + s[4] * pdot[1] + s[5] * pdot[2]
                radial = (r0 * pdot[0] + r1 * pdot[1] + r2 * pdot[2]) / rho
                kappa[i] = -sign * (_dot3(pdot, pdot) - along * along
                                    - radial * radial) / rho
    return 0


@_njit
def _frame_position(ptrs, fw):
    """The contact point p = R_i p_f + t_i (p_f: the frame in its joint), into fw[_P:]."""
    t = _carray(_voidptr(ptrs[_P_T]), (3,), np.float64)
    R = _farray(_voidptr(ptrs[_P_R]), (3, 3), np.float64)
    fp = fw[_FP:_FP + 3]
    p = fw[_P:_P + 3]
    for r in range(3):
        p[r] = (R[r, 0] * fp[0] + R[r, 1] * fp[1] + R[r, 2] * fp[2]) + t[r]
    return p


@_njit
def _contact(ptrs, fw, iw, v):
    """p, J, ṗ, p̈_free and the surface terms after a WORLD-convention ABA."""
    nv = iw[_NV]
    p = _frame_position(ptrs, fw)
    J6 = _farray(_voidptr(ptrs[_P_J]), (6, nv), np.float64)
    J = _mat(fw, iw[_O_J], 3, nv)
    sup = iw[iw[_O_SUP]:iw[_O_SUP] + iw[_NSUP]]
    for c in sup:  # J = J_v + J_ω × p; the other columns stay zero
        wx, wy, wz = J6[3, c], J6[4, c], J6[5, c]
        J[0, c] = J6[0, c] + (wy * p[2] - wz * p[1])
        J[1, c] = J6[1, c] + (wz * p[0] - wx * p[2])
        J[2, c] = J6[2, c] + (wx * p[1] - wy * p[0])
    pdot = fw[_PDOT:_PDOT + 3]
    for r in range(3):
        pdot[r] = _dot(J[r], v, nv)
    ov = _carray(_voidptr(ptrs[_P_OV]), (6,), np.float64)
    oa = _carray(_voidptr(ptrs[_P_OA]), (6,), np.float64)
    # Velocity of the body point at p, then p̈ = a + α × p + ω × ṗ.
    wx, wy, wz = ov[3], ov[4], ov[5]
    u0 = ov[0] + (wy * p[2] - wz * p[1])
    u1 = ov[1] + (wz * p[0] - wx * p[2])
    u2 = ov[2] + (wx * p[1] - wy * p[0])
    ax, ay, az = oa[3], oa[4], oa[5]
    acc = fw[_ACC:_ACC + 3]
    acc[0] = oa[0] + (ay * p[2] - az * p[1]) + (wy * u2 - wz * u1)
    acc[1] = oa[1] + (az * p[0] - ax * p[2]) + (wz * u0 - wx * u2)
    acc[2] = oa[2] + (ax * p[1] - ay * p[0]) + (wx * u1 - wy * u0)
    return _geometry(fw, iw, p, pdot, _TRUE)


@_njit
def _tangential(D, idx, k, pdot, vt):
    """v_t = (I - D_I⁺ D_I) ṗ for k = 2 or 3 rows (``contact_geometry.tangential_velocity``).

    Independent rows take the closed forms of ``tangential_velocity``; dependent ones
    (which it hands to ``np.linalg.pinv``) are projected out by Gram-Schmidt on the row
    space, rows below 1e-15 of the largest dropped as pinv drops small singular values.
    """
    if k == 2:
        a, b = D[idx[0]], D[idx[1]]
        t0 = a[1] * b[2] - a[2] * b[1]
        t1 = a[2] * b[0] - a[0] * b[2]
        t2 = a[0] * b[1] - a[1] * b[0]
        tt = t0 * t0 + t1 * t1 + t2 * t2
        if tt > 1e-24 * _dot3(a, a) * _dot3(b, b):
            f = (t0 * pdot[0] + t1 * pdot[1] + t2 * pdot[2]) / tt
            vt[0], vt[1], vt[2] = f * t0, f * t1, f * t2
            return
    else:
        a, b, c = D[idx[0]], D[idx[1]], D[idx[2]]
        det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
               + a[2] * (b[0] * c[1] - b[1] * c[0]))
        norms = math.sqrt(_dot3(a, a)) * math.sqrt(_dot3(b, b)) * math.sqrt(_dot3(c, c))
        if abs(det) > 1e-12 * norms:
            vt[0], vt[1], vt[2] = 0.0, 0.0, 0.0
            return
    E = np.zeros((3, 3))  # orthonormal basis of the row space
    top = 0.0
    for r in range(k):
        top = max(top, math.sqrt(_dot3(D[idx[r]], D[idx[r]])))
    rank = 0
    for r in range(k):
        e = E[rank]
        _copy(D[idx[r]], e, 3)
        for _ in range(2):  # twice is enough (Kahan)
            for j in range(rank):
                f = _dot3(E[j], e)
                for c in range(3):
                    e[c] -= f * E[j, c]
        norm = math.sqrt(_dot3(e, e))
        if norm > 1e-15 * top:
            for c in range(3):
                e[c] /= norm
            rank += 1
    _copy(pdot, vt, 3)
    for j in range(rank):
        f = _dot3(E[j], pdot)
        for c in range(3):
            vt[c] -= f * E[j, c]


@_njit
def _ys(Minv, A, w, s, tJ, k, nv, x, Y):
    """Y (k rows) = M⁻¹ (A + (w ∘ s) tJ)ᵀ, the columns of M⁻¹ Jᵀ L_I."""
    for r in range(k):
        ws = w[r] * s[r]
        for c in range(nv):
            x[c] = A[r, c] + ws * tJ[c]
        _symv(Minv, x, Y[r], nv)


@_njit
def _gram(A, Y, k, nv, G):
    for r in range(k):
        for s in range(k):
            G[r, s] = _dot(A[r], Y[s], nv)


@_njit
def _solve(ptrs, fw, iw, k, idx, v, a):
    """q̈ (into a) and λ (fw[_LAM:]) with the k constraints idx imposed; 0 or SINGULAR."""
    nv = iw[_NV]
    m = iw[_M]
    Minv = _carray(_voidptr(ptrs[_P_MINV]), (nv, nv), np.float64)
    a0 = _carray(_voidptr(ptrs[_P_DDQ]), (nv,), np.float64)
    J = _mat(fw, iw[_O_J], 3, nv)
    A = _mat(fw, iw[_O_A], 3, nv)
    Y = _mat(fw, iw[_O_Y], 3, nv)
    x = _seg(fw, iw, _O_X, nv)
    tJ = _seg(fw, iw, _O_TJ, nv)
    phi = _seg(fw, iw, _O_PHI, m)
    D = _mat(fw, iw[_O_D], m, 3)
    w = _seg(fw, iw, _O_W, m)
    kappa = _seg(fw, iw, _O_KAP, m)
    pdot, acc = fw[_PDOT:_PDOT + 3], fw[_ACC:_ACC + 3]
    rhs, lam, sgn = fw[_RHS:_RHS + 3], fw[_LAM:_LAM + 3], fw[_SGN:_SGN + 3]
    kd, kp, mu = fw[_KD], fw[_KP], fw[_MU]
    for r in range(k):
        i = idx[r]
        n = D[i]
        for c in range(nv):
            A[r, c] = n[0] * J[0, c] + n[1] * J[1, c] + n[2] * J[2, c]
        phid = _dot(A[r], v, nv)
        rhs[r] = _dot3(n, acc) + kappa[i] + kd * phid + kp * phi[i]
        sgn[r] = 1.0
    if k == 1:
        i = idx[0]
        if mu == 0.0:
            _symv(Minv, A[0], Y[0], nv)
            lam[0] = rhs[0] / _dot(A[0], Y[0], nv)
        else:
            n = D[i]
            wi = w[i]
            phid = _dot(A[0], v, nv)
            f = phid / (wi * wi)
            th = fw[_TH:_TH + 3]
            for r in range(3):
                th[r] = pdot[r] - f * n[r]
            speed = max(math.sqrt(_dot3(th, th)), fw[_VREG])
            for r in range(3):
                th[r] = th[r] / speed
            muw = mu * wi
            for c in range(nv):
                tJ[c] = muw * (th[0] * J[0, c] + th[1] * J[1, c] + th[2] * J[2, c])
                x[c] = A[0, c] + tJ[c]
            _symv(Minv, x, Y[0], nv)
            lam[0] = rhs[0] / _dot(A[0], Y[0], nv)
            if lam[0] < 0.0:  # friction grows with |λ|: s = -1 if self-consistent
                Yp = _seg(fw, iw, _O_YS, nv)
                for c in range(nv):
                    x[c] = A[0, c] - tJ[c]
                _symv(Minv, x, Yp, nv)
                lam_pull = rhs[0] / _dot(A[0], Yp, nv)
                if lam_pull <= 0.0:
                    _copy(Yp, Y[0], nv)
                    lam[0] = lam_pull
                    sgn[0] = -1.0
        for c in range(nv):
            a[c] = a0[c] - lam[0] * Y[0, c]
        return 0
    G = _mat(fw, _G, 3, 3)
    g = fw[_RHS2:_RHS2 + 3]  # a copy of the right-hand side (the solve overwrites it)
    wI = fw[_WI:_WI + 3]
    if mu == 0.0:
        for r in range(k):
            _symv(Minv, A[r], Y[r], nv)
    else:
        th = fw[_TH:_TH + 3]
        _tangential(D, idx, k, pdot, th)
        speed = max(math.sqrt(_dot3(th, th)), fw[_VREG])
        for r in range(3):
            th[r] = th[r] / speed
        for c in range(nv):
            tJ[c] = mu * (th[0] * J[0, c] + th[1] * J[1, c] + th[2] * J[2, c])
        for r in range(k):
            wI[r] = w[idx[r]]
        _ys(Minv, A, wI, sgn, tJ, k, nv, x, Y)
    _gram(A, Y, k, nv, G)
    _copy(rhs, g, k)
    if not _solve_small(G, g, k, lam):
        return SINGULAR
    if mu != 0.0:
        pull = False
        for r in range(k):
            pull = pull or lam[r] < 0.0
        if pull:
            # Self-consistent signs s = sgn λ: first the pattern the all-push solution
            # suggests, then the others in itertools.product((1, -1)) order.
            Ys = _mat(fw, iw[_O_YS], 3, nv)
            s, lam_s = fw[_SGNS:_SGNS + 3], fw[_LAMS:_LAMS + 3]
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
                _copy(rhs, g, k)
                if not _solve_small(G, g, k, lam_s):
                    return SINGULAR
                ok = True
                for r in range(k):
                    ok = ok and ((lam_s[r] < 0.0) == (s[r] < 0.0))
                if ok:
                    for r in range(k):
                        _copy(Ys[r], Y[r], nv)
                        lam[r] = lam_s[r]
                        sgn[r] = s[r]
                    break
    for c in range(nv):
        sacc = 0.0
        for r in range(k):
            sacc += Y[r, c] * lam[r]
        a[c] = a0[c] - sacc
    return 0


@_njit
def _integrate(fw, iw, q, dq, out):
    """The configuration q ⊕ dq into out, for vector-space and SO(2) joints.

    As ``pin.integrate``: q + dq for nq = nv = 1; for a continuous joint (cos, sin)
    rotated by dq, then scaled by (3 - ‖·‖²)/2 (Pinocchio's first-order renormalization).
    """
    nj = iw[_NJ]
    kinds = iw[iw[_O_JKIND]:iw[_O_JKIND] + nj]
    iq = iw[iw[_O_JQ]:iw[_O_JQ] + nj]
    iv = iw[iw[_O_JV]:iw[_O_JV] + nj]
    for j in range(nj):
        a, b = iq[j], iv[j]
        if kinds[j] == _VECTOR:
            out[a] = q[a] + dq[b]
        else:
            ca, sa, omega = q[a], q[a + 1], dq[b]
            c, s = math.cos(omega), math.sin(omega)
            o0 = c * ca - s * sa
            o1 = s * ca + c * sa
            f = (3.0 - (o0 * o0 + o1 * o1)) / 2.0
            out[a], out[a + 1] = o0 * f, o1 * f


@_njit
def _tau_eff(fw, iw, t, out):
    """The effective torque τ - f̄(t) into out, for the disturbances the kernel knows."""
    kind = iw[_DIST]
    if kind == _DIST_PYTHON:
        return
    nv = iw[_NV]
    tau = _seg(fw, iw, _O_TAU, nv)
    dist = _mat(fw, iw[_O_DIST], 3, nv)
    if kind == _DIST_NONE:
        _copy(tau, out, nv)
    elif kind == _DIST_CONSTANT:
        for j in range(nv):
            out[j] = tau[j] - dist[0, j]
    elif kind == _DIST_SINE1:
        s = math.sin(dist[1, 0] * t + dist[2, 0])
        for j in range(nv):
            out[j] = tau[j] - dist[0, j] * s
    else:
        for j in range(nv):
            out[j] = tau[j] - dist[0, j] * math.sin(dist[1, j] * t + dist[2, j])


@_njit
def _work(ptrs):
    """The work arrays fw and iw, viewed through their addresses."""
    fw = _carray(_voidptr(ptrs[_P_FW]), (ptrs[_P_NFW],), np.float64)
    iw = _carray(_voidptr(ptrs[_P_IW]), (ptrs[_P_NIW],), np.int64)
    return fw, iw


@_njit
def begin(ptrs, q_in, v_in, tau_in, t, h, substeps, mu, v_reg, max_residual):
    """Start a sample at (q, v) with τ held: copy them in, write the first stage's inputs.

    Returns:
        0 or FREE, or BAD_Q, BAD_V, BAD_TAU for a wrong length or a non-finite entry.
    """
    fw, iw = _work(ptrs)
    nv, nq = iw[_NV], iw[_NQ]
    if q_in.size != nq:
        return BAD_Q
    if v_in.size != nv:
        return BAD_V
    if tau_in.size != nv:
        return BAD_TAU
    q, v = _seg(fw, iw, _O_Q, nq), _seg(fw, iw, _O_V, nv)
    tau = _seg(fw, iw, _O_TAU, nv)
    _copy(q_in, q, nq)
    _copy(v_in, v, nv)
    _copy(tau_in, tau, nv)
    if not _finite(q, nq):
        return BAD_Q
    if not _finite(v, nv):
        return BAD_V
    if not _finite(tau, nv):
        return BAD_TAU
    fw[_T0], fw[_H], fw[_TK] = t, h, t
    fw[_MU], fw[_VREG], fw[_MAXRES] = mu, v_reg, max_residual
    iw[_NSUB] = substeps
    iw[_STAGE] = 0
    iw[_SUB] = 0
    iw[_NEV] = 0
    _copy(q, _seg(fw, iw, _O_QB, nq), nq)
    _copy(v, _seg(fw, iw, _O_VB, nv), nv)
    _tau_eff(fw, iw, t, _seg(fw, iw, _O_TB, nv))
    return 0 if iw[_NACT] > 0 else FREE


@_njit
def _release(ptrs, fw, iw, idx, k, v, a):
    """Active-set loop of ``Plant._release`` on the k constraints idx.

    Drops the most negative λ_i until every λ ≥ 0 (idx compacted in place), noting each
    drop in EV, EVF.

    Returns:
        (0 or a failure code, the remaining k, the number of drops).
    """
    m = iw[_M]
    ev = iw[iw[_O_EV]:iw[_O_EV] + m]
    evf = _seg(fw, iw, _O_EVF, m)
    lam = fw[_LAM:_LAM + 3]
    nev = _ZERO
    while k > 0:
        code = _solve(ptrs, fw, iw, k, idx, v, a)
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
        _copy(_carray(_voidptr(ptrs[_P_DDQ]), (iw[_NV],), np.float64), a, iw[_NV])
    return 0, k, nev


@_njit
def stage(ptrs):
    """One RK4 stage after ``pin.aba`` (and ``computeMinverse`` while constrained).

    Takes q̈ of the stage at the inputs QB, VB, TB, does the RK4 bookkeeping and writes
    the next stage's inputs. After the fourth stage the new state is in QN, VN and the
    next substep's first inputs; it is also copied to Q, V unless TOUCH is returned (then
    plant.py checks the touch-down and sets Q, V). Returns the FREE/LIFTED/TOUCH bits or
    an error code; on an error Q, V still hold the substep's start state.
    """
    fw, iw = _work(ptrs)
    nv, nq, m = iw[_NV], iw[_NQ], iw[_M]
    s = iw[_STAGE]
    q, v = _seg(fw, iw, _O_Q, nq), _seg(fw, iw, _O_V, nv)
    qb, vb, tb = _seg(fw, iw, _O_QB, nq), _seg(fw, iw, _O_VB, nv), _seg(fw, iw, _O_TB, nv)
    acc = _mat(fw, iw[_O_AS], 4, nv)
    a = acc[s]
    h = fw[_H]
    tk = fw[_T0] + iw[_SUB] * h
    fw[_TK] = tk
    flags = 0
    if iw[_NACT] > 0:
        code = _contact(ptrs, fw, iw, vb)
        if code:
            return code
        if s == 0:
            phi = _seg(fw, iw, _O_PHI, m)
            act = iw[iw[_O_ACT]:iw[_O_ACT] + iw[_NACT]]
            for i in act:
                if not abs(phi[i]) <= fw[_MAXRES]:
                    iw[_INFO] = i
                    fw[_INFOF] = abs(phi[i])
                    return DIVERGED
            if iw[_UNI]:
                idx = iw[iw[_O_IDX]:iw[_O_IDX] + m]
                _copy(act, idx, iw[_NACT])
                code, k, nev = _release(ptrs, fw, iw, idx, iw[_NACT], vb, a)
                if code:
                    return code
                iw[_NEV] = nev
                if nev:
                    _copy(idx, act, k)
                    iw[_NACT] = k
                    flags = LIFTED
            else:
                code = _solve(ptrs, fw, iw, iw[_NACT], act, vb, a)
                if code:
                    return code
        else:
            act = iw[iw[_O_ACT]:iw[_O_ACT] + iw[_NACT]]
            code = _solve(ptrs, fw, iw, iw[_NACT], act, vb, a)
            if code:
                return code
    else:
        _copy(_carray(_voidptr(ptrs[_P_DDQ]), (nv,), np.float64), a, nv)
    h2 = 0.5 * h
    dq = _seg(fw, iw, _O_DQ, nv)
    v2, v3, v4 = _seg(fw, iw, _O_V2, nv), _seg(fw, iw, _O_V3, nv), _seg(fw, iw, _O_V4, nv)
    if s == 0:
        for j in range(nv):
            v2[j] = v[j] + h2 * a[j]
            dq[j] = h2 * v[j]
        _integrate(fw, iw, q, dq, qb)
        _copy(v2, vb, nv)
        _tau_eff(fw, iw, tk + h2, tb)
    elif s == 1:
        for j in range(nv):
            v3[j] = v[j] + h2 * a[j]
            dq[j] = h2 * v2[j]
        _integrate(fw, iw, q, dq, qb)
        _copy(v3, vb, nv)
    elif s == 2:
        for j in range(nv):
            v4[j] = v[j] + h * a[j]
            dq[j] = h * v3[j]
        _integrate(fw, iw, q, dq, qb)
        _copy(v4, vb, nv)
        _tau_eff(fw, iw, tk + h, tb)
    else:
        h6 = h / 6.0
        qn, vn = _seg(fw, iw, _O_QN, nq), _seg(fw, iw, _O_VN, nv)
        for j in range(nv):
            dq[j] = h6 * (v[j] + 2.0 * (v2[j] + v3[j]) + v4[j])
            vn[j] = v[j] + h6 * (acc[0, j] + 2.0 * (acc[1, j] + acc[2, j]) + acc[3, j])
        _integrate(fw, iw, q, dq, qn)
        if not (math.isfinite(_dot(vn, vn, nv)) and math.isfinite(_dot(qn, qn, nq))):
            return NON_FINITE
        iw[_SUB] += 1
        _copy(qn, qb, nq)
        _copy(vn, vb, nv)
        _tau_eff(fw, iw, fw[_T0] + iw[_SUB] * h, tb)
        if iw[_UNI] and iw[_NACT] < m:
            flags |= TOUCH  # Q, V keep the substep's start; plant.py checks touch-down
        else:
            _copy(qn, q, nq)
            _copy(vn, v, nv)
    iw[_STAGE] = (s + 1) % 4
    if iw[_NACT] == 0:
        flags |= FREE
    return flags


@_njit
def _clear_rank(fw, iw, idx, k):
    """Whether A = D_I J clearly has full rank: σ_min(A) > 1e-6 max(w_I) ‖J‖_F.

    From the Gram matrix G = A Aᵀ (k ≤ 3): λ_min(G) ≥ det G / (tr G)^(k-1). Where this
    bound says so, the SVD test of ``Plant._check_rank`` (σ_min > 1e-9 max(w_I) ‖J‖₂)
    passes too, whatever the round-off of the bound; otherwise plant.py runs that test.
    """
    if k == 0:
        return 1
    nv, m = iw[_NV], iw[_M]
    J = _mat(fw, iw[_O_J], 3, nv)
    A = _mat(fw, iw[_O_A], 3, nv)
    D = _mat(fw, iw[_O_D], m, 3)
    w = _seg(fw, iw, _O_W, m)
    G = _mat(fw, _G, 3, 3)
    top = 0.0
    for r in range(k):
        n = D[idx[r]]
        top = max(top, w[idx[r]])
        for c in range(nv):
            A[r, c] = n[0] * J[0, c] + n[1] * J[1, c] + n[2] * J[2, c]
    _gram(A, A, k, nv, G)
    jf = 0.0
    for r in range(3):
        jf += _dot(J[r], J[r], nv)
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


@_njit
def evaluate(ptrs, v, mask, resolve, mu, v_reg):
    """``Plant.dynamics`` after ``pin.aba`` (WORLD) and ``computeMinverse`` at (q, v, τ_eff).

    Imposes the constraints of ``mask``, dropping (without events) those whose λ_i would
    be negative when ``resolve``; writes q̈, λ (m), F, Φ̇, Φ̈, the residual and the
    enforced set to the DA ... DRES and DACT segments (Φ, D, w and J stay in theirs).

    Returns:
        0; a failure code; or NON_FINITE with the first non-finite output (0 q̈, 1 λ,
        2 F, 3 Φ̇, 4 Φ̈, 5 the residual) in iw[_INFO].
    """
    fw, iw = _work(ptrs)
    nv, m = iw[_NV], iw[_M]
    if v.size != nv or mask.size != m:
        return BAD_V
    fw[_MU], fw[_VREG] = mu, v_reg
    code = _contact(ptrs, fw, iw, v)
    if code:
        return code
    idx = iw[iw[_O_IDX]:iw[_O_IDX] + m]
    k = _ZERO
    for i in range(m):
        if mask[i]:
            idx[k] = i
            k += 1
    iw[_RANK_OK] = _clear_rank(fw, iw, idx, k)
    a = _seg(fw, iw, _O_DA, nv)
    a0 = _carray(_voidptr(ptrs[_P_DDQ]), (nv,), np.float64)
    if resolve:
        code, k, _ = _release(ptrs, fw, iw, idx, k, v, a)
    elif k > 0:
        code = _solve(ptrs, fw, iw, k, idx, v, a)
    else:
        _copy(a0, a, nv)
    if code:
        return code
    phi = _seg(fw, iw, _O_PHI, m)
    D = _mat(fw, iw[_O_D], m, 3)
    w = _seg(fw, iw, _O_W, m)
    kappa = _seg(fw, iw, _O_KAP, m)
    J = _mat(fw, iw[_O_J], 3, nv)
    pdot, acc = fw[_PDOT:_PDOT + 3], fw[_ACC:_ACC + 3]
    lam_k, sgn, th = fw[_LAM:_LAM + 3], fw[_SGN:_SGN + 3], fw[_TH:_TH + 3]
    lam = _seg(fw, iw, _O_DLAM, m)
    F = _seg(fw, iw, _O_DF, 3)
    phid = _seg(fw, iw, _O_DPHID, m)
    phidd = _seg(fw, iw, _O_DPHIDD, m)
    res = _seg(fw, iw, _O_DRES, m)
    enforced = iw[iw[_O_DACT]:iw[_O_DACT] + m]
    for i in range(m):
        lam[i] = 0.0
        enforced[i] = 0
    for j in range(3):
        F[j] = 0.0
    for r in range(k):
        lam[idx[r]] = lam_k[r]
        enforced[idx[r]] = 1
    if k > 0:
        for j in range(3):
            f = 0.0
            for r in range(k):
                f += D[idx[r], j] * lam_k[r]
            F[j] = f
        if fw[_MU] != 0.0:
            c = 0.0
            for r in range(k):
                c += (w[idx[r]] * sgn[r]) * lam_k[r]
            for j in range(3):
                F[j] = F[j] + fw[_MU] * th[j] * c
    pddot = fw[_TH:_TH + 3]  # t̂ is no longer needed
    for r in range(3):
        f = 0.0
        for c in range(nv):
            f += J[r, c] * (a[c] - a0[c])
        pddot[r] = acc[r] + f
    kd, kp = fw[_KD], fw[_KP]
    for i in range(m):
        phid[i] = _dot3(D[i], pdot)
        phidd[i] = _dot3(D[i], pddot) + kappa[i]
        target = -kd * phid[i] - kp * phi[i]
        res[i] = phidd[i] - target if enforced[i] else 0.0
    outputs = (a, lam, F, phid, phidd, res)
    for n in range(6):
        if not _finite(outputs[n], outputs[n].size):
            iw[_INFO] = n
            return NON_FINITE
    return 0


@_njit
def guard(ptrs):
    """Check |φ_i| ≤ max_residual of the active constraints at the state's kinematics.

    Call after ``pin.forwardKinematics(model, data, q)``. Returns 0, DIVERGED or a
    failure code.
    """
    fw, iw = _work(ptrs)
    p = _frame_position(ptrs, fw)
    code = _geometry(fw, iw, p, p, _FALSE)
    if code:
        return code
    phi = _seg(fw, iw, _O_PHI, iw[_M])
    for i in iw[iw[_O_ACT]:iw[_O_ACT] + iw[_NACT]]:
        if not abs(phi[i]) <= fw[_MAXRES]:
            iw[_INFO] = i
            fw[_INFOF] = abs(phi[i])
            return DIVERGED
    return 0


# ---------------------------------------------------------------------------- Python side
OUTPUT_NAMES = ("a", "lam", "F", "phi_dot", "phi_ddot", "residual")
"""The outputs of evaluate, in the order of its NON_FINITE index."""

FAILURES = {
    AT_CENTRE: "sphere: φ is not differentiable at the centre",
    ON_AXIS: "cylinder: φ is not differentiable on the axis",
    SINGULAR: "Singular matrix",
}
"""The messages of the numpy path's exceptions for the kernel's failure codes."""

_SIGNATURES = {
    "begin": "int64(int64[::1], float64[::1], float64[::1], float64[::1], float64, float64, "
             "int64, float64, float64, float64)",
    "stage": "int64(int64[::1])",
    "guard": "int64(int64[::1])",
    "evaluate": "int64(int64[::1], float64[::1], boolean[::1], boolean, float64, float64)",
}
_compiled = False


def ensure_compiled() -> float:
    """Compile the kernels, or load them from numba's on-disk cache, once per process.

    Imports numba and replaces every function marked @_njit in this module by its
    numba dispatcher (``cache=True``), then compiles the entry points for the only
    argument types they take and locks them (other types raise TypeError).

    Returns:
        The seconds it took; 0 when they were ready.

    Raises:
        Exception: Whatever numba raises when it cannot compile them (the plant then
            stays on its numpy path).
    """
    global _compiled, _voidptr, _carray, _farray
    if _compiled:
        return 0.0
    start = time.perf_counter()
    numba, voidptr = _numba_helpers()
    namespace = globals()
    _voidptr, _carray, _farray = voidptr, numba.carray, numba.farray
    for name, options in _JITTED.items():
        fn = namespace[name]
        fn = getattr(fn, "py_func", fn)
        namespace[name] = numba.njit(cache=True, error_model="numpy", nogil=True,
                                     **options)(fn)
    for name, signature in _SIGNATURES.items():
        dispatcher = namespace[name]
        dispatcher.compile(signature)
        dispatcher.disable_compile()
    _compiled = True
    return time.perf_counter() - start


def unsupported(model: pin.Model, surfaces, disturbance: Disturbance | None) -> str:
    """Why the kernel cannot run this plant ("" when it can)."""
    for jid in range(1, model.njoints):
        name = model.joints[jid].shortname()
        if name not in _JOINT_KINDS:
            return f"joint {model.names[jid]!r} is a {name}, which the kernel does not integrate"
    for s in surfaces:
        if type(s) not in (Plane, Sphere, Cylinder):
            return f"surface {type(s).__name__} has no compiled form"
    return ""


class PlantKernel:
    """Buffers and compiled stages of one plant (private to it; nothing is shared).

    Args:
        model: The plant's model.
        data: The plant's own data; the kernel reads its buffers in place, so it must live
            as long as the kernel (the plant keeps both).
        frame_id: Contact frame.
        surfaces: The true surfaces (planes, spheres, cylinders).
        disturbance: f̄(t) or None; constant and sine ones are evaluated in the kernel,
            any other by ``plant.py`` before each stage (:attr:`python_disturbance`).
        unilateral: Whether lift-off is possible.
        kd: 2 ζ ω.
        kp: ω².
    """

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int, surfaces,
                 disturbance: Disturbance | None, unilateral: bool, kd: float, kp: float):
        nv, nq, m = model.nv, model.nq, len(surfaces)
        frame = model.frames[frame_id]
        parent = frame.parentJoint
        joints = range(1, model.njoints)
        support = [c for j in model.supports[parent] if j > 0
                   for c in range(model.joints[j].idx_v,
                                  model.joints[j].idx_v + model.joints[j].nv)]
        ints = {
            _O_JKIND: [_JOINT_KINDS[model.joints[j].shortname()] for j in joints],
            _O_JQ: [model.joints[j].idx_q for j in joints],
            _O_JV: [model.joints[j].idx_v for j in joints],
            _O_SUP: support,
            _O_SKIND: [_surface_kind(s) for s in surfaces],
            _O_ACT: [0] * m, _O_EV: [0] * m, _O_IDX: [0] * m, _O_DACT: [0] * m,
        }
        floats = {
            _O_Q: nq, _O_V: nv, _O_TAU: nv, _O_QB: nq, _O_VB: nv, _O_TB: nv, _O_QN: nq,
            _O_VN: nv, _O_AS: 4 * nv, _O_V2: nv, _O_V3: nv, _O_V4: nv, _O_DQ: nv,
            _O_J: 3 * nv, _O_A: 3 * nv, _O_Y: 3 * nv, _O_YS: 3 * nv, _O_X: nv, _O_TJ: nv,
            _O_PHI: m, _O_D: 3 * m, _O_W: m, _O_KAP: m, _O_SURF: _SURF_STRIDE * m,
            _O_DIST: 3 * nv, _O_EVF: m, _O_DA: nv, _O_DLAM: m, _O_DF: 3, _O_DPHID: m,
            _O_DPHIDD: m, _O_DRES: m,
        }
        size = _IW_HEADER + sum(len(x) for x in ints.values())
        iw = np.zeros(size, dtype=np.int64)
        at = _IW_HEADER
        for slot, values in ints.items():
            iw[slot] = at
            iw[at:at + len(values)] = values
            at += len(values)
        at = _FW_HEADER
        for slot, n in floats.items():
            iw[slot] = at
            at += n
        fw = np.zeros(at)
        all_planes = all(type(s) is Plane for s in surfaces)
        iw[_NV], iw[_NQ], iw[_M], iw[_NJ] = nv, nq, m, model.njoints - 1
        iw[_NSUP], iw[_UNI], iw[_PLANES] = len(support), int(unilateral), int(all_planes)
        fw[_KD], fw[_KP] = kd, kp
        fw[_FP:_FP + 3] = frame.placement.translation
        sp = self._seg(fw, iw, _O_SURF, _SURF_STRIDE * m).reshape(m, _SURF_STRIDE)
        for i, s in enumerate(surfaces):
            sp[i, :] = _surface_params(s)
        self.python_disturbance = False
        dist = self._seg(fw, iw, _O_DIST, 3 * nv).reshape(3, nv)
        if disturbance is None:
            iw[_DIST] = _DIST_NONE
        elif type(disturbance) is ConstantDisturbance:
            iw[_DIST] = _DIST_CONSTANT
            dist[0] = disturbance.value
        elif type(disturbance) is SineDisturbance:
            # a ∘ sin(ω t + φ) with ω = 2π ν, as SineDisturbance evaluates it; one scalar
            # sine when ω and φ are shared.
            omega = 2.0 * math.pi * disturbance.frequency
            dist[0], dist[1], dist[2] = disturbance.amplitude, omega, disturbance.phase
            shared = bool(np.all(omega == omega[0]) and np.all(disturbance.phase
                                                                == disturbance.phase[0]))
            iw[_DIST] = _DIST_SINE1 if shared else _DIST_SINE
        else:
            iw[_DIST] = _DIST_PYTHON
            self.python_disturbance = True
        self.fw, self.iw = fw, iw
        # Pinocchio's buffers, viewed in place; the views keep their addresses alive.
        self._views = (data.J, data.Minv, data.ddq, data.oMi[parent].translation,
                       data.oMi[parent].rotation, data.ov[parent].vector,
                       data.oa[parent].vector)
        shapes = ((6, nv), (nv, nv), (nv,), (3,), (3, 3), (6,), (6,))
        orders = ("F", "C", "C", "C", "F", "C", "C")  # as Pinocchio stores them
        for view, shape, order in zip(self._views, shapes, orders, strict=True):
            if view.shape != shape or view.dtype != np.float64 or view.flags.owndata:
                raise RuntimeError(f"a pinocchio buffer of shape {view.shape} is not a view")
            if not view.flags[f"{order}_CONTIGUOUS"]:
                raise RuntimeError(f"a pinocchio buffer of shape {view.shape} is not "
                                   f"{order}-contiguous")
        self.ptrs = np.array([*(view.ctypes.data for view in self._views), fw.ctypes.data,
                              iw.ctypes.data, fw.size, iw.size], dtype=np.int64)
        self.q, self.v = self._seg(fw, iw, _O_Q, nq), self._seg(fw, iw, _O_V, nv)
        self.tau = self._seg(fw, iw, _O_TAU, nv)
        self.qb, self.vb = self._seg(fw, iw, _O_QB, nq), self._seg(fw, iw, _O_VB, nv)
        self.tb = self._seg(fw, iw, _O_TB, nv)
        self.qn, self.vn = self._seg(fw, iw, _O_QN, nq), self._seg(fw, iw, _O_VN, nv)
        # What evaluate() leaves (Plant.dynamics).
        self.phi, self.w = self._seg(fw, iw, _O_PHI, m), self._seg(fw, iw, _O_W, m)
        self.D = self._seg(fw, iw, _O_D, 3 * m).reshape(m, 3)
        self.J = self._seg(fw, iw, _O_J, 3 * nv).reshape(3, nv)
        self.outputs = {name: self._seg(fw, iw, slot, n) for name, slot, n in (
            ("a", _O_DA, nv), ("lam", _O_DLAM, m), ("F", _O_DF, 3), ("phi_dot", _O_DPHID, m),
            ("phi_ddot", _O_DPHIDD, m), ("residual", _O_DRES, m))}
        o = int(iw[_O_DACT])
        self.enforced = iw[o:o + m]

    def rank_is_clear(self) -> bool:
        """After evaluate: whether D J of the given constraints clearly has full rank."""
        return bool(self.iw[_RANK_OK])

    @staticmethod
    def _seg(fw, iw, slot, n):
        o = int(iw[slot])
        return fw[o:o + n]

    def set_active(self, idx) -> None:
        """Impose exactly the constraints idx (sorted)."""
        o = int(self.iw[_O_ACT])
        self.iw[_NACT] = len(idx)
        self.iw[o:o + len(idx)] = idx

    def active(self) -> list[int]:
        """The kernel's active constraints."""
        o = int(self.iw[_O_ACT])
        return [int(i) for i in self.iw[o:o + self.iw[_NACT]]]

    def lift_offs(self) -> list[tuple[int, float]]:
        """(constraint, λ_i) of the lift-offs of the last first stage."""
        o, f = int(self.iw[_O_EV]), int(self.iw[_O_EVF])
        return [(int(self.iw[o + r]), float(self.fw[f + r])) for r in range(self.iw[_NEV])]

    def info(self) -> tuple[int, float]:
        """(constraint, |φ_i|) of a DIVERGED code."""
        return int(self.iw[_INFO]), float(self.fw[_INFOF])

    def substep_time(self) -> float:
        """Start time of the substep of the last stage [s]."""
        return float(self.fw[_TK])


def _surface_kind(s) -> int:
    return {Plane: PLANE, Sphere: SPHERE, Cylinder: CYLINDER}[type(s)]


def _surface_params(s) -> list[float]:
    if type(s) is Plane:
        n, p0 = s.normal, s.point
        return [*n, *p0, float(n @ p0), float(np.linalg.norm(n)), 0.0, 0.0]
    if type(s) is Sphere:
        sign = 1.0 if s.side == "outside" else -1.0
        return [*s.center, s.radius, sign, 0.0, 0.0, 0.0, 0.0, 0.0]
    sign = 1.0 if s.side == "outside" else -1.0
    return [*s.point, *s.axis, s.radius, sign, 0.0, 0.0]
