"""The compiled trajectories of the controller step (numba, compiled on request).

The value and two derivatives of a packed trajectory record (``kernel_record()`` of each
kind in :mod:`vsc_force.model.trajectories`, the layout in :mod:`.layout`); the numpy
counterparts are those classes, and the tests hold the two together.
"""

from __future__ import annotations

import math

from .jit import LazyKernels
from .layout import (
    TRAJ_CIRCLE,
    TRAJ_CONSTANT,
    TRAJ_COSINE,
    TRAJ_EXTERNAL,
    TRAJ_MINJERK,
    TRAJ_PPOLY,
    TRAJ_TABLE,
)

kernel = LazyKernels(globals())


def ensure_compiled() -> None:
    """Turn the trajectory kernels into numba dispatchers (before the step that calls them)."""
    kernel.compile()


@kernel
def _smooth_step(tau):
    """h(τ) = 10τ³ - 15τ⁴ + 6τ⁵ and its first two derivatives in τ."""
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3)


@kernel
def trajectory(t, ipar, fpar, rec, o, x, dx, ddx):
    """Value and two derivatives of a packed trajectory.

    ipar[rec:] holds (kind, dim, i0, i1), fpar[o:] the shift (dim) and then the base's
    parameters (``Trajectory.kernel_record``).
    """
    kind = ipar[rec]
    dim = ipar[rec + 1]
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
        i, j = ipar[rec + 2], ipar[rec + 3]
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
        nb = ipar[rec + 2]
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
    elif kind == TRAJ_PPOLY:
        # A piecewise polynomial of order K (``model.paths.PiecewisePath``): breaks x_k,
        # c[k, i, :] of (t - x_i)^(K-1-k); held outside [x_0, x_nb-1] with zero rates.
        nb, order = ipar[rec + 2], ipar[rec + 3]
        lo, hi = fpar[b], fpar[b + nb - 1]
        outside = t <= lo or t >= hi
        tc = min(max(t, lo), hi)
        k = 0
        top = nb - 2
        while k < top:
            mid = (k + top + 1) // 2
            if fpar[b + mid] <= tc:
                k = mid
            else:
                top = mid - 1
        s = tc - fpar[b + k]
        c0 = b + nb
        for i in range(dim):
            val = d1 = d2 = 0.0
            for r in range(order):
                d2 = d2 * s + 2.0 * d1
                d1 = d1 * s + val
                val = val * s + fpar[c0 + (r * (nb - 1) + k) * dim + i]
            x[i] = val
            dx[i] = 0.0 if outside else d1
            ddx[i] = 0.0 if outside else d2
    for i in range(dim):
        x[i] += fpar[o + i]
