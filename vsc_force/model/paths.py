"""Coverage paths on a surface: raster (boustrophedon) and spiral trajectories of two Ψ axes.

Both move two components (``axes``, default the tangential positions x_t, y_t of the arm
default Ψ, docs/arms.md) over a rectangle or a disc of the surface's parameter plane and
hold the others at ``center``. They are piecewise polynomials in time (scipy's ``PPoly``
layout: coefficients c[k, i, :] of (t - x_i)^(K-1-k)), C² everywhere, compiled as
``layout.TRAJ_PPOLY``:

- ``raster``: lines of length W along the first axis, ``spacing`` apart along the second,
  covering W x H; every straight segment runs rest to rest, at the constant ``speed``
  between two blends of ``blend`` seconds whose velocity follows the minimum-jerk step
  h(τ) = 10τ³ - 15τ⁴ + 6τ⁵ (so the acceleration is continuous and zero at the turns);
  a segment shorter than speed x blend is one minimum-jerk move.
- ``spiral``: the Archimedean spiral ρ = spacing θ/2π from the centre out to ``radius``,
  at the arc speed ``speed`` after a minimum-jerk start over ``blend`` seconds, sampled
  every ``blend``/20 s and interpolated by a C² cubic spline.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ..exceptions import InvalidInput
from ..kernels import layout
from ..validation import integer, real, vector
from .trajectories import _BROADCAST, TRAJECTORY_KINDS, Trajectory, _vec_or_number


def _ramp(v: float, tb: float) -> np.ndarray:
    """Coefficients (degree 0..6) of s(t) = v T_b H(t/T_b), H(τ) = 2.5τ⁴ - 3τ⁵ + τ⁶."""
    return np.array([0, 0, 0, 0, 2.5 * v / tb**3, -3 * v / tb**4, v / tb**5])


def segment_pieces(d: float, v: float, tb: float) -> list[tuple[float, np.ndarray]]:
    """(duration [s], coefficients of s(t) by degree 0..6) of a rest-to-rest move of d [m]."""
    if d >= v * tb:
        up = _ramp(v, tb)
        cruise_len = d - v * tb
        s1 = 0.5 * v * tb + cruise_len
        down = -up
        down[0], down[1] = s1, v
        pieces = [(tb, up)]
        if cruise_len > 1e-12:
            pieces.append((cruise_len / v, np.array([0.5 * v * tb, v, 0, 0, 0, 0, 0])))
        return [*pieces, (tb, down)]
    T = max(1.875 * d / v, tb)
    return [(T, np.array([0, 0, 0, 10 * d / T**3, -15 * d / T**4, 6 * d / T**5, 0]))]


class PiecewisePath(Trajectory):
    """A C² piecewise polynomial in time of ``dim`` components, held outside its range.

    Attributes:
        breaks: x_0 < ... < x_K [s].
        coefficients: c (order x K x dim), c[k, i] of (t - x_i)^(order-1-k).
    """

    def __init__(self, breaks: np.ndarray, coefficients: np.ndarray):
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)
        self.dim = self.coefficients.shape[2]

    @property
    def duration(self) -> float:
        """x_K - x_0 [s]."""
        return float(self.breaks[-1] - self.breaks[0])

    def __call__(self, t):
        """Value and derivatives (Horner)."""
        x = self.breaks
        outside = t <= x[0] or t >= x[-1]
        tc = min(max(t, x[0]), x[-1])
        i = int(min(max(np.searchsorted(x, tc, side="right") - 1, 0), len(x) - 2))
        s = tc - x[i]
        c = self.coefficients[:, i, :]
        val, d1, d2 = np.zeros(self.dim), np.zeros(self.dim), np.zeros(self.dim)
        for k in range(c.shape[0]):  # Horner on p, p', p''
            d2 = d2 * s + 2 * d1
            d1 = d1 * s + val
            val = val * s + c[k]
        if outside:
            return val, np.zeros(self.dim), np.zeros(self.dim)
        return val, d1, d2

    def kernel_record(self):
        """[shift, breaks, c row-major]; ints: the number of breaks and the order."""
        return self._record(layout.TRAJ_PPOLY, [*self.breaks, *self.coefficients.ravel()],
                            (len(self.breaks), self.coefficients.shape[0]))


def _placed(dim, center, axes, name) -> tuple[np.ndarray, tuple[int, int]]:
    base = _vec_or_number(center, f"{name} center", dim)
    ax = tuple(integer(a, f"{name} axes", minimum=0, maximum=base.size - 1) for a in axes)
    if len(ax) != 2 or ax[0] == ax[1]:
        raise InvalidInput(f"{name} axes must be two different component indices, got "
                           f"{list(axes)}")
    return base, ax


def _assemble(points: np.ndarray, base, ax, v, tb, t0) -> tuple[np.ndarray, np.ndarray]:
    breaks, coefs = [t0], []
    for a, b in itertools.pairwise(points):
        d = float(np.linalg.norm(b - a))
        if d < 1e-12:
            continue
        u = (b - a) / d
        for T, cs in segment_pieces(d, v, tb):
            c = np.zeros((7, base.size))
            c[6] = base  # degree 0 (highest-first storage: row 6 is degree 0)
            c[6, ax[0]], c[6, ax[1]] = a[0], a[1]
            for k in range(7):
                c[6 - k, ax[0]] += u[0] * cs[k]
                c[6 - k, ax[1]] += u[1] * cs[k]
            coefs.append(c)
            breaks.append(breaks[-1] + T)
    return np.array(breaks), np.stack(coefs, axis=1)


class Raster(PiecewisePath):
    """A boustrophedon over W x H of two components (see the module docstring).

    Args:
        size: (W, H) [m]: line length along the first axis, extent along the second.
        spacing: Distance between lines [m] (the last line is at H).
        speed: Speed along the lines [m/s].
        blend: Duration of each minimum-jerk speed blend [s].
        center: Value of every component at the start (a number is repeated).
        axes: The two moved components.
        t0: Start time [s].
        dim: Number of components.
    """

    def __init__(self, size: Sequence[float], spacing: float, speed: float, blend: float = 0.5,
                 center=0.0, axes: Sequence[int] = (0, 1), t0: float = 0.0,
                 dim: int | None = None):
        W, H = vector(size, "raster size [m]", 2, positive=True)
        sp = real(spacing, "raster spacing [m]", positive=True)
        v = real(speed, "raster speed [m/s]", positive=True)
        tb = real(blend, "raster blend [s]", positive=True)
        t0 = real(t0, "raster t0 [s]")
        base, ax = _placed(dim, center, axes, "raster")
        n_lines = int(np.floor(H / sp + 1e-9)) + 1
        ys = [min(k * sp, H) for k in range(n_lines)]
        if H - ys[-1] > 1e-9:
            ys.append(H)
        pts = []
        for k, y in enumerate(ys):
            xs = (0.0, W) if k % 2 == 0 else (W, 0.0)
            pts += [(xs[0], y), (xs[1], y)]
        pts = np.array(pts) + base[list(ax)]
        self.size, self.spacing, self.speed, self.blend = (W, H), sp, v, tb
        super().__init__(*_assemble(pts, base, ax, v, tb, t0))

    def kernel_record(self):
        """The piecewise polynomial's record (``layout.TRAJ_PPOLY``)."""
        return super().kernel_record()


