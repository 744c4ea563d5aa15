"""Tests of the true constrained robot (vsc_force.plant.front)."""

import copy
import dataclasses
import functools
import math
import pickle
import zlib

import numpy as np
import pinocchio as pin
import pytest
from support.cases import backend_params

from vsc_force.exceptions import (
    FrozenParameter,
    InvalidInput,
    ProjectionFailed,
    SimulationDiverged,
    UnknownFrame,
    VscForceError,
)
from vsc_force.model.coordinates import ConstraintCoordinates, JointCoordinate, PositionCoordinate
from vsc_force.model.disturbances import ConstantDisturbance, SineDisturbance
from vsc_force.model.forces import interaction_matrix, sliding_direction
from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Cylinder, Plane, Sphere, SurfaceStack
from vsc_force.plant import Plant, PlantParameters
from vsc_force.plant import backends as plant_backends
from vsc_force.plant.contact_geometry import ContactGeometry, tangential_velocity
from vsc_force.plant.events import LIFT_OFF, TOUCH_DOWN, ContactEvent
from vsc_force.plant.parameters import (
    DEFAULT_BAUMGARTE_DAMPING,
    DEFAULT_BAUMGARTE_FREQUENCY,
    DEFAULT_STEP,
    ContactDynamics,
)

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
SAMPLE = 0.00125  # the paper's sample time [s]
ZETA, OMEGA = DEFAULT_BAUMGARTE_DAMPING, DEFAULT_BAUMGARTE_FREQUENCY
V_REG = 1e-4

