"""The contact scene on a meshcat viewer, shared by live playback and the HTML export.

:class:`ContactScene` draws, under the node ``/meshcat/vsc_force``:

- ``robot/visuals/...``: the robot, through Pinocchio's ``MeshcatVisualizer`` (meshes,
  or the fallbacks of :mod:`vsc_force.viewing.robot_geometry`);
- ``contact_frame``: a small triad at the contact frame;
- ``surfaces/true/...`` (solid) and ``surfaces/estimated/...`` (translucent): planes as
  finite slabs around the contact region, spheres and cylinders as meshcat shapes;
- ``force/measured`` and ``force/desired``: arrows that end at the contact point and
  point along the force the robot exerts on the environment, ``force_scale`` metres per
  newton long (default 1 cm per N);
- ``trace/...``: the path traced by the contact point, grown as the motion plays;
- a clock (optional): a camera-fixed text sprite with the simulated time.

The scene node is rotated so that ``up`` (by default against gravity) points up on the
screen, and shifted so that the region of interest is at the viewer's orbit centre; the
camera is placed to see that region. :meth:`ContactScene.draw` updates the scene to one
sample (live playback); :meth:`ContactScene.animation` builds a meshcat animation of a
whole run (HTML export).
"""

from __future__ import annotations

from collections.abc import Sequence

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from ..exceptions import InvalidInput, VscForceError
from ..model.robot import Robot
from ..model.surfaces import Surface
from .motion import ContactMotion
from .robot_geometry import display_geometry
from .shapes import (
    arrow_objects,
    arrow_poses,
    points_box,
    rotation_between,
    surface_shape,
    text_sprite,
    tube_object,
)

ROOT = "vsc_force"
"""Name of the scene's root node under meshcat's ``/meshcat``."""

DEFAULT_FORCE_SCALE = 0.01
"""Arrow length per newton of force [m/N] (1 cm per N)."""

TRUE_SURFACE_COLOR = 0xA39A8C
ESTIMATED_SURFACE_COLOR = 0x2F80ED
ESTIMATED_SURFACE_OPACITY = 0.35
MEASURED_FORCE_COLOR = 0xD62728
DESIRED_FORCE_COLOR = 0x2CA02C
DESIRED_FORCE_OPACITY = 0.55
TRACE_COLOR = 0xC2185B
BACKGROUND = ([0.97, 0.97, 0.98], [0.78, 0.80, 0.84])
"""Top and bottom colours of the background gradient (RGB in [0, 1])."""

ARROW_RADIUS = {"measured": 0.005, "desired": 0.008}
"""Shaft radius of the measured and desired force arrows [m]."""
ARROW_HEAD = 0.03
"""Arrow head length [m]."""

TRACE_RADIUS = 0.003
"""Radius of the tube drawn along the traced path [m]."""
TRACE_CHUNKS = 200
"""At most this many pieces make up the traced path in an animation."""
LIVE_CHUNK = 30
"""Points per finished piece of the traced path during live playback."""

CAMERA_FOV = 75.0
"""meshcat's default vertical field of view [deg]."""

_Z = np.array([0.0, 0.0, 1.0])


def _hex(color: int) -> str:
    return f"#{color:06x}"


