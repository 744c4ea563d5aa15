"""A surface given as a grid of heights over a plane: φ = σ (h(u, v) - w) (Eq. 2).

The grid stands on a frame (origin o, in-plane unit axes e_u, e_v and the height axis
a = e_u x e_v): a point p has grid coordinates (u, v, w) = Rᵀ (p - o) with R = [e_u e_v a],
and h is the C² bicubic B-spline of :mod:`.bspline` through the heights. With σ = +1
(``side = "below"``, the material under the heights, the default) φ > 0 inside the
material, as every surface of vsc-force (Section 4), and

    φ = σ (h(u, v) - w),  ∇φ = σ R [h_u, h_v, -1]ᵀ,  ∇²φ = σ R [[h_uu, h_uv, 0],
    [h_uv, h_vv, 0], [0, 0, 0]] Rᵀ,

so that Ḋ = (∇²φ ṗ)ᵀ of Eq. (3) is continuous along any path. ‖∇φ‖ = (1 + ‖∇h‖²)^½ ≥ 1:
φ is a height difference [m], not a distance.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...exceptions import InvalidSurface
from ...kernels import layout
from ...validation import shown, vector
from ..surfaces import Surface
from . import bspline

SIDES = ("below", "above")
HEIGHT_FILES = (".npy", ".csv")


def load_heights(value, key: str = "heightfield: heights") -> np.ndarray:
    """A grid of heights [m] from an array, a nested list, or a ``.npy`` / ``.csv`` file.

    Raises:
        InvalidSurface: An unreadable file, another suffix, not 2-D, fewer than
            ``bspline.MIN_NODES`` nodes along an axis, or a non-finite entry (its index).
    """
    source = ""
    if isinstance(value, str | Path):
        path = Path(value)
        source = f" (file {str(path)!r})"
        if path.suffix.lower() not in HEIGHT_FILES:
            raise InvalidSurface(f"{key}: a file of heights must be one of "
                                 f"{list(HEIGHT_FILES)}, got {str(path)!r}")
        if not path.is_file():
            raise InvalidSurface(f"{key}: no file {str(path)!r}")
        try:
            if path.suffix.lower() == ".npy":
                value = np.load(path, allow_pickle=False)
            else:
                with path.open(newline="") as fh:
                    value = [[float(x) for x in row] for row in csv.reader(fh) if row]
        except (ValueError, OSError) as err:
            raise InvalidSurface(f"{key}: cannot read {str(path)!r} ({err})") from None
    try:
        h = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidSurface(f"{key} must be a 2-D grid of numbers [m]{source}, got "
                             f"{shown(value)[:80]}") from None
    if h.ndim != 2 or min(h.shape) < bspline.MIN_NODES:
        raise InvalidSurface(f"{key} must be a 2-D grid with at least {bspline.MIN_NODES} "
                             f"nodes along each axis{source}, got shape {list(h.shape)}")
    bad = np.argwhere(~np.isfinite(h))
    if bad.size:
        i, j = bad[0].tolist()
        raise InvalidSurface(f"{key}: {len(bad)} entries are not finite{source}, the first "
                             f"at [{i}, {j}] = {h[i, j]}")
    return h


def grid_frame(axis, u_axis, kind: str = "heightfield") -> np.ndarray:
    """R = [e_u e_v a]: a = axis/‖axis‖, e_u = u_axis made orthogonal to a, e_v = a x e_u.

    The default ``u_axis`` is world x (world y when x is within 30° of the axis).

    Raises:
        InvalidSurface: A zero axis, or a u_axis along the axis.
    """
    a = vector(axis, f"{kind}: axis", 3, error=InvalidSurface)
    if np.linalg.norm(a) < 1e-12:
        raise InvalidSurface(f"{kind}: axis must be non-zero, got {a.tolist()}")
    a = a / np.linalg.norm(a)
    if u_axis is None:
        u_axis = (1.0, 0.0, 0.0) if abs(a[0]) < np.cos(np.radians(30.0)) else (0.0, 1.0, 0.0)
    e = vector(u_axis, f"{kind}: u_axis", 3, error=InvalidSurface)
    e = e - (e @ a) * a
    if np.linalg.norm(e) < 1e-9:
        raise InvalidSurface(f"{kind}: u_axis {shown(u_axis)} is along the axis "
                             f"{a.tolist()}; give a direction in the grid's plane")
    e = e / np.linalg.norm(e)
    return np.column_stack([e, np.cross(a, e), a])


@dataclass(frozen=True, eq=False)
class HeightField(Surface):
    """Heights h_ij [m] at o + i Δu e_u + j Δv e_v, interpolated by a C² bicubic spline.

    Attributes:
        heights: The grid (n_u x n_v) [m], along the height axis.
        origin: o, the grid's node [0, 0] at height 0 [m].
        spacing: (Δu, Δv) [m].
        frame: R = [e_u e_v a] (3 x 3).
        side: ``"below"`` (material on the -a side of the heights) or ``"above"``.
    """

    heights: np.ndarray
    origin: np.ndarray
    spacing: np.ndarray
    frame: np.ndarray
    side: str
    kind = "heightfield"

    def __init__(self, heights, origin: Sequence[float], spacing,
                 axis: Sequence[float] = (0.0, 0.0, 1.0),
                 u_axis: Sequence[float] | None = None, side: str = "below",
                 source: str | None = None):
        h = load_heights(heights)
        o = vector(origin, "heightfield: origin [m]", 3, error=InvalidSurface)
        if np.ndim(spacing) == 0:
            spacing = (spacing, spacing)
        d = vector(spacing, "heightfield: spacing [m]", 2, positive=True, error=InvalidSurface)
        if side not in SIDES:
            raise InvalidSurface(f"heightfield: side must be one of {list(SIDES)}, got "
                                 f"{side!r}")
        R = grid_frame(axis, u_axis)
        C = bspline.coefficients(h)
        if source is None and isinstance(heights, str | Path):
            source = str(heights)
        for name, value in (("heights", h), ("origin", o), ("spacing", d), ("frame", R),
                            ("side", side), ("_C", C), ("_source", source),
                            ("_sigma", 1.0 if side == "below" else -1.0)):
            object.__setattr__(self, name, value)

    @classmethod
    def from_function(cls, height, origin, spacing, shape, **keys) -> HeightField:
        """The grid of ``height(u, v)`` [m] sampled at the nodes (u, v) = (i Δu, j Δv)."""
        du, dv = (spacing, spacing) if np.ndim(spacing) == 0 else spacing
        u = np.arange(shape[0]) * du
        v = np.arange(shape[1]) * dv
        return cls(height(u[:, None], v[None, :]) * np.ones(shape), origin, spacing, **keys)

    # ------------------------------------------------------------ geometry
    @property
    def extent(self) -> np.ndarray:
        """(u_max, v_max) [m], the grid's size; the nodes span [0, u_max] x [0, v_max]."""
        return (np.array(self.heights.shape) - 1) * self.spacing

    def local(self, p) -> np.ndarray:
        """(u, v, w) = Rᵀ (p - o) [m]."""
        return self.frame.T @ (np.asarray(p, dtype=float) - self.origin)

    def height(self, u: float, v: float) -> tuple[float, np.ndarray, np.ndarray]:
        """h, ∇h (2) and ∇²h (2 x 2) at the grid coordinates (u, v) [m]."""
        return bspline.evaluate(self._C, 1.0 / self.spacing[0], 1.0 / self.spacing[1], u, v)

    def point(self, u: float, v: float) -> np.ndarray:
        """The surface point above (u, v): o + u e_u + v e_v + h(u, v) a [m]."""
        return self.origin + self.frame @ np.array([u, v, self.height(u, v)[0]])

    def value(self, p):
        """φ = σ (h(u, v) - w)."""
        u, v, w = self.local(p)
        return float(self._sigma * (self.height(u, v)[0] - w))

    def gradient(self, p):
        """∇φ = σ R [h_u, h_v, -1]."""
        u, v, _ = self.local(p)
        _, g, _ = self.height(u, v)
        return self._sigma * (self.frame @ np.array([g[0], g[1], -1.0]))

    def hessian(self, p):
        """∇²φ = σ R diag-block(∇²h, 0) Rᵀ."""
        u, v, _ = self.local(p)
        _, _, H = self.height(u, v)
        H3 = np.zeros((3, 3))
        H3[:2, :2] = H
        return self._sigma * (self.frame @ H3 @ self.frame.T)

    def terms(self, p, pdot):
        """(φ, ∇φ, ∇²φ ṗ) from one evaluation of the spline."""
        u, v, w = self.local(p)
        h, g, H = self.height(u, v)
        ld = self.frame.T @ np.asarray(pdot, dtype=float)
        hv = self.frame[:, :2] @ (H @ ld[:2])
        s = self._sigma
        return (float(s * (h - w)), s * (self.frame @ np.array([g[0], g[1], -1.0])), s * hv)

    def kernel_record(self):
        """[o, e_u, e_v, a, 1/Δu, 1/Δv, σ, (data offset)]; data [n_u, n_v, C row-major]."""
        R = self.frame
        return layout.KernelRecord(
            layout.SURF_HEIGHTFIELD,
            (*self.origin, *R[:, 0], *R[:, 1], *R[:, 2], 1.0 / self.spacing[0],
             1.0 / self.spacing[1], self._sigma),
            data=np.concatenate([[float(self.heights.shape[0]), float(self.heights.shape[1])],
                                 self._C.ravel()]))

    def spec(self):
        """Scenario table of the heightfield (the heights as a file path or a nested list)."""
        return {"kind": "heightfield",
                "heights": self._source if self._source else self.heights.tolist(),
                "origin": self.origin.tolist(), "spacing": self.spacing.tolist(),
                "axis": self.frame[:, 2].tolist(), "u_axis": self.frame[:, 0].tolist(),
                "side": self.side}

    @property
    def reference_point(self):
        """The surface point above the grid's centre (a tilt turns the grid about it)."""
        u, v = 0.5 * self.extent
        return self.point(u, v)

    def moved(self, rotation, translation):
        """The grid with origin c + R (o - c) + d and axes R e_u, R a."""
        c = self.reference_point
        origin = c + rotation @ (self.origin - c) + translation
        return HeightField(self.heights, origin, self.spacing, axis=rotation @ self.frame[:, 2],
                           u_axis=rotation @ self.frame[:, 0], side=self.side,
                           source=self._source)


KEYS = ("heights", "origin", "spacing", "axis", "u_axis", "side")
REQUIRED = ("heights", "origin", "spacing")