ROBOTS = {
    "panda": (dict(locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
              "panda_hand_tcp"),
    "ur5": ({}, "tool0"),
    "kinova": ({}, "j2s6s200_end_effector"),
}


@pytest.fixture(scope="module")
def ums2():
    return Robot.load("ums2", gravity=[0.0, -9.8, 0.0])


@pytest.fixture(scope="module")
def robots():
    return {name: Robot.load(name, **kw) for name, (kw, _) in ROBOTS.items()}


def random_q(robot, rng, scale=0.4):
    return pin.integrate(robot.model, robot.neutral(), scale * rng.normal(size=robot.nv))


def unit(rng):
    n = rng.normal(size=3)
    return n / np.linalg.norm(n)


def wall(alpha=0.3):
    """The paper's surface x - α y = 0 (Eq. 42), material at x > α y."""
    return Plane([0.0, 0.0, 0.0], [1.0, -alpha, 0.0])


def run(plant, q, v, tau_of_t, duration, dt=SAMPLE, substeps=4, t0=0.0, each=None):
    """Advance sample by sample; ``each(t, q, v)`` is called after every sample."""
    t = t0
    for _ in range(round(duration / dt)):
        q, v = plant.advance(t, q, v, tau_of_t(t), dt, substeps)
        t += dt
        if each is not None:
            each(t, q, v)
    return t, q, v



@pytest.fixture
def make_plant(plant_backend):
    """Plant(...) on each installed engine in turn (conftest.plant_backend)."""
    return functools.partial(Plant, backend=plant_backend)

# ---------------------------------------------------------------------- UMS-2 closed form
def ums2_closed_form(y, x, yd, xd, tau, fbar, alpha, mu):
    """q̈ = [ÿ, ẍ] and λ of the UMS-2 on x - α y = 0, derived by hand.

    M = diag(20, 10), g = [196, 0], q = [y, x], p = [x, y, 0], J^T F = [F_y, F_x].
    Eq. (44): L = [1 + α μ σ s, -α + μ σ s] with σ = sgn(α ẋ + ẏ) above the sliding
    regularization and (α ẋ + ẏ) / (√(1+α²) v_reg) below it, s = sgn λ.
    Baumgarte: ẍ - α ÿ = β = -2ζω (ẋ - α ẏ) - ω² (x - α y).
    Rows: 20 ÿ + 196 + F_y + f̄1 = τ1 and 10 ẍ + F_x + f̄2 = τ2, so
    λ = [(τ2 - f̄2)/10 - α (τ1 - 196 - f̄1)/20 - β] / (L_x/10 - α L_y/20).
    """
    beta = -2 * ZETA * OMEGA * (xd - alpha * yd) - OMEGA**2 * (x - alpha * y)
    slide = alpha * xd + yd
    sigma = slide / max(abs(slide), math.sqrt(1 + alpha**2) * V_REG)
    out = None
    for s in (1.0, -1.0):
        Lx, Ly = 1 + alpha * mu * sigma * s, -alpha + mu * sigma * s
        lam = (((tau[1] - fbar[1]) / 10 - alpha * (tau[0] - 196 - fbar[0]) / 20 - beta)
               / (Lx / 10 - alpha * Ly / 20))
        ydd = (tau[0] - 196 - fbar[0] - Ly * lam) / 20
        xdd = (tau[1] - fbar[1] - Lx * lam) / 10
        out = np.array([ydd, xdd]), lam, np.array([Lx * lam, Ly * lam, 0.0])
        if lam >= 0 or mu == 0:
            break
    return out


@pytest.mark.parametrize("mu", [0.0, 0.2, 0.7])
@pytest.mark.parametrize("regime", ["sliding", "regularized"])
def test_ums2_matches_hand_derived_closed_form(ums2, mu, regime, make_plant):
    rng = np.random.default_rng(11)
    alpha = 0.3
    dist = SineDisturbance([10.0, 10.0], frequency=0.5)
    plant = make_plant(ums2, "tool", [wall(alpha)], friction=mu, disturbance=dist,
                  unilateral=False)
    assert plant.m == 1 and plant.nv == 2
    speed = 0.5 if regime == "sliding" else 0.3 * V_REG
    for _ in range(25):
        y = rng.uniform(-0.5, 0.5)
        x = alpha * y + rng.uniform(-1e-3, 1e-3)
        yd = speed * rng.normal()
        xd = alpha * yd + rng.uniform(-1e-3, 1e-3) * speed
        tau = np.array([196.0, 0.0]) + rng.uniform(-60, 60, size=2)
        t = rng.uniform(0, 4)
        q, v = np.array([y, x]), np.array([yd, xd])
        a, lam, F = ums2_closed_form(y, x, yd, xd, tau, dist(t), alpha, mu)
        d = plant.dynamics(t, q, v, tau, T=[[1.0, 0.0, 0.0]])
        assert isinstance(d, ContactDynamics)
        np.testing.assert_allclose(d.a, a, rtol=0, atol=1e-10 * max(1, np.abs(a).max()))
        assert abs(d.lam[0] - lam) <= 1e-10 * max(1, abs(lam))
        np.testing.assert_allclose(d.F, F, rtol=0, atol=1e-10 * max(1, abs(lam)))
        assert abs(d.f[0] - F[0]) <= 1e-10 * max(1, abs(lam))  # f = F_x, T = [1 0]
        np.testing.assert_allclose(d.phi, [x - alpha * y], atol=1e-15)
        np.testing.assert_allclose(d.phi_dot, [xd - alpha * yd], atol=1e-15)
        assert abs(d.residual[0]) < 1e-9


def test_ums2_eq44_literally_when_sliding(ums2, make_plant):
    """Above the regularization, L is exactly Eq. (44) with sgn(ẏ) on the surface."""
    alpha, mu = 0.3, 0.2
    plant = make_plant(ums2, "tool", [wall(alpha)], friction=mu)
    for yd in (0.4, -0.4):
        q, v = np.array([0.1, 0.03]), np.array([yd, alpha * yd])
        d = plant.dynamics(0.0, q, v, np.array([196.0, 40.0]))
        L = np.array([1 + alpha * mu * np.sign(yd), -alpha + mu * np.sign(yd), 0.0])
        np.testing.assert_allclose(d.F, L * d.lam[0], rtol=1e-13)
        # Friction on the environment points along the sliding velocity.
        assert (d.F - d.lam[0] * np.array([1, -alpha, 0])) @ [alpha * yd, yd, 0] > 0


def test_frictionless_is_exactly_normal(robots, make_plant):
    rng = np.random.default_rng(3)
    robot = robots["panda"]
    q, v = random_q(robot, rng), rng.normal(size=robot.nv)
    p = robot.frame_position(q, "panda_hand_tcp")
    n = unit(rng)
    plant = make_plant(robot, "panda_hand_tcp", [Plane(p, n)], friction=0.0)
    d = plant.dynamics(0.0, q, v, rng.normal(size=robot.nv), active=[True])
    assert np.array_equal(d.F, n * d.lam[0])


# ---------------------------------------------------------------------- general robots
def surfaces_through(kind, p, rng):
    """Surfaces of the given kind through the point p (so Φ(p) = 0)."""
    n1, n2, n3 = unit(rng), unit(rng), unit(rng)
    if kind == "plane":
        return [Plane(p, n1)]
    if kind == "sphere":
        return [Sphere(p - 0.3 * n1, 0.3)]
    if kind == "plane+sphere":
        return [Plane(p, n1), Sphere(p + 0.2 * n2, 0.2, side="inside")]
    if kind == "three":
        return [Plane(p, n1), Cylinder(p - 0.25 * n2, np.cross(n2, n3), 0.25), Plane(p, n3)]
    raise AssertionError(kind)


CASES = [(name, kind) for name in ROBOTS for kind in ("plane", "sphere")]
CASES += [("panda", "plane+sphere"), ("ur5", "three")]


@pytest.mark.parametrize(("name", "kind"), CASES)
@pytest.mark.parametrize("mu", [0.0, 0.4])
def test_equation_of_motion_and_constraint_acceleration(robots, name, kind, mu, make_plant):
    robot, frame = robots[name], ROBOTS[name][1]
    rng = np.random.default_rng(zlib.crc32(f"{name}-{kind}-{mu}".encode()))
    data = robot.model.createData()
    checked = 0
    while checked < 4:
        q, v = random_q(robot, rng), 0.5 * rng.normal(size=robot.nv)
        terms = robot.terms(q, v, frame)
        surfaces = surfaces_through(kind, terms.p, rng)
        dist = SineDisturbance(rng.uniform(-5, 5, size=robot.nv), 0.5)
        plant = make_plant(robot, frame, surfaces, friction=mu, disturbance=dist,
                      unilateral=False)
        # In contact: Φ = 0 and Φ̇ small (not zero, to exercise the Baumgarte terms).
        v = plant.consistent_velocity(q, v) + 1e-3 * rng.normal(size=robot.nv)
        terms = robot.terms(q, v, frame)
        D = SurfaceStack(surfaces).jacobian(terms.p)
        A = D @ terms.J
        L = interaction_matrix(D, terms.J @ v, mu, V_REG)
        if np.linalg.cond(A @ np.linalg.solve(terms.M, terms.J.T @ L)) > 20:
            continue  # near a contact singularity the (frictional) problem is ill-posed
        checked += 1
        # τ = g + Jᵀ Dᵀ c gives λ ≈ c + (a term independent of c): with a large c every
        # λ_i > 0, so that s = sgn λ = +1 and L does not depend on a sign choice.
        push = terms.J.T @ D.T @ np.full(len(surfaces), 3000.0)
        tau = terms.g + push + rng.uniform(-20, 20, size=robot.nv)
        t = rng.uniform(0, 3)
        T = np.eye(3)[: plant.m]
        d = plant.dynamics(t, q, v, tau, T=T)
        # Eq. (1): M q̈ + C v + g + Jᵀ F + f̄ = τ.
        lhs = terms.M @ d.a + terms.nle + terms.J.T @ d.F + dist(t)
        scale = (np.linalg.norm(terms.M @ d.a) + np.linalg.norm(terms.nle)
                 + np.linalg.norm(terms.J.T @ d.F) + np.linalg.norm(tau))
        assert np.linalg.norm(lhs - tau) <= 1e-9 * scale
        # F = L λ (Eq. 3) with the foundation's interaction matrix.
        stack = SurfaceStack(surfaces)
        D = stack.jacobian(terms.p)
        pdot = terms.J @ v
        assert np.all(d.lam > 0)
        L = interaction_matrix(D, pdot, mu, V_REG)
        np.testing.assert_allclose(d.F, L @ d.lam, rtol=0,
                                   atol=1e-9 * max(1, np.abs(d.lam).max()))
        np.testing.assert_allclose(d.f, T @ d.F, rtol=1e-14, atol=1e-14)
        # Φ̈ from Pinocchio's classical acceleration equals the Baumgarte target.
        pin.forwardKinematics(robot.model, data, q, v, d.a)
        fid = robot.frame_id(frame)
        pin.updateFramePlacement(robot.model, data, fid)
        pddot = pin.getFrameClassicalAcceleration(robot.model, data, fid, LWA).linear
        phi = stack.value(terms.p)
        phi_dot = D @ pdot
        phi_ddot = D @ pddot + np.einsum("i,kij,j->k", pdot, stack.hessians(terms.p), pdot)
        target = -2 * ZETA * OMEGA * phi_dot - OMEGA**2 * phi
        size = max(1.0, np.abs(D @ pddot).max(), np.abs(target).max())
        assert np.abs(phi_ddot - target).max() <= 1e-9 * size
        np.testing.assert_allclose(d.phi_ddot, phi_ddot, atol=1e-9 * size)
        assert np.abs(d.residual).max() <= 1e-9 * size
        assert d.active.all()


def test_contact_geometry_matches_surface_stack():
    rng = np.random.default_rng(5)

    class Bumpy(Plane):  # a subclass takes the generic path
        pass

    for _ in range(20):
        p, pdot = rng.normal(size=3), rng.normal(size=3)
        surfaces = [Plane(rng.normal(size=3), rng.normal(size=3)),
                    Sphere(rng.normal(size=3), 0.7, side="inside"),
                    Sphere(rng.normal(size=3), 0.5),
                    Cylinder(rng.normal(size=3), rng.normal(size=3), 0.4),
                    Cylinder(rng.normal(size=3), rng.normal(size=3), 0.4, side="inside"),
                    Bumpy(rng.normal(size=3), rng.normal(size=3))]
        for group in (surfaces[:3], surfaces[3:], [surfaces[0], surfaces[5]],
                      [Plane(rng.normal(size=3), rng.normal(size=3)) for _ in range(2)]):
            stack = SurfaceStack(group)
            phi, D, w, kappa = ContactGeometry(stack).evaluate(p, pdot)
            phi_ref, D_ref, Ddot_ref = stack.evaluate(p, pdot)
            np.testing.assert_allclose(phi, phi_ref, atol=1e-14)
            np.testing.assert_allclose(D, D_ref, atol=1e-14)
            np.testing.assert_allclose(w, np.linalg.norm(D_ref, axis=1), rtol=1e-14)
            np.testing.assert_allclose(kappa, Ddot_ref @ pdot, atol=1e-12)
        for k in (1, 2, 3):
            D = rng.normal(size=(k, 3))
            vt = tangential_velocity(D, pdot)
            np.testing.assert_allclose(vt, pdot - np.linalg.pinv(D) @ (D @ pdot), atol=1e-12)
            if k < 3:
                speed = max(np.linalg.norm(vt), V_REG)
                np.testing.assert_allclose(vt / speed, sliding_direction(D, pdot, V_REG),
                                           atol=1e-12)


# ---------------------------------------------------------------------- energy, drift
def start_on(robot, frame, kind, rng, scale=0.3):
    q0 = random_q(robot, rng, scale)
    p0 = robot.frame_position(q0, frame)
    n = unit(rng)
    surface = Plane(p0, n) if kind == "plane" else Sphere(p0 - 0.3 * n, 0.3)
    return q0, surface


# CI: the UMS-2 on both engines; the arms (the numpy engine takes 4-6 s each) under -m slow,
# while test_compiled_plant.py compares the engines on every arm in CI.
@pytest.mark.parametrize("case", ["ums2-plane", *(pytest.param(c, marks=pytest.mark.slow) for c in
                                                  ("panda-plane", "ur5-sphere", "kinova-sphere"))])
def test_energy_is_conserved_without_friction(ums2, robots, case, make_plant):
    name, kind = case.split("-")
    rng = np.random.default_rng(21)
    if name == "ums2":
        robot, frame = ums2, "tool"
        q0, surface = np.array([0.1, 0.0]), wall(0.3)
    else:
        robot, frame = robots[name], ROBOTS[name][1]
        q0, surface = start_on(robot, frame, kind, rng)
    plant = make_plant(robot, frame, [surface], unilateral=False)
    q = plant.project(q0)
    v = plant.consistent_velocity(q, rng.normal(size=robot.nv))
    E0 = robot.energy(q, v)
    energies, kinetic = [E0], [0.0]

    def record(t, q, v):
        energies.append(robot.energy(q, v))
        kinetic.append(pin.computeKineticEnergy(robot.model, robot.data, q, v))

    run(plant, q, v, lambda t: np.zeros(robot.nv), 2.0, each=record)
    drift = np.abs(np.array(energies) - E0).max()
    # Relative to the energy scale of the motion (the potential's zero is arbitrary).
    assert drift <= 1e-6 * max(abs(E0), max(kinetic))
    assert max(kinetic) > 1.0  # the robot really moved
    assert not plant.events


@pytest.mark.parametrize("case", ["ums2", "panda"])
def test_friction_never_increases_energy(ums2, robots, case, make_plant):
    rng = np.random.default_rng(8)
    if case == "ums2":
        robot, frame = ums2, "tool"
        q0, surface, mu, uni = np.array([0.1, 0.0]), wall(0.3), 0.2, True
        v0 = np.array([-0.5, -0.15])
    else:
        robot, frame = robots["panda"], ROBOTS["panda"][1]
        q0, surface = start_on(robot, frame, "plane", rng)
        mu, uni, v0 = 0.5, False, rng.normal(size=robot.nv)
    plant = make_plant(robot, frame, [surface], friction=mu, unilateral=uni)
    q = plant.project(q0)
    v = plant.consistent_velocity(q, v0)
    energies = [robot.energy(q, v)]
    run(plant, q, v, lambda t: np.zeros(robot.nv), 1.0,
        each=lambda t, q, v: energies.append(robot.energy(q, v)))
    E = np.array(energies)
    scale = np.abs(E).max()
    assert np.diff(E).max() <= 1e-10 * scale
    assert E[-1] < E[0] - 1e-3 * scale  # and friction did dissipate
    assert not plant.events


@pytest.mark.parametrize("backend", backend_params(slow=("reference",)))  # numpy: 70 s
def test_constraint_drift_over_ten_seconds(ums2, backend):
    """max |Φ| ≤ 1e-8 over 10 s: the paper's wall, and a curved (cylindrical) wall."""
    make_plant = functools.partial(Plant, backend=backend)
    dist = SineDisturbance([10.0, 10.0], frequency=0.5)
    cases = [
        (wall(0.3), np.array([0.0, 0.0]), np.array([0.2, 0.06]),
         lambda t: np.array([196.0 + 30 * math.sin(0.5 * math.pi * t), 30.0])),
        (Cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5, side="inside"),
         np.array([0.0, 0.49]), np.array([0.3, 0.0]),
         lambda t: np.array([196.0 + 20 * math.cos(t), 20 * math.sin(t)])),
    ]
    for surface, q0, v0, tau in cases:
        plant = make_plant(ums2, "tool", [surface], friction=0.2, disturbance=dist,
                      unilateral=False)
        q = plant.project(q0)
        v = plant.consistent_velocity(q, v0)
        worst = [0.0]
        geometry = ContactGeometry(plant.surfaces)

        def check(t, q, v, worst=worst, geometry=geometry):
            worst[0] = max(worst[0], abs(geometry.value(np.array([q[1], q[0], 0.0]))[0]))

        run(plant, q, v, tau, 10.0, each=check)
        assert worst[0] <= 1e-8


