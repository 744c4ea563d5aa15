"""Freeform surfaces: heightfields, scans of a true part, meshes and implicit expressions.

Each kind is a :class:`~vsc_force.model.surfaces.Surface` with φ, ∇φ and ∇²φ and a
compiled record, usable as the plant's true surface and as the controller's estimate;
importing this package registers their scenario tables with
:func:`~vsc_force.model.surfaces.surface_from_spec`.
"""

from __future__ import annotations

from ..surfaces import register_kind
from . import heightfield, implicit, mesh, scan
from .heightfield import HeightField
from .implicit import Implicit
from .scan import scan as scan_surface

register_kind("heightfield", HeightField, heightfield.KEYS, heightfield.REQUIRED)
register_kind("scan", scan_surface, scan.KEYS, scan.REQUIRED)
register_kind("implicit", implicit.implicit, implicit.KEYS, implicit.REQUIRED)
register_kind("mesh", mesh.mesh_surface, mesh.KEYS, mesh.REQUIRED)

__all__ = ["HeightField", "Implicit", "scan_surface"]
