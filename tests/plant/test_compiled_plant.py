"""The compiled plant (vsc_force.kernels.plant_stage) against the numpy path (plant.front).

The numpy path is the reference (tests/test_plant.py holds it to the equations); the
compiled one must give the same states, events and errors to round-off. The compiled
tests skip without numba; the fallback tests always run.
"""

import copy
import math
import os
import pickle
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from support.cases import wavy_heightfield_through

from vsc_force.exceptions import (
    FrozenParameter,
    InvalidInput,
    SimulationDiverged,
    VscForceError,
)
from vsc_force.kernels import plant_stage as plant_kernel
from vsc_force.kernels.jit import NO_JIT_VARIABLE, jit_available, jit_disabled_by_environment
from vsc_force.model.disturbances import CallableDisturbance, ConstantDisturbance, SineDisturbance
from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Cylinder, Ellipsoid, Plane, Sphere
from vsc_force.plant.front import Plant

SAMPLE = 0.00125
TOL = 1e-12
ROBOTS = {
    "panda": (dict(locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
              "panda_hand_tcp"),
    "ur5": ({}, "tool0"),
    "kinova": ({}, "j2s6s200_end_effector"),
    "ums2": (dict(gravity=[0.0, -9.8, 0.0]), "tool"),
}

needs_numba = pytest.mark.skipif(not jit_available()[0],
                                 reason=f"compiled plant unavailable: {jit_available()[1]}")


@pytest.fixture(autouse=True)
def _jit_allowed(monkeypatch):
    monkeypatch.delenv(NO_JIT_VARIABLE, raising=False)


@pytest.fixture(scope="module")
def robots():
    return {name: Robot.load(name, **kw) for name, (kw, _) in ROBOTS.items()}


def unit(rng):
    n = rng.normal(size=3)
    return n / np.linalg.norm(n)


def pair(robot, frame, surfaces, **kw):
    """The same plant twice: compiled and numpy."""
    fast = Plant(robot, frame, surfaces, jit=True, **kw)
    slow = Plant(robot, frame, surfaces, jit=False, **kw)
    assert fast.path == "compiled" and slow.path == "numpy" and slow.jit_reason == "jit=False"
    return fast, slow


def close(a, b, tol=TOL):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and float(np.max(np.abs(a - b), initial=0.0)) <= tol * max(
        1.0, float(np.max(np.abs(b), initial=0.0)))


def same_events(fast, slow):
    assert len(fast.events) == len(slow.events), (fast.events, slow.events)
    for e, f in zip(fast.events, slow.events, strict=True):
        assert (e.kind, e.constraint, e.time) == (f.kind, f.constraint, f.time)
        for name in ("force", "normal_speed", "impulse"):
            assert abs(getattr(e, name) - getattr(f, name)) <= 1e-9 * max(
                1.0, abs(getattr(f, name))), (e, f)
    assert np.array_equal(fast.active, slow.active)


def run_both(fast, slow, q, v, tau_of_t, samples, substeps=4, dt=SAMPLE, tol=TOL):
    """Advance both plants sample by sample, asserting the same state every sample."""
    qf, vf, qs, vs = q, v, q, v
    for k in range(samples):
        t = k * dt
        qf, vf = fast.advance(t, qf, vf, tau_of_t(t), dt, substeps)
        qs, vs = slow.advance(t, qs, vs, tau_of_t(t), dt, substeps)
        assert close(qf, qs, tol) and close(vf, vs, tol), (k, qf - qs, vf - vs)
    same_events(fast, slow)
    return qs, vs


def surfaces_through(kind, p, rng):
    n1, n2, n3 = unit(rng), unit(rng), unit(rng)
    if kind == "plane":
        return [Plane(p, n1)]
    if kind == "sphere":
        return [Sphere(p - 0.3 * n1, 0.3)]
    if kind == "cylinder":
        return [Cylinder(p + 0.25 * n1, np.cross(n1, n2), 0.25, side="inside")]
    if kind == "ellipsoid":  # an egg touched at a point off its axes
        R = pin.rpy.rpyToMatrix(rng.uniform(-3, 3, 3))
        axes = np.array([0.35, 0.2, 0.12])
        u = unit(rng)
        return [Ellipsoid(p - R @ (axes * u), axes, R)]
    if kind == "plane+ellipsoid":
        axes = np.array([0.3, 0.2, 0.25])
        return [Plane(p, n1), Ellipsoid(p + axes * n2, axes, side="inside")]
    if kind == "plane+sphere":
        return [Plane(p, n1), Sphere(p + 0.2 * n2, 0.2, side="inside")]
    if kind == "heightfield":  # a wavy grid through p (tests/support/cases.py)
        return list(wavy_heightfield_through(p, rng)[0])
    if kind == "plane+heightfield":
        return [Plane(p, n1), *wavy_heightfield_through(p, rng)[0]]
    if kind == "three":
        return [Plane(p, n1), Cylinder(p - 0.25 * n2, np.cross(n2, n3), 0.25), Plane(p, n3)]
    raise AssertionError(kind)


def pushing_start(robot, frame, kind, rng, push=30.0):
    """(surfaces, q, τ): a state on the surfaces and a torque pushing into each of them."""
    q0 = pin.integrate(robot.model, robot.neutral(), 0.4 * rng.normal(size=robot.nv))
    terms = robot.terms(q0, np.zeros(robot.nv), frame)
    surfaces = surfaces_through(kind, terms.p, rng)
    D = np.array([s.gradient(terms.p) for s in surfaces])
    tau = terms.g + terms.J.T @ D.T @ np.full(len(surfaces), push)
    return surfaces, q0, tau


# ---------------------------------------------------------------------------- agreement
ARM_CASES = [(name, kind) for name in ("panda", "ur5", "kinova")
             for kind in ("plane", "sphere", "cylinder", "ellipsoid")]
ARM_CASES += [("panda", "plane+sphere"), ("ur5", "three"), ("kinova", "plane+sphere"),
              ("ur5", "plane+ellipsoid"), ("panda", "heightfield"), ("ur5", "heightfield"),
              ("kinova", "plane+heightfield")]


@needs_numba
@pytest.mark.parametrize(("name", "kind"), ARM_CASES)
@pytest.mark.parametrize("mu", [0.0, 0.3])
@pytest.mark.parametrize("unilateral", [True, False])
def test_runs_agree_on_arms(robots, name, kind, mu, unilateral):
    robot, frame = robots[name], ROBOTS[name][1]
    rng = np.random.default_rng(zlib.crc32(f"{name}-{kind}-{mu}-{unilateral}".encode()))
    surfaces, q0, tau = pushing_start(robot, frame, kind, rng)
    dist = SineDisturbance(rng.uniform(-2, 2, size=robot.nv), 0.5)
    fast, slow = pair(robot, frame, surfaces, friction=mu, disturbance=dist,
                      unilateral=unilateral, sliding_regularization=0.01)
    q = slow.project(q0)
    v = slow.consistent_velocity(q, 0.1 * rng.normal(size=robot.nv))
    run_both(fast, slow, q, v, lambda t: tau, 25)


@needs_numba
@pytest.mark.parametrize("dist", ["none", "constant", "sine", "sine-per-joint", "callable"])
@pytest.mark.parametrize("mu", [0.0, 0.2])
def test_runs_agree_on_the_ums2_wall(robots, dist, mu):
    """The paper's setup over 0.5 s, with every kind of disturbance."""
    robot = robots["ums2"]
    disturbance = {
        "none": None,
        "constant": ConstantDisturbance([3.0, -2.0]),
        "sine": SineDisturbance([10.0, 10.0], 0.5),
        "sine-per-joint": SineDisturbance([10.0, 5.0], [0.5, 1.5], phase=[0.0, 0.4]),
        "callable": CallableDisturbance(lambda t: [math.cos(t), 2 * math.sin(3 * t)], 2),
    }[dist]
    fast, slow = pair(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], friction=mu,
                      disturbance=disturbance)
    assert fast.backend.kernel.python_disturbance == (dist == "callable")
    q = slow.project(np.array([0.0, 0.0]))
    v = slow.consistent_velocity(q, np.array([0.2, 0.06]))
    run_both(fast, slow, q, v,
             lambda t: np.array([196.0 + 30 * math.sin(0.5 * math.pi * t), 30.0]), 400)


