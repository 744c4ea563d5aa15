"""The plant's active set: which constraints are imposed, lift-offs and plastic touch-downs.

Every backend reports lift-offs here and asks :meth:`ContactSet.touch_down` after each
substep, so that the events and the impact law (docs/plant.md) exist once. The small
projections onto Φ = 0 and Φ̇ = 0 in the M⁻¹ metric live here too.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.robot import _LWA
from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent
from .parameters import TOUCH_DOWN_TOLERANCE, PlantWorld

PROJECTION_TOL = 1e-12
"""|φ_i| below which a Newton projection onto the surfaces stops [units of φ]."""


def contact_jacobian(world: PlantWorld, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p, J) at q: the contact point [m] and its linear Jacobian (3 x nv), world axes."""
    model, data, fid = world.model, world.data, world.frame_id
    pin.computeJointJacobians(model, data, q)
    p = pin.updateFramePlacement(model, data, fid).translation.copy()
    return p, pin.getFrameJacobian(model, data, fid, _LWA)[:3].copy()


def inverse_inertia(world: PlantWorld, q: np.ndarray) -> np.ndarray:
    """M⁻¹(q), both triangles (nv x nv)."""
    Minv = pin.computeMinverse(world.model, world.data, q)
    lower = np.tril_indices(world.model.nv, -1)
    Minv[lower] = Minv.T[lower]
    return Minv


def project_inertial(world: PlantWorld, q: np.ndarray, idx: list[int],
                     iterations: int = 20) -> np.ndarray:
    """Newton steps onto φ_i = 0 (i in idx), minimal in the M metric."""
    for _ in range(iterations):
        p, J = contact_jacobian(world, q)
        phi, D, _, _ = world.geometry.evaluate(p, np.zeros(3))
        err = phi[idx]
        if float(np.max(np.abs(err))) < PROJECTION_TOL:
            break
        A = D[idx] @ J
        Y = inverse_inertia(world, q) @ A.T
        q = pin.integrate(world.model, q, -Y @ np.linalg.solve(A @ Y, err))
    return q


def project_velocity(world: PlantWorld, q: np.ndarray, v: np.ndarray,
                     idx: list[int]) -> tuple[np.ndarray, float]:
    """v⁺ = v - M⁻¹Aᵀ(AM⁻¹Aᵀ)⁻¹A v with A = D J (rows idx); returns (v⁺, ‖M Δv‖)."""
    p, J = contact_jacobian(world, q)
    D = world.geometry.evaluate(p, J @ v)[1][idx]
    A = D @ J
    Y = inverse_inertia(world, q) @ A.T
    mult = np.linalg.solve(A @ Y, A @ v)
    return v - Y @ mult, float(np.linalg.norm(A.T @ mult))


class ContactSet:
    """The active constraints, the armed released ones and the event list of one plant.

    A released constraint is *armed* once its contact point has separated (φ_i < 0);
    an armed one, or one that penetrates by more than ``TOUCH_DOWN_TOLERANCE``, is
    re-imposed with a plastic impact when φ_i ≥ 0.

    Attributes:
        idx: Indices of the active constraints (a new list whenever the set changes, so
            a backend can tell by identity whether it must resynchronize).
        events: The recorded :class:`ContactEvent` list.
    """

    def __init__(self, world: PlantWorld):
        self._world = world
        self.reset()

    @property
    def m(self) -> int:
        """Number of constraints."""
        return self._world.m

    @property
    def mask(self) -> np.ndarray:
        """Which constraints are imposed (m, bool; do not modify)."""
        return self._active

    def reset(self, q: np.ndarray | None = None) -> None:
        """Impose every constraint (or, with q, those not clearly off their surface)."""
        m = self.m
        active, armed = np.ones(m, dtype=bool), np.zeros(m, dtype=bool)
        self.events: list[ContactEvent] = []
        if q is not None and self._world.parameters.unilateral:
            p = contact_jacobian(self._world, q)[0]
            armed = self._world.geometry.value(p) < -TOUCH_DOWN_TOLERANCE
            active = ~armed
        self._armed = armed
        self.impose(active)

    def impose(self, active: np.ndarray) -> None:
        """Make exactly the constraints of the mask active."""
        self._active = active
        self.idx = [int(i) for i in np.flatnonzero(active)]

    def lift_off(self, t: float, constraint: int, force: float) -> None:
        """Record a lift-off (the caller changes the active set with :meth:`impose`)."""
        self.events.append(ContactEvent(time=t, kind=LIFT_OFF, constraint=constraint,
                                        force=force))
        self._armed[constraint] = False

    def released(self, t: float, kept: list[int], lifted: list[tuple[int, float]]) -> None:
        """Record the lift-offs (constraint, λ_i) and keep the constraints ``kept``."""
        for i, force in lifted:
            self.lift_off(t, i, force)
        mask = np.zeros(self.m, dtype=bool)
        mask[kept] = True
        self.impose(mask)

    def touch_down(self, t: float, q: np.ndarray, v: np.ndarray):
        """Re-impose released constraints whose contact point reached the surface.

        Returns:
            (q, v) after the plastic impact (the inputs when nothing touched down).
        """
        world = self._world
        p, J = contact_jacobian(world, q)
        phi = world.geometry.value(p)
        hits = []
        for i in range(self.m):
            if self._active[i]:
                continue
            if phi[i] < 0.0:
                self._armed[i] = True
            elif self._armed[i] or phi[i] > TOUCH_DOWN_TOLERANCE:
                hits.append(i)
        if not hits:
            return q, v
        mask = self._active.copy()
        mask[hits] = True
        idx = [int(i) for i in np.flatnonzero(mask)]
        pdot = J @ v
        D = world.geometry.evaluate(p, pdot)[1][idx]
        speeds = D @ pdot
        q = project_inertial(world, q, idx)
        v_new, impulse = project_velocity(world, q, v, idx)
        for i in hits:
            self.events.append(ContactEvent(time=t, kind=TOUCH_DOWN, constraint=i,
                                            normal_speed=float(speeds[idx.index(i)]),
                                            impulse=impulse))
        self.impose(mask)
        return q, v_new


