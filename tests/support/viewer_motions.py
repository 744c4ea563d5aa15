"""Synthetic contact motions for the viewer's tests, screenshots and size measurements.

- :func:`ums2_sliding`: the UMS-2 sliding along the wall x - 0.3 y = 0 (q = [y, x] with
  x = 0.3 y), pressing with about 20 N, while the controller's estimated wall is x = 0.
- :func:`panda_circle`: the Panda's ``panda_hand_tcp`` drawing a 5 cm circle on a table,
  pressing 10 N down, with an estimated table tilted by 3 degrees.

Run ``PYTHONPATH=tests python -m support.viewer_motions OUT_DIR [--png DIR]`` to write
both as HTML in OUT_DIR, print their sizes, and (with ``--png``, where ``/usr/bin/chromium`` exists)
take the mid-run screenshots used in ``docs/viewing.md``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane, Surface

UMS2_NORMAL = np.array([1.0, -0.3, 0.0])
"""Normal of the UMS-2 wall x - 0.3 y = 0, into the material [-]."""

PANDA_LOCKED = ("panda_finger_joint1", "panda_finger_joint2")
PANDA_READY = {"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
               "panda_joint7": 0.785}
"""The Panda's "ready" pose, hand pointing down [rad]."""


@dataclass
class DemoRun:
    """A synthetic run: what :func:`~vsc_force.viewing.player.render_html` needs.

    Attributes:
        robot: The robot.
        frame: Contact frame.
        t: Times (N) [s].
        q: Configurations (N x nq).
        contact_points: Contact points (N x 3) [m].
        force: Measured force on the environment (N x 3) [N].
        desired_force: Desired force (N x 3) [N].
        true_surfaces: The surfaces touched.
        estimated_surfaces: Their estimates.
        title: A title for the page.
    """

    robot: Robot
    frame: str
    t: np.ndarray
    q: np.ndarray
    contact_points: np.ndarray
    force: np.ndarray
    desired_force: np.ndarray
    true_surfaces: list[Surface] = field(default_factory=list)
    estimated_surfaces: list[Surface] = field(default_factory=list)
    title: str = ""

    def arrays(self) -> dict:
        """Keyword arguments for ``render_html`` / ``play`` after (robot, frame, t, q)."""
        return {"true_surfaces": self.true_surfaces,
                "estimated_surfaces": self.estimated_surfaces,
                "contact_points": self.contact_points, "force": self.force,
                "desired_force": self.desired_force, "title": self.title}


def ums2_sliding(duration: float = 4.0, rate: float = 1000.0) -> DemoRun:
    """The UMS-2 sliding up its wall x = 0.3 y from y = -0.3 m to y = 0.3 m.

    y(t) = -0.3 + 0.6 (s - sin(2 pi s) / (2 pi)) with s = t / duration (smooth start and
    stop); the normal force is 20 + 3 sin(5 t) N plus Coulomb friction 0.2 times it
    against the motion; the desired force is 20 N along the normal.

    Args:
        duration: Length of the run [s].
        rate: Samples per second [1/s].
    """
    robot = Robot.load("ums2", gravity=[0.0, -9.8, 0.0])
    t = np.linspace(0.0, duration, round(duration * rate) + 1)
    s = t / duration
    y = -0.3 + 0.6 * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
    q = np.column_stack([y, 0.3 * y])
    points = np.column_stack([q[:, 1], q[:, 0], np.zeros_like(t)])
    n = UMS2_NORMAL / np.linalg.norm(UMS2_NORMAL)
    tangent = np.array([0.3, 1.0, 0.0]) / np.linalg.norm([0.3, 1.0, 0.0])
    normal_force = 20.0 + 3.0 * np.sin(5.0 * t)
    force = np.outer(normal_force, n) + np.outer(0.2 * normal_force, tangent)
    desired = np.outer(np.full_like(t, 20.0), n)
    return DemoRun(robot, "tool", t, q, points, force, desired,
                   [Plane([0.0, 0.0, 0.0], UMS2_NORMAL)], [Plane([0.0, 0.0, 0.0], [1, 0, 0])],
                   "UMS-2 sliding on x - 0.3 y = 0")


