"""The scan model: the heightfield a controller believes after scanning the true part.

``{kind = "scan", of = <true surface table>, resolution = Δ, noise_std = σ_n, offset = δ,
tilt = θ, seed = k}`` samples the true surface's height along the grid's axis every Δ
[m] over a rectangle, adds independent Gaussian noise N(0, σ_n²) [m] to every node and
the offset δ [m] along the axis, and fits the C² heightfield of
:class:`~.heightfield.HeightField` to the result: through every sample (``fit_spacing``
= Δ, the default) or, with a coarser ``fit_spacing``, the least-squares fit whose nodes
are that far apart (``bspline.fitted_nodes``), which averages the noise; the motion keys
(``tilt`` about ``tilt_axis`` through the grid's centre, ``shift``) add the scan's rigid
registration error. This is the estimate Φ̂ of Eq. (12): the same kind of object as the truth with
other numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ...exceptions import InvalidSurface
from ...validation import integer, real, vector
from ..surfaces import Surface, surface_from_spec
from . import bspline
from .heightfield import HeightField, grid_frame

KEYS = ("of", "resolution", "noise_std", "offset", "seed", "fit_spacing", "region", "origin",
        "size", "axis", "u_axis")
REQUIRED = ("of", "resolution")


def sample_height(surface: Surface, base: np.ndarray, axis: np.ndarray,
                  guess: float = 0.0) -> float:
    """The w [m] with φ(base + w a) = 0, by Newton steps along the axis a.

    Raises:
        InvalidSurface: The line does not meet the surface, or meets it where ∇φ ⟂ a
            (the surface is not a height function over the axis there).
    """
    w = guess
    for _ in range(60):
        p = base + w * axis
        phi = surface.value(p)
        if abs(phi) < 1e-12:
            return w
        slope = float(surface.gradient(p) @ axis)
        if abs(slope) < 1e-9:
            break
        w -= phi / slope
    raise InvalidSurface(
        f"scan: the line through {np.round(base, 6).tolist()} along the axis "
        f"{np.round(axis, 6).tolist()} does not cross the {surface.kind} surface "
        "transversally: the surface is not a height function over that axis there; give "
        "another axis, origin or size")


def scan(of: Mapping | Surface, resolution: float, noise_std: float = 0.0,
         offset: float = 0.0, seed: int = 0, fit_spacing: float | None = None,
         region: Sequence[float] | None = None,
         origin: Sequence[float] | None = None, size: Sequence[float] | None = None,
         axis: Sequence[float] | None = None, u_axis: Sequence[float] | None = None
         ) -> HeightField:
    """The scanned heightfield of a true surface.

    Args:
        of: The true surface (or its scenario table).
        resolution: Δ, the scan's grid spacing [m].
        noise_std: σ_n, the standard deviation of the height noise [m].
        offset: δ, added to every height along the axis [m].
        seed: Seed of the noise (``numpy.random.default_rng``).
        fit_spacing: Node spacing of the fitted heightfield [m] (≥ resolution; default the
            resolution: the interpolant of the samples).
        region: [u_0, v_0, u_1, v_1] [m] in a true heightfield's grid coordinates
            (default its whole grid).
        origin: The scan grid's corner [m] (3), for a true surface of another kind.
        size: The rectangle's sides (u, v) [m], for a true surface of another kind.
        axis: The scan's height axis (default the true heightfield's, else world z).
        u_axis: The grid's first axis (as :func:`~.heightfield.grid_frame`).

    Raises:
        InvalidSurface: A bad parameter (named), a rectangle with fewer than 4 nodes a side,
            or a true surface that is not a height function over the axis.
    """
    truth = of if isinstance(of, Surface) else surface_from_spec(of)
    res = real(resolution, "scan: resolution [m]", positive=True, error=InvalidSurface)
    sigma = real(noise_std, "scan: noise_std [m]", nonnegative=True, error=InvalidSurface)
    delta = real(offset, "scan: offset [m]", error=InvalidSurface)
    rng = np.random.default_rng(integer(seed, "scan: seed", minimum=0, error=InvalidSurface))
    if isinstance(truth, HeightField):
        R = truth.frame if axis is None else grid_frame(axis, u_axis, "scan")
        lo = np.zeros(2)
        hi = truth.extent
        if region is not None:
            box = vector(region, "scan: region [m] (u_0, v_0, u_1, v_1)", 4, error=InvalidSurface)
            lo, hi = box[:2], box[2:]
        corner = truth.origin + R[:, :2] @ lo
    else:
        if origin is None or size is None:
            raise InvalidSurface(f"scan: a {truth.kind} surface needs the keys 'origin' "
                                 "(the grid's corner [m]) and 'size' (its sides [m])")
        R = grid_frame((0.0, 0.0, 1.0) if axis is None else axis, u_axis, "scan")
        corner = vector(origin, "scan: origin [m]", 3, error=InvalidSurface)
        lo = np.zeros(2)
        hi = vector(size, "scan: size [m]", 2, positive=True, error=InvalidSurface)
    counts = np.floor((hi - lo) / res + 1e-9).astype(int) + 1
    if np.any(counts < 4):
        raise InvalidSurface(f"scan: the rectangle {(hi - lo).tolist()} m at resolution "
                             f"{res} m has {counts.tolist()} nodes; at least 4 a side are "
                             "needed")
    heights = np.empty(counts)
    for i in range(counts[0]):
        w = 0.0
        for j in range(counts[1]):
            base = corner + R[:, 0] * (i * res) + R[:, 1] * (j * res)
            if isinstance(truth, HeightField) and axis is None:
                u, v, w0 = truth.local(base)
                w = truth.height(u, v)[0] - w0
            else:
                w = sample_height(truth, base, R[:, 2], w)
            heights[i, j] = w
    heights += delta + sigma * rng.standard_normal(heights.shape)
    spacing = res
    if fit_spacing is not None:
        fit = real(fit_spacing, "scan: fit_spacing [m]", positive=True, error=InvalidSurface)
        if fit < res:
            raise InvalidSurface(f"scan: fit_spacing must be >= the resolution {res} m, got "
                                 f"{fit}")
        span = (counts - 1) * res
        nodes = np.maximum(np.round(span / fit).astype(int) + 1, 4)
        heights = bspline.fitted_nodes(heights, tuple(nodes))
        spacing = span / (nodes - 1)
    side = truth.side if isinstance(truth, HeightField) else (
        "below" if truth.gradient(corner + heights[0, 0] * R[:, 2]) @ R[:, 2] < 0 else "above")
    return HeightField(heights, corner, spacing, axis=R[:, 2], u_axis=R[:, 0], side=side)