@needs_numba
@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "ums2"])
def test_one_substep_agrees_from_random_states(robots, name):
    """Single substeps from random states near the surfaces, bilateral, with pulls and
    large friction: every branch of the solve (k = 1, 2, 3, the sign search)."""
    robot, frame = robots[name], ROBOTS[name][1]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    kinds = ["plane"] if name == "ums2" else ["plane", "sphere", "plane+sphere", "three"]
    checked = 0
    for trial in range(40):
        kind = kinds[trial % len(kinds)]
        q0 = pin.integrate(robot.model, robot.neutral(), 0.5 * rng.normal(size=robot.nv))
        p = robot.frame_position(q0, frame)
        surfaces = ([Plane(p + np.array([1e-4, 0.0, 0.0]), [1.0, -0.3, 0.0])] if name == "ums2"
                    else surfaces_through(kind, p + 1e-4 * unit(rng), rng))
        mu = [0.0, 0.5, 1.5][trial % 3]
        fast, slow = pair(robot, frame, surfaces, friction=mu, unilateral=False,
                          disturbance=SineDisturbance(rng.normal(size=robot.nv), 1.0))
        v = rng.normal(size=robot.nv)
        tau = rng.normal(scale=20.0, size=robot.nv)
        try:
            expected = slow.advance(0.3, q0, v, tau, 1e-4, 1)
        except SimulationDiverged:
            with pytest.raises(SimulationDiverged):
                fast.advance(0.3, q0, v, tau, 1e-4, 1)
            continue
        got = fast.advance(0.3, q0, v, tau, 1e-4, 1)
        assert close(got[0], expected[0]) and close(got[1], expected[1]), \
            (trial, kind, mu, got[1] - expected[1])
        checked += 1
    assert checked >= 30