# ---------------------------------------------------------------------- contact events
def lift_off_setup(ums2, make_plant, unilateral=True):
    """UMS-2 on x - 0.3 y = 0, τ = [196, 20], f̄ = [0, 40 sin(π t)].

    On the surface λ = (20 - 40 sin π t)/10 / (1/10 + α²/20): it crosses zero at
    t* = 1/6 s. Free, ẍ = 2 - 4 sin(π t) and ÿ = 0: x comes back to the wall later.
    """
    dist = SineDisturbance([0.0, 40.0], frequency=0.5)
    plant = make_plant(ums2, "tool", [wall(0.3)], disturbance=dist, unilateral=unilateral)
    q = plant.project(np.array([0.0, 0.0]))
    return plant, q, np.zeros(2), (lambda t: np.array([196.0, 20.0]))


def test_lift_off_at_the_zero_crossing_then_free_motion_then_touch_down(ums2, make_plant):
    plant, q, v, tau = lift_off_setup(ums2, make_plant)
    alpha, h = 0.3, DEFAULT_STEP
    states = {0: (q, v)}

    def keep(t, q, v):
        states[round(t / h)] = (q, v)

    run(plant, q, v, tau, 2.0, dt=h, substeps=1, each=keep)
    kinds = [e.kind for e in plant.events]
    assert kinds == [LIFT_OFF, TOUCH_DOWN], plant.events
    lift, touch = plant.events
    assert isinstance(lift, ContactEvent) and lift.constraint == 0
    t_star = 1.0 / 6.0
    assert t_star <= lift.time <= t_star + h
    assert -1.0 < lift.force < 0.0  # a small pull, just past the crossing

    # Free motion: from the state at the lift-off, x and y follow the closed form.
    k_lift = round(lift.time / h)
    (ye, xe), (yde, xde) = states[k_lift]
    k_touch = round(touch.time / h)
    assert k_touch > k_lift + 100
    for k in range(k_lift + 1, k_touch):
        t = k * h
        s = t - lift.time
        x = (xe + xde * s + s * s + 4 / math.pi**2
             * (math.sin(math.pi * t) - math.sin(math.pi * lift.time)
                - math.pi * math.cos(math.pi * lift.time) * s))
        qk, _ = states[k]
        assert abs(qk[1] - x) < 1e-9
        assert abs(qk[0] - (ye + yde * s)) < 1e-12
        assert qk[1] - alpha * qk[0] < 0  # off the wall
    # Touch-down: the impact removes the normal velocity with a normal impulse.
    t = touch.time
    s = t - lift.time
    v_minus = np.array([yde, xde + 2 * s + 4 / math.pi
                        * (math.cos(math.pi * t) - math.cos(math.pi * lift.time))])
    q_plus, v_plus = states[k_touch]
    normal = np.array([-alpha, 1.0])  # A = ∇φ J in q = [y, x]
    assert touch.normal_speed == pytest.approx(normal @ v_minus, rel=1e-6)
    assert touch.normal_speed > 0
    assert abs(normal @ v_plus) < 1e-12
    assert abs(q_plus[1] - alpha * q_plus[0]) < 1e-12
    impulse = np.diag([20.0, 10.0]) @ (v_plus - v_minus)
    assert abs(impulse[0] * normal[1] - impulse[1] * normal[0]) < 1e-6 * np.abs(impulse).max()
    assert touch.impulse == pytest.approx(np.linalg.norm(impulse), rel=1e-5)
    assert plant.active.all()


