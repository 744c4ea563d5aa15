"""View a contact motion: live meshcat playback or one standalone HTML file.

Both functions take a run as plain arrays (see :mod:`vsc_force.viewing.motion`) and draw
it with :class:`~vsc_force.scene.ContactScene`: the robot's meshes, the true surfaces
(solid) and the estimated ones (translucent), the measured and desired contact forces as
arrows ending at the contact point (``force_scale`` metres per newton, 1 cm per N by
default), the path traced by the contact point, and a clock with the simulated time.

- :func:`render_html` writes a self-contained page with the whole run as a meshcat
  animation, decimated to ``fps`` frames per second of simulated time. It needs no
  server and makes no network request: meshcat's viewer script is embedded.
- :func:`play` starts a meshcat server on 127.0.0.1 (:mod:`vsc_force.viewing.meshcat_server`)
  and streams the run at real time times ``speed``.

Example::

    from vsc_force.model.robot import Robot
    from vsc_force.model.surfaces import Plane
    from vsc_force.viewing.player import render_html

    robot = Robot.load("ums2", gravity=[0, -9.8, 0])
    render_html(robot, "tool", t, q, "run.html", true_surfaces=[Plane([0, 0, 0], [1, -0.3, 0])],
                force=F, desired_force=F_d)
"""

from __future__ import annotations

import dataclasses
import os
import time
import webbrowser
from collections.abc import Sequence
from pathlib import Path

import meshcat
import numpy as np

from ..exceptions import InvalidInput
from ..model.robot import Robot
from ..model.surfaces import Surface
from .html_export import PageOverlay, RecordingWindow
from .meshcat_server import LocalMeshcatServer
from .motion import ContactMotion
from .scene import DEFAULT_FORCE_SCALE, ContactScene

__all__ = ["ContactScene", "play", "render_html"]

PATH_RATE = 2.0
"""The traced path keeps PATH_RATE times more samples than the animation has frames."""

_FRAMING_CONFIGURATIONS = 24


def render_html(robot: Robot, frame: str, t: np.ndarray, q: np.ndarray,
                path: str | os.PathLike, *,
                true_surfaces: Sequence[Surface] = (),
                estimated_surfaces: Sequence[Surface] = (),
                contact_points: np.ndarray | None = None,
                force: np.ndarray | None = None,
                desired_force: np.ndarray | None = None,
                fps: float = 30.0, title: str = "",
                force_scale: float = DEFAULT_FORCE_SCALE,
                speed: float = 1.0, loop: bool = True,
                up: Sequence[float] | None = None,
                view_from: Sequence[float] | None = None) -> Path:
    """Write a run as a standalone HTML page with a meshcat animation.

    The page embeds meshcat's viewer script and the scene, plays the animation on
    opening (meshcat's "Open Controls" panel has pause, a time slider and the playback
    rate), and shows the title, a legend and a clock with the simulated time.

    Args:
        robot: The robot.
        frame: Contact frame name.
        t: Sample times (N) [s], non-decreasing.
        q: Configurations (N x nq).
        path: Output file.
        true_surfaces: Surfaces touched, drawn solid.
        estimated_surfaces: The controller's estimates, drawn translucent.
        contact_points: Contact point (N x 3) [m]; default the contact frame's origin.
        force: Measured contact force on the environment (N x 3) [N]; non-finite rows
            draw no arrow.
        desired_force: Desired contact force (N x 3) [N].
        fps: Animation frames per second of simulated time [1/s].
        title: Page title.
        force_scale: Arrow length per newton [m/N].
        speed: Initial playback rate [-] (1 = real time).
        loop: Repeat the animation.
        up: World direction shown upwards; default against the robot's gravity.
        view_from: World direction from the scene towards the camera (see
            :class:`ContactScene`).

    Returns:
        The path written.

    Raises:
        InvalidInput: An array has the wrong shape, or fps, speed or force_scale is not
            positive.
        UnknownFrame: ``frame`` is not a frame of the robot.
    """
    motion = ContactMotion.from_arrays(robot, frame, t, q, contact_points=contact_points,
                                       force=force, desired_force=desired_force)
    _check_positive(speed, "speed")
    indices = motion.frame_indices(fps)
    window = RecordingWindow(PageOverlay(title=title, time_offset=float(motion.t[0]),
                                         speed=float(speed)))
    viewer = meshcat.Visualizer(window=window)
    scene = _scene(viewer, robot, frame, motion, indices, true_surfaces, estimated_surfaces,
                   force_scale, up, view_from, clock=False)
    legend = scene.legend(measured=motion.force is not None,
                          desired=motion.desired_force is not None)
    window.overlay = dataclasses.replace(window.overlay, legend=legend)
    _draw_sample(scene, motion, int(indices[0]), trace=False)
    if len(indices) > 1:
        animation = scene.animation(motion, indices, fps,
                                    path_indices=motion.frame_indices(PATH_RATE * fps))
        viewer.set_animation(animation, play=True,
                             repetitions=float("inf") if loop else 1)
    out = Path(path)
    out.write_text(viewer.static_html(), encoding="utf-8")
    return out