@needs_numba
@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "ums2"])
@pytest.mark.parametrize("dist", ["sine", "callable"])
def test_advance_after_sample_reuses_its_evaluation(robots, name, dist, monkeypatch):
    """The loop's reading (sample at t, q, v under the old τ) then advance under the new τ:
    stage 0 shifts the reading's ABA (affine in τ) instead of calling pin.aba again, and the
    states equal the numpy path's to round-off. A Python disturbance, or another state,
    takes the full ABA."""
    robot, frame = robots[name], ROBOTS[name][1]
    rng = np.random.default_rng(zlib.crc32(f"reuse-{name}-{dist}".encode()))
    surfaces, q0, tau = pushing_start(robot, frame, "plane" if name == "ums2" else "sphere",
                                      rng)
    amp = rng.normal(size=robot.nv)
    disturbance = (SineDisturbance(amp, 1.3) if dist == "sine" else
                   CallableDisturbance(lambda t: amp * math.cos(t), robot.nv))
    fast, slow = pair(robot, frame, surfaces, friction=0.3, disturbance=disturbance,
                      sliding_regularization=0.01)
    q = slow.project(q0)
    v = slow.consistent_velocity(q, 0.1 * rng.normal(size=robot.nv))
    calls = []
    aba = pin.aba
    monkeypatch.setattr(pin, "aba", lambda *a: calls.append(1) or aba(*a))
    t = 0.37
    for trial in range(3):
        old_tau = tau + rng.normal(scale=5.0, size=robot.nv)
        fast.sample(t, q, v, old_tau)
        calls.clear()
        other = q.copy() if trial == 2 else q  # trial 2: the sample was of another array
        got = fast.advance(t, other, v, tau, SAMPLE, 4)
        n_fast = len(calls)
        expected = slow.advance(t, q, v, tau, SAMPLE, 4)
        assert close(got[0], expected[0]) and close(got[1], expected[1]), (trial, got[1] -
                                                                            expected[1])
        reused = dist == "sine" and trial < 2
        assert n_fast == 16 - reused, (trial, n_fast)
        q, v, t = got[0], got[1], t + SAMPLE