def test_bilateral_never_lifts_off(ums2, make_plant):
    plant, q, v, tau = lift_off_setup(ums2, make_plant, unilateral=False)
    _, q, v = run(plant, q, v, tau, 0.5)
    assert not plant.events
    d = plant.dynamics(0.5, q, v, tau(0.5))
    assert d.lam[0] < 0 and d.active.all()  # a pull holds it on the wall
    assert abs(d.phi[0]) < 1e-12


def test_panda_pull_lifts_off_and_moves_like_aba(robots, make_plant):
    robot, frame = robots["panda"], ROBOTS["panda"][1]
    model, fid = robot.model, robot.frame_id(frame)
    rng = np.random.default_rng(4)
    q0 = random_q(robot, rng, 0.3)
    p0 = robot.frame_position(q0, frame)
    plant = make_plant(robot, frame, [Plane(p0, [0.0, 0.0, -1.0])])  # material below
    q, v = plant.project(q0), np.zeros(robot.nv)
    J = pin.computeFrameJacobian(model, robot.data, q, fid, LWA)[:3]
    g = pin.computeGeneralizedGravity(model, robot.data, q)
    push, pull = g + J.T @ [0, 0, -5.0], g + J.T @ [0, 0, 5.0]
    assert plant.dynamics(0.0, q, v, push).lam[0] > 0
    t, q, v = run(plant, q, v, lambda t: push, 0.05)
    assert not plant.events
    q1, v1 = plant.advance(t, q, v, pull, SAMPLE, 4)
    assert [e.kind for e in plant.events] == [LIFT_OFF]
    assert plant.events[0].time == pytest.approx(t)
    assert not plant.active.any()
    # Independent RK4 on the group with pin.aba, same step.
    data = model.createData()
    qr, vr = q.copy(), v.copy()
    h = SAMPLE / 4

    def f(q_, v_):
        return pin.aba(model, data, q_, v_, pull)

    for _ in range(4):
        a1 = f(qr, vr)
        a2 = f(pin.integrate(model, qr, h / 2 * vr), vr + h / 2 * a1)
        a3 = f(pin.integrate(model, qr, h / 2 * (vr + h / 2 * a1)), vr + h / 2 * a2)
        a4 = f(pin.integrate(model, qr, h * (vr + h / 2 * a2)), vr + h * a3)
        v2, v3, v4 = vr + h / 2 * a1, vr + h / 2 * a2, vr + h * a3
        qr = pin.integrate(model, qr, h / 6 * (vr + 2 * v2 + 2 * v3 + v4))
        vr = vr + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    np.testing.assert_allclose(q1, qr, atol=1e-13)
    np.testing.assert_allclose(v1, vr, atol=1e-11)
    assert robot.frame_position(q1, frame)[2] > p0[2]  # it left the surface