def panda_circle(duration: float = 4.0, rate: float = 250.0, radius: float = 0.05) -> DemoRun:
    """The Panda's tool drawing a circle on a table, by damped least-squares IK.

    The tool point follows c + r (cos w t, sin w t, 0) with w = 2 pi / duration, with the
    hand's orientation held, starting from :data:`PANDA_READY`; the table
    z = z0 is at the start height. Measured force: 10 + 1.5 sin(7 t) N down plus 0.15
    times it of friction against the motion; desired 10 N down.

    Args:
        duration: Length of the run [s].
        rate: Samples per second [1/s].
        radius: Circle radius [m].
    """
    robot = Robot.load("panda", locked_joints=list(PANDA_LOCKED))
    frame = "panda_hand_tcp"
    fid = robot.frame_id(frame)
    model, data = robot.model, robot.model.createData()
    q = robot.configuration(PANDA_READY)
    start = robot.frame_placement(q, frame)
    center = start.translation - np.array([radius, 0.0, 0.0])
    t = np.linspace(0.0, duration, round(duration * rate) + 1)
    w = 2 * np.pi / duration
    targets = center + radius * np.column_stack([np.cos(w * t), np.sin(w * t), 0 * t])
    qs = np.empty((t.size, robot.nq))
    for k, p in enumerate(targets):
        goal = pin.SE3(start.rotation, p)
        for _ in range(8):
            pin.framesForwardKinematics(model, data, q)
            error = pin.log6(data.oMf[fid].actInv(goal)).vector
            if np.linalg.norm(error) < 1e-9:
                break
            J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), error)
            q = pin.integrate(model, q, dq)
        qs[k] = q
    points = np.array([robot.frame_position(qk, frame) for qk in qs])
    velocity = np.gradient(points, t, axis=0)
    speed = np.linalg.norm(velocity, axis=1, keepdims=True)
    direction = np.divide(velocity, speed, out=np.zeros_like(velocity), where=speed > 1e-9)
    normal = 10.0 + 1.5 * np.sin(7.0 * t)
    force = np.outer(normal, [0.0, 0.0, -1.0]) + 0.15 * normal[:, None] * direction
    desired = np.outer(np.full_like(t, 10.0), [0.0, 0.0, -1.0])
    z0 = float(start.translation[2])
    tilt = np.radians(3.0)
    return DemoRun(robot, frame, t, qs, points, force, desired,
                   [Plane([0.0, 0.0, z0], [0.0, 0.0, -1.0])],
                   [Plane([0.0, 0.0, z0], [np.sin(tilt), 0.0, -np.cos(tilt)])],
                   "Panda drawing a circle on a table")


def main(argv: list[str] | None = None) -> None:
    """Write the demo runs as HTML (and screenshots), printing the file sizes."""
    from vsc_force.viewing.player import render_html

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="output folder")
    parser.add_argument("--png", type=Path, metavar="DIR",
                        help="also write viewer_<robot>.png screenshots there (needs chromium)")
    parser.add_argument("--duration", type=float, default=4.0, help="run length [s]")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, make in (("ums2", ums2_sliding), ("panda", panda_circle)):
        run = make(duration=args.duration)
        html = render_html(run.robot, run.frame, run.t, run.q, args.out / f"viewer_{name}.html",
                           **run.arrays())
        size = html.stat().st_size
        print(f"{html}: {size} bytes ({size / 1e6:.2f} MB), {run.t.size} samples over "
              f"{run.t[-1] - run.t[0]:g} s")
        if args.png:
            from support.headless import HeadlessChromium

            args.png.mkdir(parents=True, exist_ok=True)
            png = args.png / f"viewer_{name}.png"
            with HeadlessChromium() as browser:
                page = browser.open(html, seek=0.5 * float(run.t[-1] - run.t[0]))
            png.write_bytes(page.screenshot)
            print(f"  screenshot {png} at mid-run; JS errors: {page.errors or 'none'}; "
                  f"external requests: {page.external_requests() or 'none'}")


if __name__ == "__main__":
    main()
