"""The geometry drawn for a robot, with fallbacks when mesh files are missing.

:func:`display_geometry` returns one ``pin.GeometryModel`` for the viewer:

1. the robot's visual geometry, when all of its mesh files exist;
2. otherwise the visual objects that can still be drawn, plus, for each joint that lost
   a visual mesh (every joint when there is no visual model), its collision objects whose
   files exist;
3. for each moving joint that lost a visual mesh and has no collision object to replace
   it, simple shapes: a sphere at the joint and a rod to each child joint (and to the
   contact frame).

A :class:`MissingMeshWarning` names the missing files and says what is drawn instead.
The robot's own geometry models are never modified (objects are copied).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from xml.etree import ElementTree

import coal
import numpy as np
import pinocchio as pin

from ..model.robot import Robot

MESH_SUFFIXES = (".dae", ".obj", ".stl", ".ply", ".off")
"""File suffixes treated as mesh files (a missing one means the object cannot be drawn)."""

SIMPLE_COLOR = np.array([0.62, 0.64, 0.68, 1.0])
"""RGBA of the fallback shapes (collision objects without a colour and the rods)."""

JOINT_RADIUS = 0.035
"""Radius of the fallback sphere at each joint [m]."""

ROD_RADIUS = 0.018
"""Radius of the fallback rods between joints [m]."""


class MissingMeshWarning(UserWarning):
    """Some mesh files of a robot were not found; other geometry is drawn instead."""


def mesh_file_missing(obj: pin.GeometryObject) -> bool:
    """Whether the object refers to a mesh file that does not exist."""
    path = obj.meshPath
    return bool(path) and Path(path).suffix.lower() in MESH_SUFFIXES \
        and not Path(path).is_file()


def display_geometry(robot: Robot, frame: str | None = None) -> pin.GeometryModel:
    """The geometry to draw for ``robot`` (see the module docstring for the fallbacks).

    Args:
        robot: The robot.
        frame: Contact frame; the fallback rods reach it too.

    Returns:
        A new geometry model whose objects are copies; object names are unique.

    Warns:
        MissingMeshWarning: Mesh files were missing; the message lists them.
    """
    visual = robot.visual_model
    collision = robot.collision_model
    out = pin.GeometryModel()
    missing: list[str] = []
    lost: set[int] = set()
    visual_objects = list(visual.geometryObjects) if visual is not None else []
    for obj in visual_objects:
        if mesh_file_missing(obj):
            missing.append(obj.meshPath)
            lost.add(obj.parentJoint)
        else:
            out.addGeometryObject(obj.copy())
    if not visual_objects:
        lost = set(range(robot.model.njoints))
        missing.extend(unresolved_urdf_meshes(robot.source))
    if not lost:
        return out

    replaced: set[int] = set()
    for obj in (collision.geometryObjects if collision is not None else []):
        if obj.parentJoint not in lost:
            continue
        if mesh_file_missing(obj):
            missing.append(obj.meshPath)
            continue
        copy = obj.copy()
        copy.name = _unique(out, f"{obj.name}_collision")
        if not np.any(copy.meshColor[:3]):
            copy.meshColor = SIMPLE_COLOR.copy()
        out.addGeometryObject(copy)
        replaced.add(obj.parentJoint)

    bare = sorted(j for j in lost if j >= 1 and j not in replaced)
    for joint in bare:
        _add_stick(out, robot, joint, frame)

    drawn = []
    if replaced:
        drawn.append("collision geometry for joints "
                     f"{[robot.model.names[j] for j in sorted(replaced)]}")
    if bare:
        drawn.append(f"simple shapes for joints {[robot.model.names[j] for j in bare]}")
    files = sorted(set(missing))
    what = f"mesh files not found: {files}" if files else "no visual geometry"
    instead = " and ".join(drawn) + " instead" if drawn else "no replacement for the fixed base"
    warnings.warn(f"robot {robot.name!r}: {what}; drawing {instead}", MissingMeshWarning,
                  stacklevel=3)
    return out


def unresolved_urdf_meshes(source: str) -> list[str]:
    """Mesh file names of a URDF that resolve to no existing file.

    Relative names are taken from the URDF's folder; ``package://pkg/rest`` is looked for
    as ``pkg/rest`` and ``rest`` in the URDF's folder and its two parents, the folders the
    robot loader gives Pinocchio.

    Args:
        source: The robot's source (a URDF path; anything else gives an empty list).
    """
    path = Path(source)
    if path.suffix.lower() != ".urdf" or not path.is_file():
        return []
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError:
        return []
    bases = [path.parent, path.parent.parent, path.parent.parent.parent]
    out = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            rest = name[len("package://"):]
            tails = [rest, rest.partition("/")[2]]
            candidates = [base / tail for base in bases for tail in tails if tail]
        elif name.startswith("file://"):
            candidates = [Path(name[len("file://"):])]
        else:
            candidates = [path.parent / name]
        if not any(c.is_file() for c in candidates):
            out.append(name)
    return out


def _unique(model: pin.GeometryModel, name: str) -> str:
    base, k = name, 1
    while model.existGeometryName(name):
        name, k = f"{base}_{k}", k + 1
    return name


def _add_stick(out: pin.GeometryModel, robot: Robot, joint: int, frame: str | None) -> None:
    """A sphere at the joint origin and a rod to each child joint (and the contact frame)."""
    model = robot.model
    name = model.names[joint]
    sphere = pin.GeometryObject(_unique(out, f"{name}_joint"), joint, pin.SE3.Identity(),
                                coal.Sphere(JOINT_RADIUS))
    sphere.meshColor = SIMPLE_COLOR.copy()
    out.addGeometryObject(sphere)
    ends = [model.jointPlacements[c].translation for c in range(1, model.njoints)
            if model.parents[c] == joint]
    if frame is not None and model.existFrame(frame):
        f = model.frames[model.getFrameId(frame)]
        if f.parentJoint == joint:
            ends.append(f.placement.translation)
    for end in ends:
        length = float(np.linalg.norm(end))
        if length < 1e-6:
            continue
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]),
                                                 end / length).matrix()
        placement = pin.SE3(rotation, 0.5 * np.asarray(end))
        rod = pin.GeometryObject(_unique(out, f"{name}_rod"), joint, placement,
                                 coal.Cylinder(ROD_RADIUS, length))
        rod.meshColor = SIMPLE_COLOR.copy()
        out.addGeometryObject(rod)