def test_drop_onto_a_surface(robots, make_plant):
    """Start 5 mm above a plane, push down: a touch-down, then steady contact."""
    robot, frame = robots["ur5"], ROBOTS["ur5"][1]
    model, fid = robot.model, robot.frame_id(frame)
    rng = np.random.default_rng(9)
    q = random_q(robot, rng, 0.3)
    p = robot.frame_position(q, frame)
    plant = make_plant(robot, frame, [Plane(p - [0, 0, 0.005], [0.0, 0.0, -1.0])])
    plant.reset(q)
    assert not plant.active.any()
    J = pin.computeFrameJacobian(model, robot.data, q, fid, LWA)[:3]
    tau = pin.computeGeneralizedGravity(model, robot.data, q) + J.T @ [0, 0, -10.0]
    # With τ constant (revolute joints, nq = nv) H = E - τᵀq is conserved by the smooth
    # frictionless motion, and the plastic impact can only dissipate.
    H = [robot.energy(q, np.zeros(robot.nv)) - tau @ q]
    _, q, v = run(plant, q, np.zeros(robot.nv), lambda t: tau, 0.25,
                  each=lambda t, q, v: H.append(robot.energy(q, v) - tau @ q))
    assert [e.kind for e in plant.events] == [TOUCH_DOWN]
    touch = plant.events[0]
    assert touch.normal_speed > 0.05 and touch.impulse > 0
    assert plant.active.all()
    jumps = np.diff(H)
    k = int(np.argmin(jumps))
    assert k * SAMPLE < touch.time <= (k + 1) * SAMPLE + 1e-12  # in that sample
    assert jumps[k] < -1e-3  # the impact dissipated energy
    assert np.abs(np.delete(jumps, k)).max() < 1e-8
    d = plant.dynamics(0.25, q, v, tau)
    assert d.lam[0] > 0
    assert abs(d.phi[0]) < 1e-10 and abs(d.phi_dot[0]) < 1e-9