@needs_numba
@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "ums2"])
def test_dynamics_agree(robots, name):
    """Plant.dynamics: every field, with the plant's set (released or not) or a given one."""
    robot, frame = robots[name], ROBOTS[name][1]
    rng = np.random.default_rng(zlib.crc32(f"dynamics-{name}".encode()))
    kinds = ["plane"] if name == "ums2" else ["plane", "sphere", "plane+sphere", "three"]
    fields = ("a", "lam", "F", "f", "phi", "phi_dot", "phi_ddot")
    for trial in range(24):
        kind = kinds[trial % len(kinds)]
        q = pin.integrate(robot.model, robot.neutral(), 0.5 * rng.normal(size=robot.nv))
        p = robot.frame_position(q, frame)
        surfaces = ([Plane(p + np.array([1e-4, 0.0, 0.0]), [1.0, -0.3, 0.0])]
                    if name == "ums2" else surfaces_through(kind, p + 1e-4 * unit(rng), rng))
        fast, slow = pair(robot, frame, surfaces, friction=[0.0, 0.5, 1.5][trial % 3],
                          unilateral=trial % 2 == 0,
                          disturbance=SineDisturbance(rng.normal(size=robot.nv), 1.0))
        m = len(surfaces)
        v = rng.normal(size=robot.nv)
        tau = rng.normal(scale=20.0, size=robot.nv)
        T = rng.normal(size=(m, 3))
        active = None if trial % 4 < 2 else rng.uniform(size=m) < 0.7
        got = fast.dynamics(0.4, q, v, tau, T=T, active=active)
        expected = slow.dynamics(0.4, q, v, tau, T=T, active=active)
        assert np.array_equal(got.active, expected.active)
        for field in fields:
            assert close(getattr(got, field), getattr(expected, field)), (trial, field)
        # The residual is Φ̈ minus its target: round-off of the size of Φ̈'s terms.
        scale = max(1.0, np.abs(expected.phi_ddot).max(), np.abs(expected.a).max())
        assert np.abs(got.residual - expected.residual).max() <= TOL * scale
    # Errors: a rank-deficient D J, a sphere's centre.
    for surfaces, error in (([Plane(p, [1.0, 0.0, 0.0]), Plane(p, [2.0, 0.0, 0.0])],
                             "lost rank"),
                            ([Sphere(p, 0.2)], "not differentiable at the centre")):
        messages = []
        for plant in pair(robot, frame, surfaces):
            with pytest.raises(VscForceError) as err:
                plant.dynamics(0.0, q, v, tau)
            messages.append((type(err.value), str(err.value)))
        assert messages[0] == messages[1] and error in messages[0][1]


@needs_numba
def test_kinematics_match_pinocchio(robots):
    """p, J, p̈_free from the ABA's buffers equal Pinocchio's frame quantities."""
    from vsc_force.kernels import plant_solve
    from vsc_force.kernels.plant_layout import F_ACC, F_P, F_PDOT, O_J

    rng = np.random.default_rng(17)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for name, (_, frame) in ROBOTS.items():
        robot = robots[name]
        model, fid = robot.model, robot.frame_id(frame)
        data = model.createData()
        for _ in range(5):
            q = pin.integrate(model, robot.neutral(), rng.normal(size=robot.nv))
            v, tau = rng.normal(size=robot.nv), rng.normal(size=robot.nv)
            p = robot.frame_position(q, frame)
            plant = Plant(robot, frame, [Plane(p, [1.0, 0.0, 0.0])], jit=True,
                          unilateral=False)
            K = plant.backend.kernel
            plant.advance(0.0, q, v, tau, 1e-4, 1)  # leaves the last stage's buffers
            q4, v4 = K.qb.copy(), K.vb.copy()  # the next substep's first stage inputs
            pin.aba(model, plant.backend.world.data, q4, v4, tau, pin.Convention.WORLD)
            code = plant_solve.contact(K.ptrs, K.fw, K.iw, v4)
            assert code == 0
            a = pin.aba(model, data, q4, v4, tau)
            pin.forwardKinematics(model, data, q4, v4, a)
            pin.updateFramePlacement(model, data, fid)
            J = pin.computeFrameJacobian(model, data, q4, fid, lwa)[:3]
            acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear
            nv, o = robot.nv, int(K.iw[O_J])
            assert close(K.fw[F_P:F_P + 3], data.oMf[fid].translation)
            assert close(K.fw[o:o + 3 * nv].reshape(3, nv), J)
            assert close(K.fw[F_PDOT:F_PDOT + 3], J @ v4)
            assert close(K.fw[F_ACC:F_ACC + 3], acc, 1e-11)


