"""The contract every plant engine meets behind the one ``Plant`` front.

One suite, generated for every engine installed here (``vsc_force.plant.backends.
installed()``: the rigid contact compiled and reference, the compliant contact compiled
and reference, MuJoCo), as qpsolvers tests each of its solvers: states, forces, events,
reset, input checks and pickling for the campaigns' process pool. An engine added to the
registry is run through it without a new test.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from support.cases import UMS2_GRAVITY

from vsc_force.exceptions import FrozenParameter, InvalidInput
from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane
from vsc_force.plant import ContactDynamics, Plant, backends
from vsc_force.plant.events import EVENT_KINDS, ContactEvent
from vsc_force.plant.parameters import SampleForces

ENGINES = backends.installed()
WALL = Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])  # the UMS-2's wall, x - 0.3 y = 0
DT = 0.00125  # [s] the UMS-2 scenario's sample time
PATHS = {"compiled": "compiled", "reference": "numpy"}


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ums2", gravity=UMS2_GRAVITY)


def _plant(robot: Robot, label: str) -> Plant:
    keywords = dict(ENGINES[label])
    if keywords.get("contact") == "compliant":
        keywords.update(stiffness=2e4, damping=50.0)
    return Plant(robot, "tool", [WALL], 0.2, **keywords)


def _press(robot: Robot, q: np.ndarray, push: float = 20.0) -> np.ndarray:
    """τ = g + Jᵀ F, F pushing into the wall with ``push`` newtons [N m]."""
    n = WALL.normal / np.linalg.norm(WALL.normal)
    t = robot.terms(q, np.zeros(robot.nv), "tool")
    return t.g + t.J.T @ (push * n)


def _start(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    return plant.project(np.array([0.05, 0.1])), np.zeros(plant.nv)


def _run(plant: Plant, q, v, tau, samples: int = 40):
    out = []
    for k in range(samples):
        q, v = plant.advance(k * DT, q, v, tau, DT, 4)
        out.append((q, v))
    return out


@pytest.fixture(params=sorted(ENGINES))
def label(request) -> str:
    return request.param


def test_every_engine_of_the_registry_is_installed_here():
    assert {"rigid-reference", "compliant-reference"} <= set(ENGINES)


def test_what_it_is(robot, label):
    plant = _plant(robot, label)
    assert (plant.m, plant.nq, plant.nv) == (1, robot.nq, robot.nv)
    assert plant.contact == ("mujoco" if label == "mujoco" else label.split("-")[0])
    assert plant.engine == ("mujoco" if label == "mujoco" else "pinocchio")
    assert plant.path == PATHS.get(label.split("-")[-1], "mujoco")
    assert plant.measures_penetration == (plant.contact != "rigid")
    with pytest.raises(FrozenParameter):
        plant.friction = 0.5


def test_states(robot, label):
    """advance returns new finite (q, v) of the robot's sizes and keeps its inputs."""
    plant = _plant(robot, label)
    q0, v0 = _start(plant)
    tau = _press(robot, q0)
    saved = (q0.copy(), v0.copy(), tau.copy())
    q, v = plant.advance(0.0, q0, v0, tau, DT, 4)
    assert q.shape == (robot.nq,) and v.shape == (robot.nv,)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert q is not q0 and v is not v0
    for a, b in zip((q0, v0, tau), saved, strict=True):
        assert np.array_equal(a, b)
    # Pushed into the wall, the tool stays on it (within a compliant or soft contact's mm).
    for q_k, _ in _run(plant, q, v, tau):
        assert abs(float(WALL.value(robot.frame_position(q_k, "tool")))) < 2e-3


def test_forces(robot, label):
    """dynamics and sample agree, f = T F, and the loop's arrays are contiguous float64."""
    plant = _plant(robot, label)
    q, v = _start(plant)
    tau = _press(robot, q)
    q, v = _run(plant, q, v, tau, 80)[-1]  # settled on the wall
    n = WALL.normal / np.linalg.norm(WALL.normal)
    dyn = plant.dynamics(0.1, q, v, tau, T=n[None, :])
    assert isinstance(dyn, ContactDynamics)
    assert dyn.a.shape == (robot.nv,) and dyn.F.shape == (3,) and dyn.lam.shape == (1,)
    assert np.allclose(dyn.f, n @ dyn.F, rtol=1e-12, atol=1e-12)
    assert 0.5 * 20.0 < float(n @ dyn.F) < 2.0 * 20.0  # it reads the push
    s = plant.sample(0.1, q, v, tau)
    assert isinstance(s, SampleForces)
    for x in (s.F, s.phi, s.lam):
        assert x.dtype == np.float64 and x.flags.c_contiguous and x.ndim == 1
    assert np.allclose(s.F, dyn.F, rtol=1e-9, atol=1e-9)
    assert np.array_equal(np.asarray(s.active, bool), np.asarray(dyn.active, bool))


def test_events_and_reset(robot, label):
    """Started off the wall and pushed onto it: one touch-down; reset clears the events."""
    plant = _plant(robot, label)
    q_on, _ = _start(plant)
    n = WALL.normal / np.linalg.norm(WALL.normal)
    J = robot.terms(q_on, np.zeros(robot.nv), "tool").J  # 4 mm off the wall
    q_off = robot.integrate(q_on, -0.004 * np.linalg.pinv(J) @ n)
    assert float(WALL.value(robot.frame_position(q_off, "tool"))) < -1e-3
    plant.reset(q_off)
    assert not plant.active[0] and plant.events == []
    tau = _press(robot, q_on, 5.0)
    _run(plant, q_off, np.zeros(robot.nv), tau, 200)
    assert plant.events, "no touch-down within 0.25 s"
    event = plant.events[0]
    assert isinstance(event, ContactEvent) and event.kind in EVENT_KINDS
    assert event.kind == "touch-down" and 0.0 < event.time <= 200 * DT
    assert plant.active[0] == (plant.events[-1].kind == "touch-down")  # the last change
    plant.reset()
    assert plant.events == [] and plant.active.all()


def test_input_checks(robot, label):
    plant = _plant(robot, label)
    q, v = _start(plant)
    with pytest.raises(InvalidInput, match=r"tau \(nv = 2\)"):
        plant.advance(0.0, q, v, np.zeros(3), DT)
    with pytest.raises(InvalidInput, match="dt"):
        plant.advance(0.0, q, v, np.zeros(2), -DT)
    with pytest.raises(InvalidInput, match="q"):
        plant.dynamics(0.0, q[:1], v, np.zeros(2))
    if not plant.measures_penetration:
        with pytest.raises(InvalidInput, match="penetrat"):
            plant.penetration(q)
    else:
        depth = plant.penetration(q)
        assert depth.shape == (1,) and depth[0] >= 0.0


def test_pickled_and_copied_engines_run_the_same(robot, label):
    """A copy (the process pool pickles the experiment) runs bit-identically on its own."""
    plant = _plant(robot, label)
    q, v = _start(plant)
    tau = _press(robot, q)
    for twin in (pickle.loads(pickle.dumps(plant)), copy.deepcopy(plant)):
        assert twin.path == plant.path and twin.backend is not plant.backend
        plant.reset()
        twin.reset()
        a, b = _run(plant, q, v, tau, 20), _run(twin, q, v, tau, 20)
        for (qa, va), (qb, vb) in zip(a, b, strict=True):
            assert np.array_equal(qa, qb) and np.array_equal(va, vb)
        assert [e.time for e in plant.events] == [e.time for e in twin.events]
