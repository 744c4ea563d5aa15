"""The uniform bicubic B-spline that interpolates a grid of heights (C², numpy).

A grid of n_u x n_v heights h_ij at (i Δu, j Δv) is interpolated by the tensor-product
cubic B-spline on the uniform knots of the grid,

    h(u, v) = Σ_a Σ_b C[i + a, j + b] B_a(s) B_b(t),   a, b = 0..3,

on the cell i = ⌊u/Δu⌋, j = ⌊v/Δv⌋ with local s = u/Δu - i, t = v/Δv - j and the
uniform cubic basis B_0 = (1 - s)³/6, B_1 = (3s³ - 6s² + 4)/6, B_2 = (-3s³ + 3s² + 3s +
1)/6, B_3 = s³/6. The coefficients C ((n_u + 2) x (n_v + 2)) solve the interpolation
conditions (C[k] + 4 C[k + 1] + C[k + 2])/6 = h_k along each axis plus the not-a-knot end
conditions (the third derivative is continuous at the second and the second-to-last
node), so the interpolation error is O(Δ⁴) in h, O(Δ³) in ∇h and O(Δ²) in ∇²h up to the
grid's edges. h is C² everywhere (a cubic B-spline); outside the grid the edge cells'
polynomials continue it. The compiled twin is ``kernels.primitives.heightfield_terms``.
"""

from __future__ import annotations

import numpy as np

MIN_NODES = 4
"""Fewest grid nodes along each axis (the not-a-knot conditions need five coefficients)."""


def _solve_matrix(n: int) -> np.ndarray:
    """S ((n + 2) x n): the coefficients c = S y of the 1-D interpolant of n values y."""
    A = np.zeros((n + 2, n + 2))
    for k in range(n):
        A[k, k:k + 3] = (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)
    A[n, 0:5] = (-1.0, 4.0, -6.0, 4.0, -1.0)       # not-a-knot at node 1
    A[n + 1, n - 3:n + 2] = (-1.0, 4.0, -6.0, 4.0, -1.0)  # and at node n - 2
    return np.linalg.inv(A)[:, :n]


def coefficients(heights: np.ndarray) -> np.ndarray:
    """The B-spline coefficients C ((n_u + 2) x (n_v + 2)) of a grid of heights (n_u x n_v)."""
    h = np.asarray(heights, dtype=float)
    return _solve_matrix(h.shape[0]) @ h @ _solve_matrix(h.shape[1]).T


def fitted_nodes(heights: np.ndarray, nodes: tuple[int, int]) -> np.ndarray:
    """Least-squares node heights on a coarser grid of the same rectangle.

    The values g (nodes) whose interpolant h_g best fits the samples in least squares,
    Σ_kl (h_g(u_k, v_l) - h_kl)², with the samples on their own uniform grid spanning the
    same rectangle. The tensor-product problem separates: g = A_u⁺ H A_v⁺ᵀ with
    A = B S, B the basis at the samples and S of :func:`_solve_matrix`.
    """
    h = np.asarray(heights, dtype=float)
    mats = []
    for n_samples, n in zip(h.shape, nodes, strict=True):
        x = np.linspace(0.0, n - 1.0, n_samples)
        B = np.zeros((n_samples, n + 2))
        for k, xk in enumerate(x):
            i, s = cell(xk, n)
            B[k, i:i + 4] = basis(s)[0]
        mats.append(np.linalg.pinv(B @ _solve_matrix(n)))
    return mats[0] @ h @ mats[1].T


def basis(s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(B_a(s), B_a'(s), B_a''(s)) for a = 0..3, the uniform cubic basis and its derivatives."""
    r = 1.0 - s
    b = np.array([r**3, 3 * s**3 - 6 * s**2 + 4, -3 * s**3 + 3 * s**2 + 3 * s + 1, s**3]) / 6
    d = np.array([-0.5 * r**2, 1.5 * s**2 - 2 * s, -1.5 * s**2 + s + 0.5, 0.5 * s**2])
    dd = np.array([r, 3 * s - 2, 1 - 3 * s, s])
    return b, d, dd


def cell(x: float, n: int) -> tuple[int, float]:
    """The cell i (0..n - 2) of a grid coordinate x = u/Δu and the local s = x - i."""
    i = min(max(int(np.floor(x)), 0), n - 2)
    return i, x - i


def evaluate(C: np.ndarray, inv_du: float, inv_dv: float, u: float, v: float
             ) -> tuple[float, np.ndarray, np.ndarray]:
    """h, ∇h = [h_u, h_v] and ∇²h (2 x 2) at (u, v) [m] of the grid origin's frame.

    Args:
        C: Coefficients (:func:`coefficients`).
        inv_du: 1/Δu [1/m].
        inv_dv: 1/Δv [1/m].
        u: First grid coordinate [m].
        v: Second grid coordinate [m].
    """
    nu, nv = C.shape[0] - 2, C.shape[1] - 2
    i, s = cell(u * inv_du, nu)
    j, t = cell(v * inv_dv, nv)
    bu, du, ddu = basis(s)
    bv, dv, ddv = basis(t)
    P = C[i:i + 4, j:j + 4]
    h = bu @ P @ bv
    grad = np.array([(du @ P @ bv) * inv_du, (bu @ P @ dv) * inv_dv])
    huv = (du @ P @ dv) * inv_du * inv_dv
    hess = np.array([[(ddu @ P @ bv) * inv_du**2, huv], [huv, (bu @ P @ ddv) * inv_dv**2]])
    return float(h), grad, hess
