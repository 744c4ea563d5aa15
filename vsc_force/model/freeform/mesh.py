"""A surface read from a mesh file (STL, OBJ, PLY), as a heightfield over a direction.

The mesh is read with trimesh and cast on a grid of lines along the height axis a: at
every node (u, v) of a rectangle of the plane ⟂ a (the mesh's footprint, or ``region``),
the line must cross exactly one face that faces +a (n·a > 0): its crossing is the height
h(u, v). A node whose line crosses none (outside the mesh) or several (an overhang, a fold:
the mesh is not a height function over a) is refused with its position. The heights are
then the C² heightfield of :class:`~.heightfield.HeightField` (the facets are smoothed by
the spline; the heights at the nodes are the mesh's). Material on the -a side.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ...exceptions import InvalidSurface
from ...validation import real, vector
from .heightfield import HeightField, grid_frame

MESH_FILES = (".stl", ".obj", ".ply")
KEYS = ("path", "resolution", "axis", "u_axis", "region", "scale")
REQUIRED = ("path", "resolution")


def _load(path):
    try:
        import trimesh
    except ImportError:  # pragma: no cover - the freeform extra
        raise InvalidSurface("mesh surfaces need trimesh: pip install 'vsc-force[freeform]'"
                             ) from None
    path = Path(path)
    if path.suffix.lower() not in MESH_FILES:
        raise InvalidSurface(f"mesh: path must be one of {list(MESH_FILES)}, got "
                             f"{str(path)!r}")
    if not path.is_file():
        raise InvalidSurface(f"mesh: path: no file {str(path)!r}")
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises many kinds for a bad file
        raise InvalidSurface(f"mesh: cannot read {str(path)!r} ({err})") from None
    if len(mesh.faces) == 0:
        raise InvalidSurface(f"mesh: {str(path)!r} has no faces")
    return mesh


def mesh_surface(path: str | Path, resolution: float, axis: Sequence[float] = (0.0, 0.0, 1.0),
                 u_axis: Sequence[float] | None = None, region: Sequence[float] | None = None,
                 scale: float = 1.0) -> HeightField:
    """The heightfield of a mesh file over the axis (module docstring).

    Args:
        path: The mesh file (``.stl``, ``.obj``, ``.ply``), in metres times ``scale``.
        resolution: Grid spacing [m].
        axis: The height axis a (world).
        u_axis: The grid's first axis (as :func:`~.heightfield.grid_frame`).
        region: [u_0, v_0, u_1, v_1] [m], coordinates along (e_u, e_v) from the world
            origin (default the footprint, shrunk by 1e-6 of its size).
        scale: Factor applied to the file's coordinates (1e-3 for a file in millimetres).

    Raises:
        InvalidSurface: An unreadable file, a bad parameter, or a node where the mesh is
            not a height function over the axis (named with its world position).
    """
    mesh = _load(path)
    res = real(resolution, "mesh: resolution [m]", positive=True, error=InvalidSurface)
    k = real(scale, "mesh: scale", positive=True, error=InvalidSurface)
    R = grid_frame(axis, u_axis, "mesh")
    V = np.asarray(mesh.vertices, dtype=float) * k
    local = V @ R
    if region is None:
        lo, hi = local[:, :2].min(axis=0), local[:, :2].max(axis=0)
        pad = 1e-6 * (hi - lo)
        lo, hi = lo + pad, hi - pad
    else:
        box = vector(region, "mesh: region [m] (u_0, v_0, u_1, v_1)", 4, error=InvalidSurface)
        lo, hi = box[:2], box[2:]
    counts = np.floor((hi - lo) / res + 1e-9).astype(int) + 1
    if np.any(counts < 4):
        raise InvalidSurface(f"mesh: the rectangle {np.round(hi - lo, 6).tolist()} m at "
                             f"resolution {res} m has {counts.tolist()} nodes; at least 4 a "
                             "side are needed")
    faces = np.asarray(mesh.faces)
    tri = local[faces]  # (F, 3 vertices, 3 coordinates) in the grid frame
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    nz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # (n · a) times twice the projected area
    up = nz > 1e-15 * np.abs(nz).max()
    tri, e1, e2, nz = tri[up], e1[up], e2[up], nz[up]
    heights = np.empty(counts)
    for i in range(counts[0]):
        for j in range(counts[1]):
            u, v = lo + np.array([i, j]) * res
            du, dv = u - tri[:, 0, 0], v - tri[:, 0, 1]
            b1 = (du * e2[:, 1] - dv * e2[:, 0]) / nz  # barycentric coordinates in 2-D
            b2 = (e1[:, 0] * dv - e1[:, 1] * du) / nz
            tol = 1e-12
            hit = (b1 >= -tol) & (b2 >= -tol) & (b1 + b2 <= 1 + tol)
            w = tri[hit, 0, 2] + b1[hit] * e1[hit, 2] + b2[hit] * e2[hit, 2]
            if w.size and np.ptp(w) > 1e-9 * max(1.0, float(np.abs(w).max())):
                raise InvalidSurface(
                    f"mesh: {Path(path).name} is not a height function over the axis "
                    f"{np.round(R[:, 2], 6).tolist()}: the line through "
                    f"{np.round(R[:, :2] @ [u, v], 6).tolist()} crosses {w.size} faces "
                    f"facing the axis at heights {np.round(np.unique(w.round(9)), 6).tolist()} "
                    "m; give another axis or a region without the overhang")
            if not w.size:
                raise InvalidSurface(
                    f"mesh: {Path(path).name} does not cover the grid node at "
                    f"{np.round(R[:, :2] @ [u, v], 6).tolist()} (its line along the axis "
                    "crosses no face facing the axis); give a region inside the footprint")
            heights[i, j] = w[0]
    return HeightField(heights, R[:, :2] @ lo, res, axis=R[:, 2], u_axis=R[:, 0])