def test_dynamics_does_not_change_the_plant(ums2, make_plant):
    plant, q, v, tau = lift_off_setup(ums2, make_plant)
    d = plant.dynamics(0.5, q, v, tau(0.5))  # λ < 0 here: reported released
    assert not d.active[0] and d.lam[0] == 0.0
    assert plant.active.all() and not plant.events
    d_forced = plant.dynamics(0.5, q, v, tau(0.5), active=[True])
    assert d_forced.active[0] and d_forced.lam[0] < 0
    free = plant.dynamics(0.5, q, v, tau(0.5), active=[False])
    np.testing.assert_allclose(free.a, [0.0, (20 - 40 * math.sin(math.pi * 0.5)) / 10],
                               atol=1e-12)
    assert np.array_equal(free.F, np.zeros(3))


def test_reset_clears_events_and_activates(ums2, make_plant):
    plant, q, v, tau = lift_off_setup(ums2, make_plant)
    run(plant, q, v, tau, 0.3)
    assert plant.events and not plant.active.any()
    events = plant.events
    plant.reset()
    assert plant.active.all() and plant.events == [] and events  # old list untouched


# ---------------------------------------------------------------------- initial state
def test_project_keeps_requested_psi(robots, make_plant):
    robot, frame = robots["panda"], ROBOTS["panda"][1]
    rng = np.random.default_rng(2)
    q0 = random_q(robot, rng, 0.3)
    p0 = robot.frame_position(q0, frame)
    sphere = Sphere(p0 + np.array([0.0, 0.0, -0.35]), 0.3)  # 5 cm below the tool
    plant = make_plant(robot, frame, [sphere])
    psi = [PositionCoordinate([1, 0, 0]), PositionCoordinate([0, 1, 0])]
    psi += [JointCoordinate(f"panda_joint{i}") for i in (1, 3, 5, 7)]
    coords = ConstraintCoordinates(robot, frame, SurfaceStack([Plane(p0, [0, 0, 1])]), psi)
    q = plant.project(q0, coords, keep=[0, 1, 2, 5])
    p = robot.frame_position(q, frame)
    assert abs(sphere.value(p)) < 1e-10
    np.testing.assert_allclose(p[:2], p0[:2], atol=1e-10)
    for k in (1, 7):
        assert robot.joint_value(q, f"panda_joint{k}") == pytest.approx(
            robot.joint_value(q0, f"panda_joint{k}"), abs=1e-10)
    plain = plant.project(q0)
    assert abs(sphere.value(robot.frame_position(plain, frame))) < 1e-10


