"""Cases and helpers shared by the tests (import them as ``support.cases``).

A *case* is a robot, a contact frame and a recipe for Ψ. :func:`random_coordinates`
draws a random state and builds, around the contact point at that state, a surface stack
of a given kind and the matching Ψ (tangential positions + RPY angles + named joints), so
that J_q is nonsingular by construction; states with cond(J_q) > 1e6 are skipped. The
finite differences go along the configuration manifold (``pin.integrate``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from vsc_force import (
    ConstraintCoordinates,
    Cylinder,
    Ellipsoid,
    JointCoordinate,
    Plane,
    PositionCoordinate,
    Robot,
    RpyCoordinate,
    Sphere,
    SurfaceStack,
)
from vsc_force.kernels.jit import NO_JIT_VARIABLE
from vsc_force.plant import backends as plant_backends

UMS2_GRAVITY = (0.0, -9.8, 0.0)
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
MAX_CONDITION = 1e6
N_STATES = 20
FD_STEP = 1e-6


@dataclass(frozen=True)
class Case:
    """A robot (fixture name), its contact frame and the recipe for Ψ.

    Ψ = (nv - m - len(joints) - 3 rpy) tangential positions, then roll, pitch, yaw of the
    contact frame when ``rpy``, then the named joints. ``planar`` robots (the UMS-2) move
    in the world xy-plane: surface normals and Ψ directions are kept in that plane.
    """

    robot: str
    frame: str
    rpy: bool
    joints: tuple[str, ...] = ()
    planar: bool = False

    @property
    def id(self) -> str:
        return self.robot + ("-joints" if self.joints and not self.rpy else "")


CASES = (
    Case("ums2", "tool", rpy=False, planar=True),
    Case("panda", "panda_hand_tcp", rpy=True, joints=("panda_joint3",)),
    Case("ur5", "tool0", rpy=True),
    Case("kinova", "j2s6s200_end_effector", rpy=True),
    # Ψ made of positions and three wrist joints, two of them continuous (nq = 2).
    Case("kinova", "j2s6s200_end_effector", rpy=False,
         joints=("j2s6s200_joint_4", "j2s6s200_joint_5", "j2s6s200_joint_6")),
)
SURFACE_KINDS = ("plane", "sphere", "cylinder", "ellipsoid", "two-planes", "heightfield")


def robot_of(request, case: Case) -> Robot:
    """The session robot of a case."""
    return request.getfixturevalue(case.robot)


# ---------------------------------------------------------------------------- numerics
def rel_err(actual, expected) -> float:
    """‖actual - expected‖ / ‖expected‖ (Frobenius), 0 when both vanish."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), 1e-300))


def wrap(angle_difference):
    """Map differences to (-π, π]; the identity on the small differences of an FD step."""
    return np.angle(np.exp(1j * np.asarray(angle_difference)))


def fd_jacobian(robot: Robot, fn, q, h: float = FD_STEP, wrap_angles: bool = False):
    """Central differences of fn along each tangent direction: ∂fn/∂q (... x nv)."""
    columns = []
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = h
        d = np.asarray(fn(robot.integrate(q, e))) - np.asarray(fn(robot.integrate(q, -e)))
        columns.append((wrap(d) if wrap_angles else d) / (2 * h))
    return np.stack(columns, axis=-1)


def fd_along(robot: Robot, fn, q, v, h: float = FD_STEP, wrap_angles: bool = False):
    """Central difference of fn along the motion q(t) = integrate(q, t v) at t = 0."""
    d = (np.asarray(fn(robot.integrate(q, h * v)))
         - np.asarray(fn(robot.integrate(q, -h * v))))
    return (wrap(d) if wrap_angles else d) / (2 * h)


def random_configuration(robot: Robot, seed: int) -> np.ndarray:
    """A reproducible ``pin.randomConfiguration`` within the model's limits."""
    pin.seed(seed)
    return pin.randomConfiguration(robot.model)


def random_unit(rng: np.random.Generator, planar: bool = False) -> np.ndarray:
    u = rng.normal(size=3)
    if planar:
        u[2] = 0.0
    return u / np.linalg.norm(u)


