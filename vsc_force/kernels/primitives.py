"""The one compiled copy of the math both kernels share (numba, compiled on request).

Surface terms of a packed record (:mod:`vsc_force.kernels.layout`), the small LU solve,
the contact-point Jacobian and its rate, and the tangential velocity. The controller step
(:mod:`~vsc_force.kernels.step_kernels`) and the plant stage
(:mod:`~vsc_force.kernels.plant_stage`) call them; their numpy counterparts are the
surface classes of :mod:`vsc_force.model.surfaces` and the tests hold the two together.
"""

from __future__ import annotations

import math

from .jit import LazyKernels
from .layout import (
    OP_ADD,
    OP_ATAN,
    OP_CONST,
    OP_COS,
    OP_COSH,
    OP_EXP,
    OP_LOG,
    OP_MUL,
    OP_NEG,
    OP_POW,
    OP_SIN,
    OP_SINH,
    OP_SQRT,
    OP_TAN,
    OP_TANH,
    SURF_CYLINDER,
    SURF_DATA,
    SURF_ELLIPSOID,
    SURF_HEIGHTFIELD,
    SURF_IMPLICIT,
    SURF_PLANE,
    SURF_SPHERE,
    SURFACE_AT_CENTRE,
    SURFACE_OK,
    SURFACE_ON_AXIS,
)

kernel = LazyKernels(globals())


def ensure_compiled() -> None:
    """Turn the primitives into numba dispatchers (before a kernel that calls them)."""
    kernel.compile()


@kernel(inline="always")
def dot3(a, b):
    """aᵀ b of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# ---------------------------------------------------------------- surfaces
@kernel
def surface_terms(code, s, p, pdot, grad, hv):
    """φ, ∇φ and (∇²φ) ṗ of one packed surface at p, ṗ (Eq. 3; ``model.surfaces``).

    Args:
        code: The record's SURF_* code.
        s: The record (``layout.SURF_STRIDE`` floats).
        p: Position [m] (3).
        pdot: Velocity ṗ [m/s] (3).
        grad: Out: ∇φ(p) (3).
        hv: Out: ∇²φ(p) ṗ (3), so that Ḋ_i = hvᵀ and ṗᵀ∇²φ ṗ = ṗᵀ hv.

    Returns:
        (SURFACE_OK or a failure code, φ(p), ‖∇φ(p)‖).
    """
    if code == SURF_PLANE:
        # s = [n, p0, nᵀp0, ‖n‖]: φ = nᵀ(p - p0), ∇φ = n, ∇²φ = 0.
        phi = 0.0
        for k in range(3):
            phi += s[k] * (p[k] - s[3 + k])
            grad[k] = s[k]
            hv[k] = 0.0
        return SURFACE_OK, phi, s[7]
    if code == SURF_ELLIPSOID:
        # s = [c, K, sℓ/2] with K = sℓ R Λ⁻² Rᵀ: φ = sℓ/2 - dᵀK d/2, ∇φ = -K d, ∇²φ = -K.
        d0, d1, d2 = p[0] - s[0], p[1] - s[1], p[2] - s[2]
        quad = 0.0
        for k in range(3):
            kd = s[3 + 3 * k] * d0 + s[4 + 3 * k] * d1 + s[5 + 3 * k] * d2
            grad[k] = -kd
            hv[k] = -(s[3 + 3 * k] * pdot[0] + s[4 + 3 * k] * pdot[1]
                      + s[5 + 3 * k] * pdot[2])
            quad += (d0, d1, d2)[k] * kd
        return SURFACE_OK, s[12] - 0.5 * quad, math.sqrt(dot3(grad, grad))
    if code == SURF_HEIGHTFIELD:
        return heightfield_terms(s, p, pdot, grad, hv)
    if code == SURF_IMPLICIT:
        return implicit_terms(s, p, pdot, grad, hv)
    # Sphere s = [c, R, sign], cylinder s = [p0, a, R, sign]: φ = ±(R - ρ), ∇φ = ∓u and
    # ∇²φ = ∓(P - u uᵀ)/ρ with P = I (sphere) or I - a aᵀ (cylinder).
    dx, dy, dz = p[0] - s[0], p[1] - s[1], p[2] - s[2]
    ap = 0.0
    if code == SURF_CYLINDER:
        ax, ay, az = s[3], s[4], s[5]
        ad = ax * dx + ay * dy + az * dz
        dx, dy, dz = dx - ad * ax, dy - ad * ay, dz - ad * az
        ap = ax * pdot[0] + ay * pdot[1] + az * pdot[2]
        radius, sign = s[6], s[7]
    else:
        radius, sign = s[3], s[4]
    rho = math.sqrt(dx * dx + dy * dy + dz * dz)
    if rho < 1e-12:
        return (SURFACE_AT_CENTRE if code == SURF_SPHERE else SURFACE_ON_AXIS), 0.0, 0.0
    ux, uy, uz = dx / rho, dy / rho, dz / rho
    grad[0], grad[1], grad[2] = -sign * ux, -sign * uy, -sign * uz
    up = ux * pdot[0] + uy * pdot[1] + uz * pdot[2]
    for k in range(3):
        along = s[3 + k] * ap if code == SURF_CYLINDER else 0.0
        hv[k] = -sign * (pdot[k] - along - (ux, uy, uz)[k] * up) / rho
    return SURFACE_OK, sign * (radius - rho), 1.0


@kernel(inline="always")
def _cubic_basis(s):
    """The uniform cubic B-spline basis B_a(s), B_a'(s), B_a''(s), a = 0..3 (``bspline``)."""
    r = 1.0 - s
    s2 = s * s
    s3 = s2 * s
    return ((r * r * r / 6.0, (3.0 * s3 - 6.0 * s2 + 4.0) / 6.0,
             (-3.0 * s3 + 3.0 * s2 + 3.0 * s + 1.0) / 6.0, s3 / 6.0),
            (-0.5 * r * r, 1.5 * s2 - 2.0 * s, -1.5 * s2 + s + 0.5, 0.5 * s2),
            (r, 3.0 * s - 2.0, 1.0 - 3.0 * s, s))


