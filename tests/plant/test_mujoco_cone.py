"""MuJoCo's own contact friction while sliding: the hops and the cone correction.

The UMS-2 pushes its wall with τ = g + Jᵀ(30 N n̂) plus 15 N up the vertical joint, no
controller (benchmarks/mujoco_hops.py): the tool slides up the wall pressing about 27 N.
MuJoCo's elliptic cone as it is holds a sliding contact at J_n q̈ = a_ref,n + ‖μ ⊙ jar_t‖,
so the tool hops; with ``cone_correction`` (the default) it slides like the rigid plant.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from vsc_force.exceptions import VscForceError
from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane
from vsc_force.plant.front import Plant
from vsc_force.plant.mujoco_model import MujocoOptions
from vsc_force.plant.mujoco_plant import MujocoPlant

WALL = Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])
N = np.array([1.0, -0.3, 0.0]) / np.hypot(1.0, 0.3)
T_HAT = np.array([0.3, 1.0, 0.0]) / np.hypot(0.3, 1.0)  # up the wall
TS = 0.00125


@pytest.fixture(scope="module")
def ums2():
    return Robot.load("ums2", gravity=[0.0, -9.8, 0.0])


def _push(robot):
    t = robot.terms(np.zeros(2), np.zeros(2), "tool")
    return t.g + t.J.T @ (30.0 * N) + np.array([15.0, 0.0])


def _slide(robot, samples=120, **options):
    """(normal force of every MuJoCo step (k), world forces (k x 3), final q, v)."""
    plant = MujocoPlant(robot, "tool", [WALL], 0.2,
                        options=MujocoOptions(friction="contact", **options),
                        check_at=np.zeros(2))
    steps = []
    plant.force_listener = lambda _t, F: steps.append(F.copy())
    q, v, tau = np.zeros(2), np.zeros(2), _push(robot)
    for k in range(samples):
        q, v = plant.advance(k * TS, q, v, tau, TS, 4)
    F = np.array(steps)
    return F @ N, F, q, v


def test_corrected_cone_slides_like_the_rigid_plant(ums2):
    """No hop in any step; the force and the motion are the rigid plant's (Coulomb, μ = 0.2)."""
    fn, F, _, v = _slide(ums2)
    assert fn.min() > 20.0 and fn.std() < 0.1
    rigid = Plant(ums2, "tool", [WALL], 0.2, jit=False)
    qr, vr, tau = np.zeros(2), np.zeros(2), _push(ums2)
    for k in range(120):
        qr, vr = rigid.advance(k * TS, qr, vr, tau, TS, 4)
    Fr = rigid.dynamics(120 * TS, qr, vr, tau).F
    assert vr[0] > 0.05  # it slides
    assert np.linalg.norm(F[-1] - Fr) < 1e-3 * np.linalg.norm(Fr)
    assert np.linalg.norm(v - vr) < 1e-3 * np.linalg.norm(vr)
    # MuJoCo's friction rows keep their reference: the friction opposes the slip.
    assert F[-1] @ T_HAT == pytest.approx(0.2 * fn[-1], rel=1e-3)


def test_without_the_correction_the_same_slide_hops(ums2):
    """MuJoCo's elliptic cone as it is: the normal force is zero in most steps."""
    fn, _, _, _ = _slide(ums2, cone_correction=False)
    assert np.mean(fn < 1.0) > 0.5 and fn.max() > 5.0 * fn.mean()
    assert fn.mean() == pytest.approx(27.0, rel=0.05)  # the mean is right


def test_a_smaller_timestep_does_not_cure_the_hops(ums2):
    """h = 31.25 µs (a tenth of the default): the hop period is the flight time, not h."""
    fn, _, _, _ = _slide(ums2, samples=60, cone_correction=False, timestep=TS / 40)
    assert np.mean(fn < 1.0) > 0.5


def test_sticking_contact_reads_the_applied_force(ums2):
    """30 N into the wall and 3 N along it (inside the cone, μ = 0.2): the corrected cone
    holds the tool still and reads the applied force (the correction acts in stick too, it
    shifts the soft contact's depth by nanometres, not its force)."""
    F = 30.0 * N + 3.0 * T_HAT
    t = ums2.terms(np.zeros(2), np.zeros(2), "tool")
    tau = t.g + t.J.T @ F
    plant = MujocoPlant(ums2, "tool", [WALL], 0.2,
                        options=MujocoOptions(friction="contact"), check_at=np.zeros(2))
    q, v = np.zeros(2), np.zeros(2)
    for k in range(80):
        q, v = plant.advance(k * TS, q, v, tau, TS, 4)
    dyn = plant.dynamics(80 * TS, q, v, tau)
    assert np.allclose(dyn.F, F, atol=3e-3) and np.abs(v).max() < 1e-5
    assert 0.0 < plant.penetration(q)[0] < 1e-6 and plant.events == []


def test_cone_correction_options():
    assert MujocoOptions().cone == "elliptic" and MujocoOptions().cone_correction
    with pytest.raises(VscForceError, match="cone = 'pyramidal' has no cone correction"):
        MujocoOptions.from_spec({"friction": "contact", "cone": "pyramidal"})
    with pytest.raises(VscForceError, match="cone_correction must be true or false"):
        MujocoOptions.from_spec({"cone_correction": "yes"})
    pyramid = MujocoOptions.from_spec({"friction": "contact", "cone": "pyramidal",
                                       "cone_correction": False})
    assert pyramid.cone == "pyramidal" and not pyramid.cone_correction
    assert MujocoOptions.from_spec({"cone": "pyramidal"}).friction == "explicit"
