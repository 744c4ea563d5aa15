"""meshcat geometry for the contact scene: surfaces, force arrows, traced path, clock text.

Pure functions: each returns meshcat objects and placements and sends nothing.

- Planes are drawn as finite slabs around the contact region: the slab's face on the
  robot's side is the plane and it extends ``thickness`` into the material (along +n).
- Spheres and cylinders are meshcat spheres and cylinders; a cylinder is cut to the
  region's extent along its axis plus a margin. With ``side="inside"`` (a bowl or a pipe)
  only the back faces are drawn, so the robot inside stays visible.
- An arrow is a unit cylinder (shaft) and a unit cone (head) placed and scaled by
  :func:`arrow_poses`; three.js cylinders run along their local y axis.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput, VscForceError
from ..model.surfaces import Cylinder, Ellipsoid, Plane, Sphere, Surface

_Y = np.array([0.0, 1.0, 0.0])
_FRONT_SIDE, _BACK_SIDE, _DOUBLE_SIDE = 0, 1, 2  # three.js material sides

SLAB_THICKNESS = 0.02
"""Thickness of a true plane's slab [m]."""

MIN_HALF_SIZE = 0.15
"""Smallest half-size of a plane slab or half-length of a cylinder [m]."""


@dataclass(frozen=True)
class Pose:
    """Placement of a meshcat node as three.js stores it.

    Attributes:
        position: Translation (3) [m].
        quaternion: Rotation as (x, y, z, w) (meshcat's order).
        scale: Per-axis scale (3) [-].
    """

    position: np.ndarray
    quaternion: np.ndarray
    scale: np.ndarray

    def matrix(self) -> np.ndarray:
        """Homogeneous 4 x 4 transform T = [R diag(scale), position]."""
        x, y, z, w = self.quaternion
        T = np.eye(4)
        T[:3, :3] = pin.Quaternion(w, x, y, z).matrix() @ np.diag(self.scale)
        T[:3, 3] = self.position
        return T


def quaternion_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) of the smallest rotation taking direction a to direction b."""
    return np.array(pin.Quaternion.FromTwoVectors(np.asarray(a, float),
                                                  np.asarray(b, float)).coeffs())


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrix of the smallest rotation taking direction a to direction b."""
    return pin.Quaternion.FromTwoVectors(np.asarray(a, float), np.asarray(b, float)).matrix()


def material(color: int, opacity: float = 1.0, side: int = _DOUBLE_SIDE,
             basic: bool = False) -> mg.Material:
    """A Phong (or unlit) material; translucent ones do not write depth."""
    kind = mg.MeshBasicMaterial if basic else mg.MeshPhongMaterial
    extra = {"depthWrite": False} if opacity < 1.0 else {}
    return kind(color=color, opacity=opacity, side=side, **extra)


# ---------------------------------------------------------------------- surfaces
def surface_shape(surface: Surface, region: np.ndarray, up: np.ndarray, *,
                  color: int, opacity: float = 1.0,
                  thickness: float = SLAB_THICKNESS) -> tuple[mg.Mesh, np.ndarray]:
    """The meshcat object of a surface and its world transform.

    Args:
        surface: A plane, sphere or cylinder.
        region: Points of the contact region (K x 3) [m]; they size slabs and cylinders.
        up: World direction drawn upwards (3); planes' slabs are aligned with it.
        color: RGB colour as an integer (0xRRGGBB).
        opacity: 1 for a solid surface, less for a translucent one.
        thickness: Slab thickness for planes [m].

    Returns:
        (object, 4 x 4 transform).

    Raises:
        InvalidInput: Not a plane, sphere, cylinder or ellipsoid.
    """
    region = np.atleast_2d(np.asarray(region, dtype=float))
    if isinstance(surface, Plane):
        geometry, T = plane_slab(surface, region, up, thickness)
        side = _DOUBLE_SIDE
    elif isinstance(surface, Sphere):
        geometry, T = mg.Sphere(surface.radius), _translation(surface.center)
        side = _BACK_SIDE if surface.side == "inside" else _FRONT_SIDE
    elif isinstance(surface, Cylinder):
        geometry, T = cylinder_piece(surface, region)
        side = _BACK_SIDE if surface.side == "inside" else _FRONT_SIDE
    elif isinstance(surface, Ellipsoid):
        geometry, T = mg.Ellipsoid(surface.semi_axes), _translation(surface.center)
        T[:3, :3] = surface.rotation
        side = _BACK_SIDE if surface.side == "inside" else _FRONT_SIDE
    elif surface.kind in ("heightfield", "implicit"):
        geometry, T, side = freeform_patch(surface, region), np.eye(4), _DOUBLE_SIDE
    else:
        raise InvalidInput(f"cannot draw surface {surface!r}: the viewer draws planes, "
                           "spheres, cylinders, ellipsoids, heightfields and implicit "
                           "surfaces")
    return mg.Mesh(geometry, material(color, opacity, side)), T