def test_project_kinova_on_the_group(robots, make_plant):
    robot, frame = robots["kinova"], ROBOTS["kinova"][1]
    assert robot.nq == 9 and robot.nv == 6
    rng = np.random.default_rng(6)
    q0 = random_q(robot, rng)
    p0 = robot.frame_position(q0, frame)
    plant = make_plant(robot, frame, [Plane(p0 + 0.02 * unit(rng), unit(rng))])
    q = plant.project(q0)
    assert abs(plant.dynamics(0.0, q, np.zeros(6), np.zeros(6)).phi[0]) < 1e-10
    # Continuous joints stay unit (cos, sin) pairs: the projection used pin.integrate.
    for jid in range(1, robot.model.njoints):
        joint = robot.model.joints[jid]
        if joint.nq == 2:
            assert np.hypot(*q[joint.idx_q: joint.idx_q + 2]) == pytest.approx(1.0, abs=1e-12)


def test_unreachable_surface_raises_projection_failed(robots, make_plant):
    robot, frame = robots["ur5"], ROBOTS["ur5"][1]
    plant = make_plant(robot, frame, [Sphere([5.0, 0.0, 0.0], 0.1)])  # far out of reach
    with pytest.raises(ProjectionFailed, match="final residual"):
        plant.project(robot.neutral())


def test_consistent_velocity_is_the_inertia_projection(robots, make_plant):
    robot, frame = robots["kinova"], ROBOTS["kinova"][1]
    rng = np.random.default_rng(7)
    q0 = random_q(robot, rng)
    terms = robot.terms(q0, np.zeros(6), frame)
    plant = make_plant(robot, frame, surfaces_through("plane+sphere", terms.p, rng))
    v0 = rng.normal(size=6)
    v = plant.consistent_velocity(q0, v0)
    A = SurfaceStack(plant.surfaces).jacobian(terms.p) @ terms.J
    np.testing.assert_allclose(A @ v, 0.0, atol=1e-12)
    # M (v - v0) lies in the range of Aᵀ: a normal impulse.
    impulse = terms.M @ (v - v0)
    coef, *_ = np.linalg.lstsq(A.T, impulse, rcond=None)
    np.testing.assert_allclose(A.T @ coef, impulse, atol=1e-10)


# ---------------------------------------------------------------------- guards, inputs
def test_divergence_guard_names_time_and_last_state(ums2, make_plant):
    plant = make_plant(ums2, "tool", [Cylinder([0, 0, 0], [0, 0, 1], 0.5, side="inside")],
                  unilateral=False)
    q = plant.project(np.array([0.0, 0.49]))
    v = plant.consistent_velocity(q, np.array([3.0, 0.0]))
    with pytest.raises(SimulationDiverged) as err:
        run(plant, q, v, lambda t: np.zeros(2), 2.0, dt=0.25, substeps=1)
    exc = err.value
    assert exc.time > 0 and f"t = {exc.time:.6g} s" in str(exc)
    assert "step too large" in str(exc) and "boundary layer" in str(exc)
    t_last, q_last, v_last = exc.last_state
    assert t_last == exc.time and np.all(np.isfinite(q_last)) and np.all(np.isfinite(v_last))


def test_non_finite_state_is_caught(ums2, make_plant):
    plant = make_plant(ums2, "tool", [wall()])
    q = plant.project(np.array([0.0, 0.0]))
    with pytest.raises(SimulationDiverged, match="non-finite") as err:
        plant.advance(0.0, q, np.zeros(2), np.array([1e300, 1e300]), 1e10, 1)
    assert np.all(np.isfinite(err.value.last_state[1]))