class ObservedContacts:
    """The contact state of an engine whose own contact law decides it (compliant, MuJoCo).

    The engine reports which surfaces it touches after each of its steps
    (:meth:`observe`); a change is a touch-down or a lift-off event. Nothing is imposed:
    :attr:`idx` lists every surface (what :meth:`Plant.consistent_velocity` projects on).

    Args:
        m: Number of surfaces.
    """

    def __init__(self, m: int):
        self.m = m
        self.idx = list(range(m))
        self.reset()

    @property
    def mask(self) -> np.ndarray:
        """Which surfaces are touched (m, bool; all before the first report)."""
        return np.ones(self.m, dtype=bool) if self.observed is None else self.observed

    def reset(self, now: np.ndarray | None = None) -> None:
        """Clear the events; ``now``: the surfaces touched at the start (None: unknown).

        With None the first report records no event.
        """
        self.events: list[ContactEvent] = []
        self.observed = None if now is None else np.array(now, dtype=bool)

    def observe(self, t: float, now: np.ndarray, speeds: np.ndarray | None = None) -> None:
        """The surfaces touched at t [s]: an event for each that changed.

        Args:
            t: Time [s].
            now: Touched surfaces (m bools).
            speeds: Normal speed of each surface at a touch-down [m/s times ‖∇φ_i‖], or
                None (0).
        """
        before = now if self.observed is None else self.observed
        for i in np.flatnonzero(now != before):
            speed = float(speeds[i]) if speeds is not None and now[i] else 0.0
            self.events.append(ContactEvent(time=float(t), kind=TOUCH_DOWN if now[i]
                                            else LIFT_OFF, constraint=int(i),
                                            normal_speed=speed))
        self.observed = np.array(now, dtype=bool)


def project_minimal_norm(world: PlantWorld, q0: np.ndarray, iterations: int) -> tuple:
    """Damped Newton onto Φ(p(q)) = 0 with the minimal-norm step -A⁺Φ, A = D J.

    Returns:
        (q, max|Φ|) after convergence (max|Φ| < PROJECTION_TOL) or ``iterations`` steps.

    Raises:
        InvalidSurface: φ is not differentiable at a visited contact point.
    """
    q = q0.copy()
    residual = float("inf")
    m = world.m
    for _ in range(iterations):
        p, J = contact_jacobian(world, q)
        phi, D, _, _ = world.geometry.evaluate(p, np.zeros(3))
        residual = float(np.max(np.abs(phi)))
        if not np.isfinite(residual) or residual < PROJECTION_TOL:
            break
        A = D @ J
        step = A.T @ np.linalg.solve(A @ A.T + 1e-10 * np.eye(m), phi)
        norm = float(np.linalg.norm(step))
        if norm > 0.5:
            step *= 0.5 / norm
        q = pin.integrate(world.model, q, -step)
    return q, residual