@kernel
def heightfield_terms(s, p, pdot, grad, hv):
    """φ, ∇φ, ∇²φ ṗ of a heightfield record (``model.freeform.heightfield``).

    s = [o, e_u, e_v, a, 1/Δu, 1/Δv, σ, data offset], data = [n_u, n_v, C row-major]:
    (u, v, w) = Rᵀ(p - o), h the bicubic B-spline of C, φ = σ(h - w), ∇φ = σ R [h_u, h_v,
    -1] and ∇²φ ṗ = σ (e_u, e_v) ∇²h (e_u, e_v)ᵀ ṗ.
    """
    o = int(s[SURF_DATA])
    nu, nv = int(s[o]), int(s[o + 1])
    c0, ncol = o + 2, nv + 2
    d0, d1, d2 = p[0] - s[0], p[1] - s[1], p[2] - s[2]
    u = s[3] * d0 + s[4] * d1 + s[5] * d2
    v = s[6] * d0 + s[7] * d1 + s[8] * d2
    w = s[9] * d0 + s[10] * d1 + s[11] * d2
    x, y = u * s[12], v * s[13]
    i = min(max(math.floor(x), 0), nu - 2)
    j = min(max(math.floor(y), 0), nv - 2)
    bu, du, ddu = _cubic_basis(x - i)
    bv, dv, ddv = _cubic_basis(y - j)
    h = hu = hv_ = huu = huv = hvv = 0.0
    for a in range(4):
        row = c0 + (i + a) * ncol + j
        for b in range(4):
            c = s[row + b]
            h += c * bu[a] * bv[b]
            hu += c * du[a] * bv[b]
            hv_ += c * bu[a] * dv[b]
            huu += c * ddu[a] * bv[b]
            huv += c * du[a] * dv[b]
            hvv += c * bu[a] * ddv[b]
    hu *= s[12]
    hv_ *= s[13]
    huu *= s[12] * s[12]
    huv *= s[12] * s[13]
    hvv *= s[13] * s[13]
    sigma = s[14]
    pu = s[3] * pdot[0] + s[4] * pdot[1] + s[5] * pdot[2]
    pv = s[6] * pdot[0] + s[7] * pdot[1] + s[8] * pdot[2]
    gu, gv = huu * pu + huv * pv, huv * pu + hvv * pv
    for k in range(3):
        grad[k] = sigma * (hu * s[3 + k] + hv_ * s[6 + k] - s[9 + k])
        hv[k] = sigma * (gu * s[3 + k] + gv * s[6 + k])
    return SURFACE_OK, sigma * (h - w), math.sqrt(dot3(grad, grad))


