"""MuJoCo's contact reference without J̇ v: the lift-off it causes and its correction.

An arm sweeping its tool along a wall tangent to the tool's circle: the circle curves away
from the wall (centripetal ω²ρ toward the axis), the term MuJoCo's soft contact leaves out
of its reference acceleration; ``MujocoEngine._restore_bias`` puts it back.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("mujoco")

from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane
from vsc_force.plant.front import Plant
from vsc_force.plant.mujoco_plant import MujocoPlant

PANDA_Q = {"panda_joint1": 0.1, "panda_joint2": -0.25, "panda_joint3": -0.1,
           "panda_joint4": -2.2, "panda_joint6": 1.95, "panda_joint7": 0.785}
FRAME = "panda_hand_tcp"


def _sweep(restore: bool, samples: int = 16):
    """Both plants for 20 ms under τ = rnea(q, v, 0) + Jᵀ(5 N n̂), joint 1 at 0.8 rad/s."""
    robot = Robot.load("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q = robot.configuration(PANDA_Q)
    p = robot.frame_position(q, FRAME)
    n = np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])  # radial: the wall is outside
    wall = Plane(p, n)
    v = np.zeros(robot.nv)
    v[0] = 0.8  # [rad/s]: the tool circles the base axis, ω²ρ ≈ 0.3 m/s² off the wall
    tau = (pin.rnea(robot.model, robot.model.createData(), q, v, np.zeros(robot.nv))
           + robot.terms(q, v, FRAME).J.T @ (5.0 * n))
    mj = MujocoPlant(robot, FRAME, [wall], 0.0, check_at=q)
    if not restore:
        mj.backend._restore_bias = lambda *args: None  # MuJoCo's own reference: J q̈ only
    rigid = Plant(robot, FRAME, [wall], 0.0, jit=False)
    out = []
    q1 = q2 = q
    v1 = v2 = v
    for k in range(samples):
        q1, v1 = mj.advance(k * 0.00125, q1, v1, tau, 0.00125)
        q2, v2 = rigid.advance(k * 0.00125, q2, v2, tau, 0.00125, 4)
        out.append((mj.dynamics(0.0, q1, v1, tau).F @ n, rigid.dynamics(0.0, q2, v2, tau).F @ n,
                    float(mj.penetration(q1)[0])))
    return np.array(out), mj.events


def test_curved_sweep_keeps_contact_with_the_bias_restored():
    forces, events = _sweep(restore=True)
    assert events == []
    assert np.all(forces[:, 2] > 0.0) and forces[:, 2].max() < 1e-6  # in contact, < 1 µm
    # The normal force follows the rigid plant's (4.70 N: part of the push turns the tool).
    assert np.allclose(forces[-4:, 0], forces[-4:, 1], rtol=1e-4)
    assert np.allclose(forces[:, 0], forces[:, 1], rtol=5e-3)


def test_without_the_bias_the_same_sweep_lifts_off():
    """The failure the correction removes (kinova_plane's 49 lift-offs, docs/mujoco.md)."""
    forces, events = _sweep(restore=False)
    assert any(e.kind == "lift-off" for e in events)
    assert forces[:, 0].min() < 0.5 * forces[:, 1].min()