class ContactScene:
    """The static scene of a contact motion on a meshcat viewer, and its updates.

    Args:
        viewer: A meshcat visualizer (live server or
            :class:`~vsc_force.html_export.RecordingWindow`).
        robot: The robot.
        frame: Contact frame name.
        true_surfaces: Surfaces the robot really touches (drawn solid).
        estimated_surfaces: The controller's estimate of them (drawn translucent).
        contact_region: Points of the contact region (K x 3) [m]; slabs and cylinder
            pieces are sized to cover them. Default: the contact frame at the
            configurations below.
        configurations: Configurations (M x nq) used to frame the camera; default the
            neutral one.
        force_scale: Arrow length per newton [m/N].
        up: World direction shown as "up"; default opposite to the robot's gravity.
        view_from: World direction from the scene centre towards the camera; default
            perpendicular to the plane in which the robot and the contact region spread
            most (towards the free side of the first true surface), raised 25 degrees
            (8 degrees when they lie in a plane, as for the UMS-2).
        clock: Draw a camera-fixed clock sprite (for live playback; the HTML page has
            its own clock).

    Raises:
        UnknownFrame: ``frame`` is not a frame of the robot.
        InvalidInput: A parameter is out of range, or a surface cannot be drawn.
    """

    def __init__(self, viewer: meshcat.Visualizer, robot: Robot, frame: str, *,
                 true_surfaces: Sequence[Surface] = (),
                 estimated_surfaces: Sequence[Surface] = (),
                 contact_region: np.ndarray | None = None,
                 configurations: np.ndarray | None = None,
                 force_scale: float = DEFAULT_FORCE_SCALE,
                 up: Sequence[float] | None = None,
                 view_from: Sequence[float] | None = None,
                 clock: bool = False):
        self.robot = robot
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        if not np.isfinite(force_scale) or force_scale <= 0:
            raise InvalidInput(f"force_scale must be positive [m/N], got {force_scale!r}")
        self.force_scale = float(force_scale)
        self.viewer = viewer
        self.root = viewer[ROOT]
        self.root.delete()  # a fresh scene, also when the viewer showed another run
        self.up = _unit(up if up is not None else _default_up(robot), "up")
        configurations = (np.atleast_2d(np.asarray(configurations, dtype=float))
                          if configurations is not None else robot.neutral()[None, :])
        if configurations.shape[1] != robot.nq:
            raise InvalidInput(f"configurations must have nq = {robot.nq} columns, got "
                               f"shape {configurations.shape}")
        if contact_region is None:
            contact_region = np.array([robot.frame_position(q, frame) for q in configurations])
        region = np.atleast_2d(np.asarray(contact_region, dtype=float))
        if region.ndim != 2 or region.shape[1] != 3 or not np.all(np.isfinite(region)):
            raise InvalidInput(f"contact_region must be finite points (K x 3), got shape "
                               f"{region.shape}")
        self.region = region
        self.true_surfaces = list(true_surfaces)
        self.estimated_surfaces = list(estimated_surfaces)

        geometry = display_geometry(robot, frame)
        self._viz = MeshcatVisualizer(robot.model, None, geometry)
        self._viz.initViewer(viewer=self.root)
        self._viz.loadViewerModel(rootNodeName="robot")
        self._geometry = geometry
        self._nodes = [self._viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
                       for g in geometry.geometryObjects]

        self._setup_view(configurations, view_from)
        self._draw_surfaces()
        self.root["contact_frame"].set_object(mg.triad(0.06))
        self._arrow_visible: dict[str, bool] = {}
        for kind, color, opacity, order in (
                ("measured", MEASURED_FORCE_COLOR, 1.0, 11),
                ("desired", DESIRED_FORCE_COLOR, DESIRED_FORCE_OPACITY, 10)):
            shaft, head = arrow_objects(color, opacity, order)
            self.root[f"force/{kind}/shaft"].set_object(shaft)
            self.root[f"force/{kind}/head"].set_object(head)
            self._set_arrow_visible(kind, False)
        self._clock = viewer["/Cameras/default/rotated/<object>/vsc_clock"] if clock else None
        self._trace: list[np.ndarray] = []
        self._trace_chunks = 0

    # ------------------------------------------------------------------ view
    @property
    def node_names(self) -> list[str]:
        """Paths (relative to the scene root) of the robot's geometry nodes."""
        return list(self._nodes)

    @property
    def geometry(self) -> pin.GeometryModel:
        """The geometry drawn for the robot (see :func:`display_geometry`)."""
        return self._geometry

    def legend(self, measured: bool = True, desired: bool = True) -> list[tuple[str, str]]:
        """(CSS colour, text) lines describing what is drawn, for the HTML overlay.

        Args:
            measured: The run has a measured force (list its arrow).
            desired: The run has a desired force.
        """
        cm = 100.0 * self.force_scale
        items = []
        if measured:
            items.append((_hex(MEASURED_FORCE_COLOR),
                          f"measured contact force ({cm:g} cm per N)"))
        if desired:
            items.append((_hex(DESIRED_FORCE_COLOR), f"desired contact force ({cm:g} cm per N)"))
        items.append((_hex(TRACE_COLOR), "path traced by the contact point"))
        if self.true_surfaces:
            items.append((_hex(TRUE_SURFACE_COLOR), "true surface (solid)"))
        if self.estimated_surfaces:
            items.append((_hex(ESTIMATED_SURFACE_COLOR), "estimated surface (translucent)"))
        items.append(("linear-gradient(90deg, #f00 33%, #0c0 33% 66%, #00f 66%)",
                      "axes x, y, z: contact frame (6 cm), world origin (15 cm)"))
        return items

    def _setup_view(self, configurations: np.ndarray, view_from) -> None:
        points = [self.region]
        model, data = self._viz.model, self._viz.data
        gdata = self._viz.visual_data
        for q in configurations:
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, self._geometry, gdata)
            points.append(np.array([[*m.translation] for m in gdata.oMg]).reshape(-1, 3))
            points.append(np.array([[*m.translation] for m in data.oMi[1:]]).reshape(-1, 3))
        points = np.vstack([p for p in points if p.size])
        center, radius = points_box(points)
        radius = max(radius, 0.25)
        if view_from is None:
            direction = _default_view(points, self.up, self.true_surfaces, self.region)
        else:
            direction = _unit(view_from, "view_from")
        R = rotation_between(self.up, _Z)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = -R @ center
        self.root.set_transform(T)
        distance = 0.95 * radius / np.sin(np.radians(CAMERA_FOV) / 2)
        offset = distance * (R @ direction)
        # The camera node lives in three.js axes (y up): (x, y, z)_three = (x, z, -y).
        camera = self.viewer["/Cameras/default/rotated/<object>"]
        camera.set_property("position", [float(offset[0]), float(offset[2]),
                                         float(-offset[1])])
        self.viewer["/Grid"].set_property("visible", False)
        self.viewer["/Axes"].set_property("visible", False)
        self.viewer["/Background"].set_property("top_color", BACKGROUND[0])
        self.viewer["/Background"].set_property("bottom_color", BACKGROUND[1])
        self.root["world_axes"].set_object(mg.triad(0.15))
        self.center, self.camera_distance = center, distance

    def _draw_surfaces(self) -> None:
        for i, s in enumerate(self.true_surfaces):
            obj, T = surface_shape(s, self.region, self.up, color=TRUE_SURFACE_COLOR)
            node = self.root[f"surfaces/true/{i}_{s.kind}"]
            node.set_object(obj)
            node.set_transform(T)
        for i, s in enumerate(self.estimated_surfaces):
            obj, T = surface_shape(s, self.region, self.up, color=ESTIMATED_SURFACE_COLOR,
                                   opacity=ESTIMATED_SURFACE_OPACITY, thickness=0.004)
            node = self.root[f"surfaces/estimated/{i}_{s.kind}"]
            node.set_object(obj)
            node.set_transform(T)

    # ------------------------------------------------------------------ live updates
    def draw(self, q: np.ndarray, *, contact_point: np.ndarray | None = None,
             force: np.ndarray | None = None, desired_force: np.ndarray | None = None,
             time: float | None = None, trace: bool = True) -> None:
        """Show one sample: robot at q, contact frame, force arrows, trace and clock.

        Args:
            q: Configuration (nq).
            contact_point: Contact point [m]; default the contact frame's origin.
            force: Measured force on the environment [N]; None or non-finite hides it.
            desired_force: Desired force [N]; None or non-finite hides it.
            time: Simulated time shown by the clock [s].
            trace: Append the contact point to the traced path.
        """
        self._viz.display(q)
        pin.updateFramePlacement(self._viz.model, self._viz.data, self.frame_id)
        placement = self._viz.data.oMf[self.frame_id]
        self.root["contact_frame"].set_transform(placement.homogeneous)
        p = placement.translation.copy() if contact_point is None \
            else np.asarray(contact_point, dtype=float)
        for kind, value in (("measured", force), ("desired", desired_force)):
            poses = None if value is None else arrow_poses(
                p, self.force_scale * np.asarray(value, dtype=float),
                radius=ARROW_RADIUS[kind], head_length=ARROW_HEAD)
            if poses is not None:
                self.root[f"force/{kind}/shaft"].set_transform(poses[0].matrix())
                self.root[f"force/{kind}/head"].set_transform(poses[1].matrix())
            self._set_arrow_visible(kind, poses is not None)
        if trace:
            self._extend_trace(p)
        if self._clock is not None and time is not None:
            self._clock.set_object(text_sprite(f"t = {time:.2f} s"))
            self._clock.set_transform(_clock_transform())

    def reset_trace(self) -> None:
        """Erase the traced path."""
        self.root["trace"].delete()
        self._trace = []
        self._trace_chunks = 0

    def _extend_trace(self, p: np.ndarray) -> None:
        self._trace.append(np.array(p, dtype=float))
        if len(self._trace) < 2:
            return
        tube = tube_object(np.array(self._trace), TRACE_RADIUS, TRACE_COLOR)
        if len(self._trace) >= LIVE_CHUNK:
            if tube is not None:
                self.root[f"trace/{self._trace_chunks:04d}"].set_object(tube)
                self._trace_chunks += 1
            self._trace = [self._trace[-1]]
            self.root["trace/current"].delete()
        elif tube is not None:
            self.root["trace/current"].set_object(tube)

    def _set_arrow_visible(self, kind: str, visible: bool) -> None:
        if self._arrow_visible.get(kind) is not visible:
            self.root[f"force/{kind}"].set_property("visible", visible)
            self._arrow_visible[kind] = visible

    # ------------------------------------------------------------------ animation
    def animation(self, motion: ContactMotion, indices: np.ndarray, fps: float,
                  path_indices: np.ndarray | None = None) -> Animation:
        """A meshcat animation of a run, one key per selected sample.

        Keys are at (t[i] - t[0]) * fps frames of a clip played at ``fps`` frames per
        second, so the animation's time is the simulated time minus t[0] [s]. Every
        animated node has keys at the same times, so all clips share one duration.

        Args:
            motion: The run.
            indices: Samples shown (increasing), e.g. ``motion.frame_indices(30)``.
            fps: Clip frame rate [1/s].
            path_indices: Samples making up the traced path (increasing); default
                ``indices``.

        Returns:
            The animation, ready for ``viewer.set_animation``.
        """
        indices = np.asarray(indices, dtype=int)
        path_indices = indices if path_indices is None else np.asarray(path_indices, int)
        anim = Animation(default_framerate=fps)
        model, data = self._viz.model, self._viz.data
        gdata = self._viz.visual_data
        t0 = motion.t[0]
        keys = (motion.t[indices] - t0) * fps
        for key, i in zip(keys, indices, strict=True):
            q = motion.q[i]
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, self._geometry, gdata)
            pin.updateFramePlacement(model, data, self.frame_id)
            frame = anim.at_frame(self.root, float(key))
            for node, placement in zip(self._nodes, gdata.oMg, strict=True):
                frame[node].set_transform(placement.homogeneous)
            frame["contact_frame"].set_transform(data.oMf[self.frame_id].homogeneous)
            p = motion.contact_points[i]
            for kind, values in (("measured", motion.force),
                                 ("desired", motion.desired_force)):
                poses = None if values is None else arrow_poses(
                    p, self.force_scale * values[i], radius=ARROW_RADIUS[kind],
                    head_length=ARROW_HEAD)
                frame[f"force/{kind}"].set_property("visible", "boolean", poses is not None)
                for part, pose in zip(("shaft", "head"), poses or (None, None), strict=True):
                    node = frame[f"force/{kind}/{part}"]
                    if pose is None:  # keep the last pose; the group is hidden
                        continue
                    node.set_property("position", "vector3", pose.position.tolist())
                    node.set_property("quaternion", "quaternion", pose.quaternion.tolist())
                    node.set_property("scale", "vector3", pose.scale.tolist())
        self._fill_hidden_arrow_keys(anim, keys)
        self._trace_animation(anim, motion, indices, keys, path_indices)
        return anim

    def _fill_hidden_arrow_keys(self, anim: Animation, keys: np.ndarray) -> None:
        """Give arrow parts that were hidden at some keys a pose there too (same duration)."""
        for clip in anim.clips.values():
            for track in clip.tracks.values():
                if track.name == "visible" or len(track.frames) in (0, len(keys)):
                    continue
                frames, values = list(track.frames), list(track.values)
                filled_f, filled_v, j = [], [], 0
                for key in keys:
                    while j + 1 < len(frames) and frames[j + 1] <= key:
                        j += 1
                    filled_f.append(float(key))
                    filled_v.append(values[j])
                track.frames, track.values = filled_f, filled_v

    def _trace_animation(self, anim: Animation, motion: ContactMotion, indices: np.ndarray,
                         keys: np.ndarray, path_indices: np.ndarray) -> None:
        self.reset_trace()
        if len(indices) < 2:
            return
        chunks = min(len(indices) - 1, TRACE_CHUNKS)
        bounds = np.unique(np.round(np.linspace(0, len(indices) - 1, chunks + 1)).astype(int))
        first, last = float(keys[0]), float(keys[-1])
        for j in range(len(bounds) - 1):
            start, stop = indices[bounds[j]], indices[bounds[j + 1]]
            inside = path_indices[(path_indices > start) & (path_indices < stop)]
            samples = np.concatenate([[start], inside, [stop]])
            tube = tube_object(motion.contact_points[samples], TRACE_RADIUS, TRACE_COLOR)
            if tube is None:  # the contact point did not move
                continue
            name = f"trace/{j:04d}"
            self.root[name].set_object(tube)
            appear = float(keys[bounds[j + 1]])
            node = anim.at_frame(self.root, first)[name]
            node.set_property("visible", "boolean", False)
            anim.at_frame(self.root, appear)[name].set_property("visible", "boolean", True)
            if appear < last:
                anim.at_frame(self.root, last)[name].set_property("visible", "boolean", True)