def _orthonormal_complement(normals: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random orthonormal basis (rows) of the complement of span(normals)."""
    _, _, vt = np.linalg.svd(np.atleast_2d(normals))
    basis = vt[len(np.atleast_2d(normals)):]
    if len(basis) == 2:  # random rotation inside the tangent plane
        a = rng.uniform(0, 2 * np.pi)
        basis = np.array([np.cos(a) * basis[0] + np.sin(a) * basis[1],
                          -np.sin(a) * basis[0] + np.cos(a) * basis[1]])
    return basis


def surfaces_through(p: np.ndarray, kind: str, rng: np.random.Generator,
                     planar: bool = False) -> tuple[SurfaceStack, np.ndarray]:
    """A random surface stack of ``kind`` passing through p, and its unit normals at p."""
    side = str(rng.choice(["outside", "inside"]))
    if kind == "plane":
        n = random_unit(rng, planar)
        scale = rng.uniform(0.5, 2.0)  # a non-unit normal: φ scales with it
        # Another point of the plane, so that p0 is not the contact point.
        offset = (rng.uniform(-1, 1) * np.array([0.0, 0.0, 1.0]) if planar
                  else np.cross(n, random_unit(rng)))
        return SurfaceStack([Plane(point=p + offset, normal=scale * n)]), n[None]
    if kind == "sphere":
        u = random_unit(rng, planar)
        radius = rng.uniform(0.2, 1.0)
        return SurfaceStack([Sphere(center=p - radius * u, radius=radius, side=side)]), u[None]
    if kind == "cylinder":
        axis = np.array([0.0, 0.0, 1.0]) if planar else random_unit(rng)
        u = random_unit(rng, planar) if planar else np.cross(axis, random_unit(rng))
        u /= np.linalg.norm(u)
        radius = rng.uniform(0.2, 1.0)
        point = p - radius * u + rng.uniform(-1, 1) * axis
        surface = Cylinder(point=point, axis=rng.uniform(0.5, 2.0) * axis, radius=radius,
                           side=side)
        return SurfaceStack([surface]), u[None]
    if kind == "ellipsoid":
        axes, u = rng.uniform(0.2, 1.0, 3), random_unit(rng, planar)
        R = pin.rpy.rpyToMatrix(np.array([0.0, 0.0, rng.uniform(-3, 3)]) if planar
                                else rng.uniform(-3, 3, 3))
        n = R @ (u / axes)
        return (SurfaceStack([Ellipsoid(p - R @ (axes * u), axes, R, side=side)]),
                (n / np.linalg.norm(n))[None])
    if kind == "two-planes":
        n1 = random_unit(rng, planar)
        while True:
            n2 = random_unit(rng, planar)
            if abs(n1 @ n2) < 0.8:
                break
        return (SurfaceStack([Plane(point=p, normal=n1), Plane(point=p, normal=2.0 * n2)]),
                np.array([n1, n2]))
    if kind == "heightfield":
        return wavy_heightfield_through(p, rng, planar)
    raise ValueError(kind)


def wavy_heightfield_through(p: np.ndarray, rng: np.random.Generator, planar: bool = False):
    """A random wavy heightfield (40 cm, 1 cm nodes, ±2 cm) through p, and its unit normal."""
    from vsc_force.model.freeform import HeightField

    axis = random_unit(rng, planar)
    u_axis = np.array([0.0, 0.0, 1.0]) if planar else None
    k1, k2, f1, f2 = rng.uniform(5, 15), rng.uniform(5, 15), *rng.uniform(0, 6, 2)
    amp = rng.uniform(0.005, 0.02)
    side = str(rng.choice(["below", "above"]))
    probe = HeightField(np.zeros((4, 4)), p, 0.1, axis=axis, u_axis=u_axis)
    corner = p - probe.frame[:, :2] @ rng.uniform(0.1, 0.3, 2)
    surface = HeightField.from_function(
        lambda u, v: amp * np.sin(k1 * u + f1) * np.cos(k2 * v + f2), corner, 0.01, (41, 41),
        axis=axis, u_axis=u_axis, side=side)
    u, v, w = surface.local(p)
    surface = HeightField(surface.heights, corner + (w - surface.height(u, v)[0]) * axis,
                          0.01, axis=axis, u_axis=u_axis, side=side)
    n = surface.gradient(p)
    return SurfaceStack([surface]), (n / np.linalg.norm(n))[None]


def coordinates_for(robot: Robot, case: Case, q: np.ndarray, kind: str,
                    rng: np.random.Generator) -> ConstraintCoordinates:
    """Surfaces of ``kind`` through the contact point at q and a Ψ that completes them."""
    p = robot.frame_position(q, case.frame)
    surfaces, normals = surfaces_through(p, kind, rng, case.planar)
    m = surfaces.m
    n_rpy = 3 if case.rpy else 0
    n_pos = robot.nv - m - n_rpy - len(case.joints)
    if case.planar:
        tangents = [np.cross([0.0, 0.0, 1.0], normals[0])] if n_pos else []
    else:
        tangents = list(_orthonormal_complement(normals, rng))
    assert len(tangents) == n_pos, (case, kind)
    psi = [PositionCoordinate(direction=rng.uniform(0.5, 2.0) * t,
                              origin=rng.uniform(-1, 1, size=3)) for t in tangents]
    if case.rpy:
        psi += [RpyCoordinate(angle) for angle in ("roll", "pitch", "yaw")]
    psi += [JointCoordinate(j) for j in case.joints]
    return ConstraintCoordinates(robot, case.frame, surfaces, psi, max_condition=MAX_CONDITION)


def random_coordinate_states(robot: Robot, case: Case, kind: str, seed: int = 0,
                             n: int = N_STATES, max_tries: int = 400):
    """n accepted (coordinates, q, v) with random q, v and surfaces through p(q).

    States whose cond(J_q) exceeds 1e6 (near kinematic or RPY singularities) are skipped.
    """
    rng = np.random.default_rng(seed)
    accepted = []
    for k in range(max_tries):
        q = random_configuration(robot, seed * 10_000 + k)
        v = rng.normal(size=robot.nv)
        coords = coordinates_for(robot, case, q, kind, rng)
        state = coords.evaluate(q, v, check=False)
        if coords.condition_number(state) > MAX_CONDITION:
            continue
        accepted.append((coords, q, v))
        if len(accepted) == n:
            return accepted
    raise AssertionError(f"only {len(accepted)} of {max_tries} random states of {case} with "
                         f"{kind} surfaces have cond(J_q) <= {MAX_CONDITION:g}")


def random_states(robot: Robot, seed: int = 0, n: int = N_STATES):
    """n random (q, v) on the robot's configuration manifold."""
    rng = np.random.default_rng(seed)
    return [(random_configuration(robot, seed * 10_000 + k), rng.normal(size=robot.nv))
            for k in range(n)]


# ---------------------------------------------------------------------------- UMS-2
def ums2_wall(alpha: float) -> Plane:
    """The true wall x - α y = 0 of Eq. (42), normal length kept."""
    return Plane(point=[0.0, 0.0, 0.0], normal=[1.0, -alpha, 0.0])


def ums2_state_on_wall(alpha: float, y: float, y_dot: float):
    """(q, v) with the tool on x = α y and sliding along it with vertical speed ẏ.

    q = [q1, q2] = [y, x] (joint ``lift`` then ``reach``).
    """
    return np.array([y, alpha * y]), np.array([y_dot, alpha * y_dot])


# ---------------------------------------------------------------------------- engines
def installed_plant_backends() -> list[str]:
    """The plant engines that can run here, read with VSC_FORCE_NO_JIT ignored."""
    saved = os.environ.pop(NO_JIT_VARIABLE, None)
    try:
        return list(plant_backends.available())
    finally:
        if saved is not None:
            os.environ[NO_JIT_VARIABLE] = saved


def backend_params(slow: tuple[str, ...] = ()) -> list:
    """The installed engines as pytest parameters, those in ``slow`` marked slow."""
    return [pytest.param(name, marks=pytest.mark.slow) if name in slow else name
            for name in installed_plant_backends()]