@kernel
def implicit_terms(s, p, pdot, grad, hv):
    """φ, ∇φ, ∇²φ ṗ of an implicit record: a straight-line program (``model.freeform.implicit``).

    s = [A (row-major), b, ..., data offset], data = [n_ops, n_regs, 10 output registers,
    per op (code, destination, a, b), then n_regs floats of scratch]: registers 0-2 hold
    x = A p + b (the motion keys' map), an op writes reg[destination]
    from reg[a] (and reg[b]; OP_CONST writes a itself), and the outputs are φ, ∇φ (3) and
    the Hessian's upper triangle (xx, xy, xz, yy, yz, zz). A domain error (log of a
    negative number) gives NaN, which the loops' finiteness checks report.
    """
    o = int(s[SURF_DATA])
    n_ops, n_regs = int(s[o]), int(s[o + 1])
    outs = o + 2
    ops = outs + 10
    reg = s[ops + 4 * n_ops:ops + 4 * n_ops + n_regs]  # the record's own scratch
    for r in range(3):  # x = A p + b (the motion keys), s = [A row-major, b]
        reg[r] = s[3 * r] * p[0] + s[3 * r + 1] * p[1] + s[3 * r + 2] * p[2] + s[9 + r]
    for k in range(n_ops):
        base = ops + 4 * k
        code, dst = int(s[base]), int(s[base + 1])
        a, b = s[base + 2], s[base + 3]
        if code == OP_CONST:
            reg[dst] = a
            continue
        x = reg[int(a)]
        if code == OP_ADD:
            reg[dst] = x + reg[int(b)]
        elif code == OP_MUL:
            reg[dst] = x * reg[int(b)]
        elif code == OP_POW:
            reg[dst] = x ** reg[int(b)]
        elif code == OP_NEG:
            reg[dst] = -x
        elif code == OP_SIN:
            reg[dst] = math.sin(x)
        elif code == OP_COS:
            reg[dst] = math.cos(x)
        elif code == OP_EXP:
            reg[dst] = math.exp(x)
        elif code == OP_LOG:
            reg[dst] = math.log(x)
        elif code == OP_SQRT:
            reg[dst] = math.sqrt(x)
        elif code == OP_TANH:
            reg[dst] = math.tanh(x)
        elif code == OP_TAN:
            reg[dst] = math.tan(x)
        elif code == OP_ATAN:
            reg[dst] = math.atan(x)
        elif code == OP_SINH:
            reg[dst] = math.sinh(x)
        elif code == OP_COSH:
            reg[dst] = math.cosh(x)
    # ∇φ = Aᵀ ∇f, ∇²φ ṗ = Aᵀ ∇²f (A ṗ)
    g0, g1, g2 = reg[int(s[outs + 1])], reg[int(s[outs + 2])], reg[int(s[outs + 3])]
    hxx, hxy, hxz = reg[int(s[outs + 4])], reg[int(s[outs + 5])], reg[int(s[outs + 6])]
    hyy, hyz, hzz = reg[int(s[outs + 7])], reg[int(s[outs + 8])], reg[int(s[outs + 9])]
    a0 = s[0] * pdot[0] + s[1] * pdot[1] + s[2] * pdot[2]
    a1 = s[3] * pdot[0] + s[4] * pdot[1] + s[5] * pdot[2]
    a2 = s[6] * pdot[0] + s[7] * pdot[1] + s[8] * pdot[2]
    k0 = hxx * a0 + hxy * a1 + hxz * a2
    k1 = hxy * a0 + hyy * a1 + hyz * a2
    k2 = hxz * a0 + hyz * a1 + hzz * a2
    for k in range(3):
        grad[k] = s[k] * g0 + s[3 + k] * g1 + s[6 + k] * g2
        hv[k] = s[k] * k0 + s[3 + k] * k1 + s[6 + k] * k2
    return SURFACE_OK, reg[int(s[outs])], math.sqrt(dot3(grad, grad))


# ---------------------------------------------------------------- small linear algebra
@kernel
def lu_factor(A, n, piv):
    """In-place LU with partial pivoting of A[:n, :n] (P A = L U, as LAPACK getrf).

    Returns:
        False when a pivot is exactly zero (as LAPACK's gesv; the factors then hold inf).
    """
    ok = True
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if big == 0.0:
            ok = False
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
    return ok