def test_bad_input_raises_library_errors(ums2, make_plant):
    plant = make_plant(ums2, "tool", [wall()])
    q, v, tau = np.zeros(2), np.zeros(2), np.array([196.0, 10.0])
    bad = [
        lambda: plant.advance(0.0, q, v, np.zeros(3), SAMPLE),
        lambda: plant.dynamics(0.0, q, v, [1.0]),
        lambda: plant.advance(0.0, np.array([math.nan, 0.0]), v, tau, SAMPLE),
        lambda: plant.advance(0.0, q, np.array([0.0, math.inf]), tau, SAMPLE),
        lambda: plant.advance(0.0, q, v, np.array([math.nan, 0.0]), SAMPLE),
        lambda: plant.advance(0.0, q, v, tau, 0.0),
        lambda: plant.advance(0.0, q, v, tau, -SAMPLE),
        lambda: plant.advance(0.0, q, v, tau, SAMPLE, substeps=0),
        lambda: plant.advance(0.0, q, v, tau, SAMPLE, substeps=2.5),
        lambda: plant.advance(math.nan, q, v, tau, SAMPLE),
        lambda: plant.dynamics(0.0, q, v, tau, T=np.eye(3)),
        lambda: plant.dynamics(0.0, q, v, tau, active=[True, False]),
        lambda: make_plant(ums2, "tool", [wall()], friction=-0.1),
        lambda: make_plant(ums2, "tool", [wall()], friction=math.nan),
        lambda: make_plant(ums2, "tool", [wall()], baumgarte_frequency=-1.0),
        lambda: make_plant(ums2, "tool", [wall()], baumgarte_damping=-1.0),
        lambda: make_plant(ums2, "tool", [wall()], sliding_regularization=0.0),
        lambda: make_plant(ums2, "tool", [wall()], max_residual=0.0),
        lambda: make_plant(ums2, "tool", [wall()],
                           disturbance=ConstantDisturbance([1.0, 2.0, 3.0])),
        lambda: make_plant(ums2, "no_such_frame", [wall()]),
        lambda: plant.project(q, keep=[0]),
    ]
    messages = []
    for call in bad:
        with pytest.raises(VscForceError) as err:
            call()
        messages.append(str(err.value))
    assert "nv = 2" in messages[0] and "length 3" in messages[0]
    assert "finite" in messages[2] and "finite" in messages[3]
    assert "dt" in messages[5] and "> 0" in messages[5]
    assert "substeps" in messages[7] and "0" in messages[7]
    assert "-0.1" in messages[12]
    assert "nv = 3" in messages[18] and "nv = 2" in messages[18]
    with pytest.raises(UnknownFrame, match="tool"):
        make_plant(ums2, "no_such_frame", [wall()])
    with pytest.raises(InvalidInput):
        plant.advance(0.0, q, v, tau, SAMPLE, substeps=True)


def test_default_step_is_the_paper_sample_in_four():
    assert abs(DEFAULT_STEP - 0.00125 / 4) < 1e-18


# ---------------------------------------------------------------------- engines, parameters
@pytest.mark.parametrize("zeta, omega", [(1.0, 100.0), (0.3, 40.0), (2.0, 0.0)])
def test_baumgarte_gains_given_at_construction_reach_the_engine(ums2, make_plant, zeta, omega):
    """Off the wall (φ = 0.01, φ̇ ≠ 0) the imposed φ̈ is -2ζωφ̇ - ω²φ for the plant's ζ, ω."""
    plant = make_plant(ums2, "tool", [wall(0.3)], baumgarte_damping=zeta,
                       baumgarte_frequency=omega, unilateral=False)
    q, v = np.array([0.1, 0.04]), np.array([0.2, 0.3])
    phi, phi_dot = q[1] - 0.3 * q[0], v[1] - 0.3 * v[0]
    d = plant.dynamics(0.0, q, v, np.array([196.0, 30.0]))
    assert d.phi[0] == pytest.approx(phi, abs=1e-15)
    assert d.phi_ddot[0] == pytest.approx(-2 * zeta * omega * phi_dot - omega**2 * phi,
                                          rel=1e-10, abs=1e-10)
    assert plant.parameters.kd == 2 * zeta * omega and plant.parameters.kp == omega**2


def test_parameters_are_validated_once_and_frozen(ums2, make_plant, plant_backend):
    plant = make_plant(ums2, "tool", [wall()], friction=0.3, unilateral=False)
    assert plant.backend.name == plant_backend
    assert plant.parameters == PlantParameters(friction=0.3, unilateral=False)
    for name, value in (("friction", 0.0), ("unilateral", True), ("max_residual", 1.0),
                        ("surfaces", [wall(0.1)]), ("robot", ums2), ("_engine", None)):
        with pytest.raises(FrozenParameter, match=name):
            setattr(plant, name, value)
    with pytest.raises(dataclasses.FrozenInstanceError):
        plant.parameters.friction = 0.0
    for bad in (dict(friction=True), dict(unilateral=1), dict(max_residual="1e-3"),
                dict(baumgarte_frequency=math.inf)):
        with pytest.raises(InvalidInput):
            PlantParameters(**bad)


def test_engine_selection_and_copies(ums2, make_plant, plant_backend):
    with pytest.raises(InvalidInput, match="unknown plant backend 'rigid'; valid backends"):
        Plant(ums2, "tool", [wall()], backend="rigid")
    with pytest.raises(InvalidInput, match="jit or backend, not both"):
        Plant(ums2, "tool", [wall()], backend="reference", jit=False)
    assert "reference" in plant_backends.available()
    plant = make_plant(ums2, "tool", [wall()], friction=0.2)
    q, v, tau = np.array([0.1, 0.03]), np.array([0.2, 0.06]), np.array([196.0, 30.0])
    expected = plant.advance(0.0, q, v, tau, SAMPLE, 4)
    for other in (copy.deepcopy(plant), pickle.loads(pickle.dumps(plant))):
        assert other.backend.name == plant_backend and other.parameters == plant.parameters
        got = other.advance(0.0, q, v, tau, SAMPLE, 4)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