@needs_numba
def test_integration_matches_pin_integrate(robots):
    from vsc_force.kernels.rk4 import integrate as _integrate

    rng = np.random.default_rng(4)
    for name, (_, frame) in ROBOTS.items():
        robot = robots[name]
        plant = Plant(robot, frame, [Plane([0, 0, 0], [0, 0, 1.0])], jit=True)
        K = plant.backend.kernel
        for _ in range(20):
            q = pin.integrate(robot.model, robot.neutral(), rng.normal(size=robot.nv))
            dq = rng.normal(scale=0.3, size=robot.nv)
            out = np.zeros(robot.nq)
            _integrate(K.fw, K.iw, q, dq, out)
            np.testing.assert_array_equal(out, pin.integrate(robot.model, q, dq))


@needs_numba
def test_dependent_rows_project_like_pinv():
    from vsc_force.kernels import primitives

    primitives.ensure_compiled()

    rng = np.random.default_rng(8)
    for _ in range(20):
        a, b, pdot = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        for D in (np.array([a, 2.0 * a]), np.array([a, b, a - 3.0 * b]),
                  np.array([a, -a, 0.5 * a])):
            vt = np.zeros(3)
            primitives.tangential_velocity(D, np.arange(len(D)), len(D), pdot, np.zeros((3, 3)),
                                           vt)
            ref = pdot - np.linalg.pinv(D) @ (D @ pdot)
            np.testing.assert_allclose(vt, ref, atol=1e-12)


# ---------------------------------------------------------------------------- events
def lift_off_setup(robot, jit):
    dist = SineDisturbance([0.0, 40.0], frequency=0.5)
    plant = Plant(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], disturbance=dist,
                  jit=jit)
    return plant, plant.project(np.array([0.0, 0.0]))


@needs_numba
def test_lift_off_and_touch_down_agree(robots):
    robot = robots["ums2"]
    (fast, q), (slow, _) = lift_off_setup(robot, True), lift_off_setup(robot, False)
    run_both(fast, slow, q, np.zeros(2), lambda t: np.array([196.0, 20.0]), 1600)
    assert [e.kind for e in fast.events] == ["lift-off", "touch-down"]


@needs_numba
def test_drop_onto_a_surface_agrees(robots):
    robot, frame = robots["ur5"], ROBOTS["ur5"][1]
    model = robot.model
    rng = np.random.default_rng(9)
    q = pin.integrate(model, robot.neutral(), 0.3 * rng.normal(size=robot.nv))
    p = robot.frame_position(q, frame)
    fast, slow = pair(robot, frame, [Plane(p - [0, 0, 0.005], [0.0, 0.0, -1.0])],
                      friction=0.2)
    fast.reset(q)
    slow.reset(q)
    J = pin.computeFrameJacobian(model, robot.data, q, robot.frame_id(frame),
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    tau = pin.computeGeneralizedGravity(model, robot.data, q) + J.T @ [0, 0, -10.0]
    run_both(fast, slow, q, np.zeros(robot.nv), lambda t: tau, 200, tol=1e-10)
    assert [e.kind for e in fast.events] == ["touch-down"]


@needs_numba
def test_errors_agree(robots):
    robot = robots["ums2"]
    # The contact point at a sphere's centre: "the plant failed".
    for unilateral in (True, False):
        fast, slow = pair(robot, "tool", [Sphere([0.1, 0.2, 0.0], 0.3)],
                          unilateral=unilateral)
        messages = []
        for plant in (fast, slow):
            with pytest.raises(SimulationDiverged) as err:
                plant.advance(0.0, np.array([0.2, 0.1]), np.zeros(2), np.zeros(2), SAMPLE)
            messages.append(str(err.value))
            assert np.array_equal(err.value.last_state[1], [0.2, 0.1])
        assert messages[0] == messages[1] and "not differentiable at the centre" in messages[0]
    # |φ| > max_residual at the start of a substep (1 cm off), and only on the returned
    # state (leaving the wall at 3 m/s for 0.5 ms).
    fast, slow = pair(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], unilateral=False)
    for q, v, dt, when in ((np.array([0.0, 0.01]), np.zeros(2), SAMPLE, 0.1),
                           (np.zeros(2), np.array([0.0, 3.0]), 0.0005, 0.1005)):
        outcomes = []
        for plant in (fast, slow):
            with pytest.raises(SimulationDiverged) as err:
                plant.advance(0.1, q, v, np.array([196.0, 0.0]), dt, 1)
            outcomes.append((str(err.value), err.value.time))
        assert outcomes[0] == outcomes[1], outcomes
        assert "max_residual" in outcomes[0][0] and outcomes[0][1] == pytest.approx(when)
    # A non-finite state.
    outcomes = []
    for plant in (fast, slow):
        with pytest.raises(SimulationDiverged, match="non-finite") as err:
            plant.advance(0.0, np.zeros(2), np.zeros(2), np.array([1e300, 1e300]), 1e10, 1)
        outcomes.append(str(err.value))
    assert outcomes[0] == outcomes[1]


