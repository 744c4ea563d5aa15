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
    SURF_CYLINDER,
    SURF_ELLIPSOID,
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