PATCH_NODES = 61
"""Nodes a side of an implicit surface's drawn patch."""


def _grid_faces(nu: int, nv: int) -> np.ndarray:
    """Two triangles per cell of an nu x nv grid of vertices (row-major)."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    b, c, d = a + nv, a + 1, a + nv + 1
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([c, b, d])])


def freeform_patch(surface: Surface, region: np.ndarray) -> mg.TriangularMeshGeometry:
    """A triangle mesh of a heightfield or of an implicit surface.

    A heightfield is drawn over its whole grid, at its nodes; an implicit surface as a
    patch over the region plus a margin of max(5 cm, 30 %), its heights found along the
    normal at the region's centre (``model.freeform.scan.sample_height``).
    """
    if surface.kind == "heightfield":
        nu, nv = surface.heights.shape
        us = np.arange(nu) * surface.spacing[0]
        vs = np.arange(nv) * surface.spacing[1]
        points = np.array([surface.point(u, v) for u in us for v in vs])
        return mg.TriangularMeshGeometry(points, _grid_faces(nu, nv))
    from ..model.freeform.heightfield import grid_frame
    from ..model.freeform.scan import sample_height

    centre = surface.closest_point(region.mean(axis=0))
    R = grid_frame(-surface.gradient(centre), None, surface.kind)
    coords = (region - centre) @ R[:, :2]
    half = np.maximum(np.abs(coords).max(axis=0) * 1.3, 0.05)
    us, vs = (np.linspace(-half[k], half[k], PATCH_NODES) for k in range(2))
    points = []
    for u in us:
        w = 0.0
        for v in vs:
            base = centre + R[:, 0] * u + R[:, 1] * v
            with contextlib.suppress(VscForceError):  # where the line misses the surface,
                w = sample_height(surface, base, R[:, 2], w)  # the neighbour's height
            points.append(base + w * R[:, 2])
    return mg.TriangularMeshGeometry(np.array(points), _grid_faces(PATCH_NODES, PATCH_NODES))


def plane_slab(plane: Plane, region: np.ndarray, up: np.ndarray,
               thickness: float = SLAB_THICKNESS) -> tuple[mg.Box, np.ndarray]:
    """A box whose robot-side face lies on the plane, around the region's projection.

    The box axes are (u, v, n̂): v is ``up`` projected on the plane (or any in-plane
    direction when the plane is horizontal), u = v x n̂. Its in-plane size is the
    region's extent plus a margin of max(0.1 m, 30 % of the extent) on each side, at
    least 2 ``MIN_HALF_SIZE``.
    """
    n = plane.normal / np.linalg.norm(plane.normal)
    v = np.asarray(up, dtype=float) - (np.asarray(up, dtype=float) @ n) * n
    if np.linalg.norm(v) < 1e-6:
        v = np.cross(n, [1.0, 0.0, 0.0])
        if np.linalg.norm(v) < 1e-6:
            v = np.cross(n, [0.0, 1.0, 0.0])
    v = v / np.linalg.norm(v)
    u = np.cross(v, n)
    on_plane = region - np.outer((region - plane.point) @ n, n)
    base = on_plane.mean(axis=0)
    coords = (on_plane - base) @ np.column_stack([u, v])
    low, high = coords.min(axis=0), coords.max(axis=0)
    span = high - low
    half = np.maximum(0.5 * span + np.maximum(0.1, 0.3 * span), MIN_HALF_SIZE)
    mid = 0.5 * (low + high)
    center_on_plane = base + mid[0] * u + mid[1] * v
    T = np.eye(4)
    T[:3, :3] = np.column_stack([u, v, n])
    T[:3, 3] = center_on_plane + 0.5 * thickness * n
    return mg.Box([2 * half[0], 2 * half[1], thickness]), T


def cylinder_piece(cylinder: Cylinder, region: np.ndarray) -> tuple[mg.Cylinder, np.ndarray]:
    """A finite piece of an infinite cylinder covering the region along the axis."""
    a = cylinder.axis
    s = (region - cylinder.point) @ a
    span = float(s.max() - s.min())
    half = max(0.5 * span + max(0.1, 0.3 * span), MIN_HALF_SIZE)
    center = cylinder.point + 0.5 * float(s.max() + s.min()) * a
    T = np.eye(4)
    T[:3, :3] = rotation_between(_Y, a)
    T[:3, 3] = center
    geometry = mg.Cylinder(2 * half, cylinder.radius)
    geometry.radialSegments = 64
    return geometry, T


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


# ---------------------------------------------------------------------- arrows
class OverlayMesh(mg.Mesh):
    """A mesh drawn after, and on top of, the rest of the scene.

    Args:
        geometry: Its geometry.
        material: Its material (give it ``depthTest=False``).
        order: three.js ``renderOrder``; higher is drawn later, over lower ones.
    """

    def __init__(self, geometry, material, order: int = 10):
        super().__init__(geometry, material)
        self.order = order

    def lower(self):
        """Lowered object with its render order."""
        data = super().lower()
        data["object"]["renderOrder"] = self.order
        return data


def arrow_objects(color: int, opacity: float = 1.0,
                  order: int = 10) -> tuple[mg.Mesh, mg.Mesh]:
    """Unit shaft (cylinder of height 1, radius 1) and unit head (cone of height 1).

    Arrows are drawn on top of everything (no depth test), so that the robot or a solid
    surface never hides them; ``order`` sets which arrow is drawn over which.
    """
    def overlay_material():
        return mg.MeshPhongMaterial(color=color, opacity=opacity, transparent=True,
                                    depthTest=False, depthWrite=False)

    shaft = mg.Cylinder(1.0, 1.0)
    head = mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=1.0)
    return (OverlayMesh(shaft, overlay_material(), order),
            OverlayMesh(head, overlay_material(), order))


def arrow_poses(tip: np.ndarray, vector: np.ndarray, *, radius: float,
                head_length: float) -> tuple[Pose, Pose] | None:
    """Poses of the unit shaft and head of an arrow that ends at ``tip``.

    Args:
        tip: Where the arrow's point is (3) [m].
        vector: The arrow, tail to tip (3) [m]; its length is the arrow's length.
        radius: Shaft radius [m]; the head's radius is 2.5 times it.
        head_length: Head length [m], shortened to 40 % of short arrows.

    Returns:
        (shaft pose, head pose), or None when the arrow is shorter than 0.1 mm or not
        finite (nothing to draw).
    """
    vector = np.asarray(vector, dtype=float)
    length = float(np.linalg.norm(vector))
    if not np.isfinite(length) or length < 1e-4:
        return None
    u = vector / length
    head = min(head_length, 0.4 * length)
    shaft = length - head
    tail = np.asarray(tip, dtype=float) - vector
    quaternion = quaternion_between(_Y, u)
    shaft_pose = Pose(tail + 0.5 * shaft * u, quaternion, np.array([radius, shaft, radius]))
    head_pose = Pose(tail + (shaft + 0.5 * head) * u, quaternion,
                     np.array([2.5 * radius, head, 2.5 * radius]))
    return shaft_pose, head_pose


# ---------------------------------------------------------------------- path and text
def tube_object(points: np.ndarray, radius: float, color: int,
                sides: int = 6) -> mg.Mesh | None:
    """A tube of the given radius along a polyline (K x 3) [m], or None if it has no length.

    WebGL draws lines one pixel wide whatever their width, so the traced path is a thin
    tube instead. Cross-sections are carried along the path without twisting (each one is
    the previous one projected on the new normal plane); the ends are open.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) >= 2:
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
        pts = pts[keep]
    if len(pts) < 2:
        return None
    segments = np.diff(pts, axis=0)
    segments /= np.linalg.norm(segments, axis=1, keepdims=True)
    tangents = np.vstack([segments[:1], segments[:-1] + segments[1:], segments[-1:]])
    norms = np.linalg.norm(tangents, axis=1, keepdims=True)
    tangents = np.where(norms > 1e-9, tangents / np.maximum(norms, 1e-12),
                        np.vstack([segments, segments[-1:]]))
    helper = np.eye(3)[int(np.argmin(np.abs(tangents[0])))]
    normal = np.cross(tangents[0], helper)
    normal /= np.linalg.norm(normal)
    angles = 2 * np.pi * np.arange(sides) / sides
    rings = []
    for tangent in tangents:
        normal = normal - (normal @ tangent) * tangent
        normal /= np.linalg.norm(normal)
        binormal = np.cross(tangent, normal)
        rings.append(radius * (np.outer(np.cos(angles), normal)
                               + np.outer(np.sin(angles), binormal)))
    vertices = (np.asarray(rings) + pts[:, None, :]).reshape(-1, 3)
    faces = []
    for k in range(len(pts) - 1):
        a, b = k * sides, (k + 1) * sides
        for j in range(sides):
            j1 = (j + 1) % sides
            faces.append([a + j, a + j1, b + j])
            faces.append([a + j1, b + j1, b + j])
    return mg.Mesh(mg.TriangularMeshGeometry(vertices, np.asarray(faces)),
                   material(color))