# ---------------------------------------------------------------------------- the interface
@needs_numba
def test_inputs_of_any_float_form_give_the_same_result(robots):
    robot = robots["ums2"]
    plant = Plant(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], friction=0.2,
                  unilateral=False)
    q, v, tau = np.array([0.1, 0.03]), np.array([0.2, 0.06]), np.array([196.0, 30.0])
    expected = plant.advance(0.0, q, v, tau, SAMPLE, 4)
    frozen = q.copy()
    frozen.flags.writeable = False
    strided = np.array([[0.1, 9.0], [0.03, 9.0]])[:, 0]
    for qi, vi, taui in ((q.tolist(), v.tolist(), tau.tolist()), (frozen, v, tau),
                         (strided, v, tau), (q, v, np.array([196, 30]))):
        got = plant.advance(0, qi, vi, taui, SAMPLE, np.int64(4))
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
    with pytest.raises(InvalidInput, match="shape"):
        plant.advance(0.0, q[None, :], v, tau, SAMPLE)
    with pytest.raises(InvalidInput, match="finite"):
        plant.advance(0.0, q, v, np.array([np.nan, 0.0]), SAMPLE)


@needs_numba
def test_results_are_fresh_arrays_and_plants_share_nothing(robots):
    robot, frame = robots["panda"], ROBOTS["panda"][1]
    rng = np.random.default_rng(2)
    surfaces, q0, tau = pushing_start(robot, frame, "plane", rng)
    a = Plant(robot, frame, surfaces, friction=0.2, jit=True)
    b = Plant(robot, frame, surfaces, friction=0.2, jit=True)
    q = a.project(q0)
    v = a.consistent_velocity(q, 0.2 * rng.normal(size=robot.nv))
    qa, va = a.advance(0.0, q, v, tau, SAMPLE, 4)
    kept = (qa.copy(), va.copy())
    qb, vb = b.advance(0.0, q, v, tau, SAMPLE, 4)  # interleaved with another plant
    a.advance(SAMPLE, qa, va, tau, SAMPLE, 4)
    np.testing.assert_array_equal(qa, kept[0])  # not overwritten by later samples
    np.testing.assert_array_equal(va, kept[1])
    np.testing.assert_array_equal(qb, kept[0])
    np.testing.assert_array_equal(vb, kept[1])


@needs_numba
def test_copies_have_their_own_buffers(robots):
    robot = robots["ums2"]
    plant = Plant(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], friction=0.2,
                  jit=True)
    q, v, tau = np.array([0.1, 0.03]), np.array([0.2, 0.06]), np.array([196.0, 30.0])
    expected = plant.advance(0.0, q, v, tau, SAMPLE, 4)
    for other in (copy.deepcopy(plant), pickle.loads(pickle.dumps(plant))):
        assert other.path == "compiled"
        assert not np.any(np.isin(other.backend.kernel.ptrs[:9], plant.backend.kernel.ptrs[:9]))
        got = other.advance(0.0, q, v, tau, SAMPLE, 4)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
        del other
    np.testing.assert_array_equal(plant.advance(0.0, q, v, tau, SAMPLE, 4)[1], expected[1])


