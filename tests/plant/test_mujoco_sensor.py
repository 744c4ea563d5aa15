"""The realistic sensor's low-pass fed MuJoCo's force of every engine step."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane
from vsc_force.plant.mujoco_plant import MujocoPlant
from vsc_force.plant.sensor import ForceSensor, SensorSpec, advance_sampling

WALL = Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])
N = np.array([1.0, -0.3, 0.0]) / math.hypot(1.0, 0.3)
TS = 0.00125


def _static(robot, push):
    t = robot.terms(np.zeros(2), np.zeros(2), "tool")
    return t.g + t.J.T @ (push * N)


def test_the_filter_sees_every_mujoco_step():
    """A push stepped from 20 to 40 N: the sensor's state is the exact held-input filter of
    the forces MuJoCo reports step by step (an independent recursion), not of the sample
    ends, and it lags the true force as a 500 Hz first-order filter must."""
    robot = Robot.load("ums2", gravity=[0.0, -9.8, 0.0])
    plant = MujocoPlant(robot, "tool", [WALL], 0.2, check_at=np.zeros(2))
    sensor = ForceSensor(SensorSpec(bandwidth_hz=500.0), 1, TS)
    heard: list[tuple[float, np.ndarray]] = []
    plant.force_listener = lambda t, F: heard.append((t, F.copy()))  # a benchmark's
    q, v = np.zeros(2), np.zeros(2)
    for k in range(40):
        tau = _static(robot, 20.0 if k < 20 else 40.0)
        q, v = advance_sampling(plant, sensor, k * TS, q, v, tau, TS, 4)
        if k == 20:
            after_step = float(sensor.filtered(np.zeros(3)) @ N)
    assert plant.force_listener is not None and len(heard) == 40 * 4  # chained, restored
    times = np.array([t for t, _ in heard])
    assert np.allclose(np.diff(times), TS / 4)
    a = math.exp(-2.0 * math.pi * 500.0 * TS / 4)
    y = heard[0][1]
    for _, F in heard:
        y = a * y + (1.0 - a) * F
    assert np.allclose(sensor.filtered(np.zeros(3)), y, rtol=1e-12, atol=1e-12)
    # One sample after the step the filter is still behind the true force, and close to
    # the first-order response of the forces it heard; at the end it has settled on 40 N.
    true_after = float(heard[21 * 4 - 1][1] @ N)
    assert 20.0 < after_step < true_after
    assert float(sensor.filtered(np.zeros(3)) @ N) == pytest.approx(40.0, rel=1e-3)