class TextTexture(mg.Texture):
    """meshcat's ``_text`` texture: text drawn on a 256 x 256 canvas by the viewer."""

    def __init__(self, text: str, font_size: int = 48, font_face: str = "sans-serif"):
        super().__init__()
        self.text, self.font_size, self.font_face = text, font_size, font_face

    def lower(self, object_data):
        """Lowered texture for the viewer."""
        return {"uuid": self.uuid, "type": "_text", "text": self.text,
                "font_size": self.font_size, "font_face": self.font_face}


class SpriteMaterial(mg.GenericMaterial):
    """three.js SpriteMaterial (always faces the camera)."""

    _type = "SpriteMaterial"


class Sprite(mg.Object):
    """three.js Sprite: a camera-facing square of side 1 (scaled by its transform)."""

    _type = "Sprite"


def text_sprite(text: str, font_size: int = 48) -> Sprite:
    """A camera-facing text label drawn on top of everything (depth test off)."""
    texture = TextTexture(text, font_size)
    sprite_material = SpriteMaterial(map=texture, transparent=True, depthTest=False)
    return Sprite(mg.Box([1e-3, 1e-3, 1e-3]), sprite_material)


def points_box(points: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
    """Centre of the bounding box of points and the radius of its circumscribed sphere [m]."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    low, high = pts.min(axis=0), pts.max(axis=0)
    return 0.5 * (low + high), 0.5 * float(np.linalg.norm(high - low))