class Spiral(PiecewisePath):
    """An Archimedean spiral ρ = spacing θ/2π of two components (module docstring).

    Args:
        radius: Outer radius [m].
        spacing: Distance between turns [m].
        speed: Arc speed [m/s].
        blend: Duration of the start's minimum-jerk speed ramp [s].
        center: Value of every component at the start (the spiral's centre).
        axes: The two moved components.
        t0: Start time [s].
        dim: Number of components.
    """

    def __init__(self, radius: float, spacing: float, speed: float, blend: float = 0.5,
                 center=0.0, axes: Sequence[int] = (0, 1), t0: float = 0.0,
                 dim: int | None = None):
        from scipy.interpolate import CubicSpline

        R = real(radius, "spiral radius [m]", positive=True)
        sp = real(spacing, "spiral spacing [m]", positive=True)
        v = real(speed, "spiral speed [m/s]", positive=True)
        tb = real(blend, "spiral blend [s]", positive=True)
        t0 = real(t0, "spiral t0 [s]")
        base, ax = _placed(dim, center, axes, "spiral")
        b = sp / (2 * np.pi)
        theta = np.linspace(0.0, R / b, 20000)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(b, b * 0.5 * (theta[1:] + theta[:-1]))
                                               * np.diff(theta))])
        L = float(arc[-1])
        # arc length s(t): a ramp of T_b (distance v T_b/2), then constant speed v
        T = tb + (L - 0.5 * v * tb) / v
        t = np.linspace(0.0, T, max(int(np.ceil(T / (tb / 20))), 8) + 1)
        tau = np.clip(t / tb, 0.0, 1.0)
        s = np.where(t < tb, v * tb * (2.5 * tau**4 - 3 * tau**5 + tau**6),
                     0.5 * v * tb + v * (t - tb))
        th = np.interp(np.minimum(s, L), arc, theta)
        xy = np.column_stack([b * th * np.cos(th), b * th * np.sin(th)])
        values = np.tile(base, (t.size, 1))
        values[:, ax[0]] += xy[:, 0]
        values[:, ax[1]] += xy[:, 1]
        spline = CubicSpline(t + t0, values, axis=0, bc_type="clamped")
        c = np.zeros((7, t.size - 1, base.size))
        c[3:] = spline.c  # a cubic in the order-7 layout
        self.radius, self.spacing, self.speed, self.blend = R, sp, v, tb
        super().__init__(spline.x, c)

    def kernel_record(self):
        """The piecewise polynomial's record (``layout.TRAJ_PPOLY``)."""
        return super().kernel_record()


PATH_KINDS = {
    "raster": (Raster, ("size", "spacing", "speed", "blend", "center", "axes", "t0"),
               ("size", "spacing", "speed")),
    "spiral": (Spiral, ("radius", "spacing", "speed", "blend", "center", "axes", "t0"),
               ("radius", "spacing", "speed")),
}
"""The coverage trajectories' scenario kinds: (class, keys, required keys)."""

TRAJECTORY_KINDS.update(PATH_KINDS)  # registered on import (vsc_force.model imports this)
_BROADCAST.extend(PATH_KINDS)