def play(robot: Robot, frame: str, t: np.ndarray, q: np.ndarray, *,
         true_surfaces: Sequence[Surface] = (),
         estimated_surfaces: Sequence[Surface] = (),
         contact_points: np.ndarray | None = None,
         force: np.ndarray | None = None,
         desired_force: np.ndarray | None = None,
         fps: float = 30.0, title: str = "",
         force_scale: float = DEFAULT_FORCE_SCALE,
         speed: float = 1.0, open_browser: bool = False, loop: bool = False,
         up: Sequence[float] | None = None,
         view_from: Sequence[float] | None = None,
         viewer: meshcat.Visualizer | None = None,
         wait_for_browser: bool = True, hold: bool = False) -> None:
    """Play a run live in meshcat at real time times ``speed``.

    Without ``viewer``, a meshcat server is started on 127.0.0.1 for the duration of
    the call and its URL printed. Frames are sent at about ``fps`` per second of wall
    time; frames that are late are skipped so that playback keeps to the clock. Ctrl-C
    stops playback and returns.

    Args:
        robot: The robot.
        frame: Contact frame name.
        t: Sample times (N) [s], non-decreasing.
        q: Configurations (N x nq).
        true_surfaces: Surfaces touched, drawn solid.
        estimated_surfaces: The controller's estimates, drawn translucent.
        contact_points: Contact point (N x 3) [m]; default the contact frame's origin.
        force: Measured contact force on the environment (N x 3) [N]; non-finite rows
            draw no arrow.
        desired_force: Desired contact force (N x 3) [N].
        fps: Frames sent per second of wall time [1/s].
        title: Printed with the URL.
        force_scale: Arrow length per newton [m/N].
        speed: Playback rate [-]: 2 plays twice as fast as the simulation ran.
        open_browser: Open the viewer page in the default browser.
        loop: Repeat until Ctrl-C.
        up: World direction shown upwards; default against the robot's gravity.
        view_from: World direction from the scene towards the camera.
        viewer: Use this meshcat visualizer (its server is the caller's) instead of
            starting one.
        wait_for_browser: Wait until a browser shows the page before playing.
        hold: After playing, keep the server (and the last frame) up until Ctrl-C.

    Raises:
        InvalidInput: As for :func:`render_html`.
        UnknownFrame: ``frame`` is not a frame of the robot.
        ViewerServerError: The meshcat server did not start.
    """
    motion = ContactMotion.from_arrays(robot, frame, t, q, contact_points=contact_points,
                                       force=force, desired_force=desired_force)
    _check_positive(speed, "speed")
    indices = motion.frame_indices(fps / speed)
    server = LocalMeshcatServer() if viewer is None else None
    try:
        if server is not None:
            viewer = meshcat.Visualizer(zmq_url=server.zmq_url)
        url = viewer.url()
        scene = _scene(viewer, robot, frame, motion, indices, true_surfaces,
                       estimated_surfaces, force_scale, up, view_from, clock=True)
        scene.reset_trace()
        _draw_sample(scene, motion, int(indices[0]), trace=False)
        print(f"{title + ': ' if title else ''}meshcat viewer at {url}", flush=True)
        if open_browser:
            webbrowser.open(url, new=2)
        if wait_for_browser:
            print("waiting for a browser to open that page (Ctrl-C to quit)", flush=True)
            viewer.wait()
        while True:
            play_frames(scene, motion, indices, speed)
            if not loop:
                break
            scene.reset_trace()
        if hold:
            print("playback done; Ctrl-C to quit", flush=True)
            while True:
                time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        if server is not None:
            server.close()


def play_frames(scene: ContactScene, motion: ContactMotion, indices: np.ndarray,
                speed: float = 1.0) -> int:
    """Send the selected samples to the scene on the wall clock, skipping late frames.

    Sample i is due at (t[i] - t[indices[0]]) / speed seconds after the start; a frame
    whose successor is already due is skipped, the last one never.

    Returns:
        The number of frames drawn.
    """
    start = time.perf_counter()
    t0 = motion.t[indices[0]]
    due = (motion.t[indices] - t0) / speed
    drawn = 0
    for k, i in enumerate(indices):
        now = time.perf_counter() - start
        if k + 1 < len(indices) and now >= due[k + 1]:
            continue
        if due[k] > now:
            time.sleep(due[k] - now)
        _draw_sample(scene, motion, int(i))
        drawn += 1
    return drawn


def _scene(viewer, robot, frame, motion: ContactMotion, indices, true_surfaces,
           estimated_surfaces, force_scale, up, view_from, clock: bool) -> ContactScene:
    step = max(1, len(indices) // _FRAMING_CONFIGURATIONS)
    return ContactScene(viewer, robot, frame, true_surfaces=true_surfaces,
                        estimated_surfaces=estimated_surfaces,
                        contact_region=motion.contact_points,
                        configurations=motion.q[indices[::step]],
                        force_scale=force_scale, up=up, view_from=view_from, clock=clock)


def _draw_sample(scene: ContactScene, motion: ContactMotion, i: int,
                 trace: bool = True) -> None:
    scene.draw(motion.q[i], contact_point=motion.contact_points[i],
               force=None if motion.force is None else motion.force[i],
               desired_force=None if motion.desired_force is None
               else motion.desired_force[i],
               time=float(motion.t[i]), trace=trace)


def _check_positive(value: float, name: str) -> None:
    if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise InvalidInput(f"{name} must be a positive number, got {value!r}")