def _clock_transform() -> np.ndarray:
    """Clock sprite pose in the camera's frame: 1 m ahead, near the top, 0.5 m wide."""
    T = np.diag([0.5, 0.5, 1.0, 1.0])
    T[:3, 3] = [0.0, 0.58, -1.0]
    return T


def _unit(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-12:
        raise InvalidInput(f"{name} must be a non-zero 3-vector, got {value!r}")
    return v / np.linalg.norm(v)


def _default_up(robot: Robot) -> np.ndarray:
    g = robot.gravity
    return -g if np.linalg.norm(g) > 1e-9 else _Z.copy()


def _default_view(points: np.ndarray, up: np.ndarray, surfaces: Sequence[Surface],
                  region: np.ndarray) -> np.ndarray:
    """Camera direction: normal of the points' best-fit plane, towards free space, raised."""
    centered = points - points.mean(axis=0)
    _, values, vectors = np.linalg.svd(centered, full_matrices=False)
    d = vectors[-1] if values.size == 3 and values[-1] < 0.5 * values[1] else None
    if d is None or abs(d @ up) > 0.9:
        d = np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0, 1.0, 0])
        d = -d / np.linalg.norm(d)
    free = None
    if surfaces:
        try:
            free = -surfaces[0].gradient(region.mean(axis=0))
        except VscForceError:  # e.g. the region's centre is a sphere's centre
            free = None
    if free is not None and abs(d @ free) > 0.2 * np.linalg.norm(free):
        d = d if d @ free > 0 else -d
    elif d[np.argmax(np.abs(d))] < 0:
        d = -d
    horizontal = d - (d @ up) * up
    horizontal /= np.linalg.norm(horizontal)
    side = np.cross(up, horizontal)
    planar = values.size == 3 and values[-1] < 0.05 * values[0]
    elevation, azimuth = (8.0, 6.0) if planar else (25.0, 17.0)
    raised = horizontal + np.tan(np.radians(elevation)) * up \
        + np.tan(np.radians(azimuth)) * side
    return raised / np.linalg.norm(raised)