@kernel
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


@kernel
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


# ---------------------------------------------------------------- contact point
@kernel
def point_jacobian(J6, p, cols, out):
    """J_p = J_v + J_ω × p on the columns ``cols`` (the others are left as they are).

    J6 holds world joint Jacobians (6 x nv, ``data.J``); J_p is the world-aligned linear
    Jacobian of the body point at p (``getFrameJacobian`` in LOCAL_WORLD_ALIGNED).
    """
    for c in cols:
        wx, wy, wz = J6[3, c], J6[4, c], J6[5, c]
        out[0, c] = J6[0, c] + (wy * p[2] - wz * p[1])
        out[1, c] = J6[1, c] + (wz * p[0] - wx * p[2])
        out[2, c] = J6[2, c] + (wx * p[1] - wy * p[0])


@kernel
def point_jacobian_rate(J6, dJ6, p, pdot, cols, out):
    """J̇_p = J̇_v + J̇_ω × p + J_ω × ṗ on the columns ``cols``, as :func:`point_jacobian`."""
    for c in cols:
        wx, wy, wz = J6[3, c], J6[4, c], J6[5, c]
        ax, ay, az = dJ6[3, c], dJ6[4, c], dJ6[5, c]
        out[0, c] = dJ6[0, c] + (ay * p[2] - az * p[1]) + (wy * pdot[2] - wz * pdot[1])
        out[1, c] = dJ6[1, c] + (az * p[0] - ax * p[2]) + (wz * pdot[0] - wx * pdot[2])
        out[2, c] = dJ6[2, c] + (ax * p[1] - ay * p[0]) + (wx * pdot[1] - wy * pdot[0])


@kernel
def tangential_velocity(D, idx, k, pdot, E, vt):
    """v_t = (I - D_I⁺ D_I) ṗ into vt, with D_I the k ≤ 3 rows idx of D (3).

    One row: ṗ - (nᵀṗ / nᵀn) n; two independent rows: along their cross product; three
    independent rows: 0. Dependent rows are projected out by Gram-Schmidt on the row space
    (E, 3 x 3 scratch), rows below 1e-15 of the largest dropped as ``pinv`` drops small
    singular values (``forces.sliding_direction``).
    """
    if k == 1:
        n = D[idx[0]]
        f = dot3(n, pdot) / dot3(n, n)
        for c in range(3):
            vt[c] = pdot[c] - f * n[c]
        return
    if k == 2:
        a, b = D[idx[0]], D[idx[1]]
        t0 = a[1] * b[2] - a[2] * b[1]
        t1 = a[2] * b[0] - a[0] * b[2]
        t2 = a[0] * b[1] - a[1] * b[0]
        tt = t0 * t0 + t1 * t1 + t2 * t2
        if tt > 1e-24 * dot3(a, a) * dot3(b, b):
            f = (t0 * pdot[0] + t1 * pdot[1] + t2 * pdot[2]) / tt
            vt[0], vt[1], vt[2] = f * t0, f * t1, f * t2
            return
    else:
        a, b, c = D[idx[0]], D[idx[1]], D[idx[2]]
        det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
               + a[2] * (b[0] * c[1] - b[1] * c[0]))
        norms = math.sqrt(dot3(a, a)) * math.sqrt(dot3(b, b)) * math.sqrt(dot3(c, c))
        if abs(det) > 1e-12 * norms:
            vt[0], vt[1], vt[2] = 0.0, 0.0, 0.0
            return
    top = 0.0
    for r in range(k):
        top = max(top, math.sqrt(dot3(D[idx[r]], D[idx[r]])))
    rank = 0
    for r in range(k):
        e = E[rank]
        for c in range(3):
            e[c] = D[idx[r], c]
        for _ in range(2):  # twice is enough (Kahan)
            for j in range(rank):
                f = dot3(E[j], e)
                for c in range(3):
                    e[c] -= f * E[j, c]
        norm = math.sqrt(dot3(e, e))
        if norm > 1e-15 * top:
            for c in range(3):
                e[c] /= norm
            rank += 1
    for c in range(3):
        vt[c] = pdot[c]
    for j in range(rank):
        f = dot3(E[j], pdot)
        for c in range(3):
            vt[c] -= f * E[j, c]