@needs_numba
def test_parameters_are_frozen_on_both_paths(robots):
    """Assigning a parameter after construction raises on both paths (a new world is a
    new Plant), and a plant built with other parameters uses them on both paths."""
    robot = robots["ums2"]
    fast, slow = pair(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])])
    for plant in (fast, slow):
        for name, value in (("friction", 0.4), ("unilateral", False),
                            ("baumgarte_frequency", 10.0), ("sliding_regularization", 0.01)):
            with pytest.raises(FrozenParameter, match=name):
                setattr(plant, name, value)
        assert plant.friction == 0.0 and plant.unilateral
    fast, slow = pair(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], friction=0.4,
                      sliding_regularization=0.01)
    q = slow.project(np.array([0.0, 0.0]))
    v = slow.consistent_velocity(q, np.array([0.2, 0.06]))
    _, vf = run_both(fast, slow, q, v, lambda t: np.array([196.0, 30.0]), 50)
    free = Plant(robot, "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], jit=False)
    t, qn, vn = 0.0, q, v
    for _ in range(50):
        qn, vn = free.advance(t, qn, vn, np.array([196.0, 30.0]), SAMPLE, 4)
        t += SAMPLE
    assert not close(vf, vn, 1e-3)  # friction did act


def test_unsupported_models_and_surfaces_take_the_numpy_path(robots):
    robot = robots["ums2"]

    class Bumpy(Plane):
        pass

    plant = Plant(robot, "tool", [Bumpy([0, 0, 0], [1.0, -0.3, 0.0])])
    assert plant.path == "numpy"
    if jit_available()[0]:
        assert "Bumpy" in plant.jit_reason
        with pytest.raises(InvalidInput, match="Bumpy"):
            Plant(robot, "tool", [Bumpy([0, 0, 0], [1.0, -0.3, 0.0])], jit=True)
    free_flyer = pin.buildSampleModelHumanoidRandom()
    reason = plant_kernel.unsupported(free_flyer, [Plane([0, 0, 0], [0, 0, 1.0])], None)
    assert "JointModelFreeFlyer" in reason
    with pytest.raises(InvalidInput, match="jit"):
        Plant(robot, "tool", [Plane([0, 0, 0], [1.0, 0.0, 0.0])], jit="yes")


def test_environment_variable_selects_the_numpy_path(robots, monkeypatch):
    monkeypatch.setenv(NO_JIT_VARIABLE, "1")
    plant = Plant(robots["ums2"], "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])])
    assert plant.path == "numpy" and NO_JIT_VARIABLE in plant.jit_reason
    with pytest.raises(InvalidInput, match=NO_JIT_VARIABLE):
        Plant(robots["ums2"], "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])], jit=True)
    for value in ("0", "false", "no", ""):
        monkeypatch.setenv(NO_JIT_VARIABLE, value)
        assert not jit_disabled_by_environment()


def test_numba_not_importable_selects_the_numpy_path(robots, monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # what a missing package looks like
    ok, reason = jit_available()
    assert not ok and "numba is not installed" in reason
    plant = Plant(robots["ums2"], "tool", [Plane([0, 0, 0], [1.0, -0.3, 0.0])])
    assert plant.path == "numpy" and "numba" in plant.jit_reason


def test_package_imports_and_runs_the_plant_without_numba():
    script = textwrap.dedent("""
        import sys
        sys.modules["numba"] = None
        import numpy as np
        import vsc_force as vf
        from vsc_force.plant.front import Plant
        robot = vf.Robot.load("ums2", gravity=[0, -9.8, 0])
        plant = Plant(robot, "tool", [vf.Plane([0, 0, 0], [1.0, -0.3, 0.0])], friction=0.2)
        assert plant.path == "numpy", plant.jit_reason
        q, v = plant.project(np.zeros(2)), np.array([0.2, 0.06])
        for k in range(10):
            q, v = plant.advance(k * 0.00125, q, v, np.array([196.0, 30.0]), 0.00125, 4)
        assert np.all(np.isfinite(v)) and sys.modules["numba"] is None
        print("ok", plant.jit_reason)
    """)
    env = {k: v for k, v in os.environ.items() if k != NO_JIT_VARIABLE}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, cwd=Path(__file__).parent, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok numba is not installed")
