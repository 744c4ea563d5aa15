"""The one signature every plant engine implements, and the errors they share.

A backend (an *engine*) evaluates the dynamics of one world and integrates it; the
:class:`~vsc_force.plant.Plant` front validates the inputs, holds the contact state the
engine makes (:meth:`PlantBackend.contact_state`: the imposed set of the rigid contact,
:class:`~..contacts.ContactSet`, or what a compliant or MuJoCo contact touches,
:class:`~..contacts.ObservedContacts`) and turns the results into its public API. A new
engine is one module with a :class:`PlantBackend` subclass and one entry in
``backends/__init__.py`` (docs/architecture.md); ``tests/plant/test_engine_contract.py``
then runs it through the contract every engine meets.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidInput, InvalidSurface, SimulationDiverged, SingularJacobian
from ..contacts import ContactSet, ObservedContacts
from ..parameters import ContactDynamics, PlantWorld, SampleForces

WORLD = pin.Convention.WORLD
"""The ABA convention every engine uses: it leaves the world joint Jacobians in data.J."""

FAILURES = (SingularJacobian, InvalidSurface, np.linalg.LinAlgError, ZeroDivisionError)
"""What a substep may raise that ``Plant.advance`` reports as SimulationDiverged."""


class PlantBackend(ABC):
    """A plant engine: the dynamics and the integration of one world.

    Args:
        world: The true robot, surfaces, disturbance and parameters (read once).

    Raises:
        Exception: Anything; the registry reports it as the reason the engine is not used.
    """

    name: ClassVar[str]
    """Registry name (``"reference"``, ``"compiled"``, ...)."""

    path: ClassVar[str]
    """What ``Plant.path`` reports for it (``"numpy"``, ``"compiled"`` or ``"mujoco"``)."""

    contact: ClassVar[str] = "rigid"
    """The contact model: ``"rigid"`` (the front's active set is imposed) or the engine's
    own (``"compliant"``, ``"mujoco"``: the engine reports what it touches)."""

    active_argument: ClassVar[str] = "impose"
    """What ``Plant.dynamics(active=...)`` does: ``"impose"``, ``"ignore"`` or ``"refuse"``."""

    measures_penetration: ClassVar[bool] = False
    """Whether :meth:`penetration` is defined (a contact that penetrates)."""

    def __init__(self, world: PlantWorld):
        self.world = world

    def contact_state(self) -> ContactSet | ObservedContacts:
        """A new contact state for the front (the imposed set, or the observed one)."""
        return ContactSet(self.world)

    def reset(self, q: np.ndarray | None, contacts) -> None:
        """Reset the engine and ``contacts`` (with q: the contacts at q) for a new run."""
        contacts.reset(q)

    def penetration(self, q: np.ndarray) -> np.ndarray:
        """Depth in each surface at q (m) [m], 0 where apart (see measures_penetration)."""
        raise InvalidInput(f"the {self.contact} contact does not penetrate; penetration is "
                           "defined for the compliant and MuJoCo contacts")

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """The mechanical energy at (q, v) [J], where the contact model defines one."""
        raise InvalidInput(f"energy is defined for the compliant contact, not the "
                           f"{self.contact} one")

    def portable(self):
        """What a pickled front keeps of its engine: by default its name (rebuilt)."""
        return self.name

    @classmethod
    def unavailable(cls, world: PlantWorld | None) -> str:
        """Why this engine cannot run the world (None: any world); "" when it can."""
        return ""

    @abstractmethod
    def dynamics(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 mask: np.ndarray, resolve: bool) -> ContactDynamics:
        """Constrained forward dynamics; changes nothing but scratch buffers.

        Args:
            t: Time [s].
            q: Configuration, a checked float vector (nq).
            v: Velocity (nv).
            tau: Joint torque (nv) [N or N m].
            mask: Constraints to impose (m bools).
            resolve: Drop the constraints whose λ_i would be negative (unilateral).

        Returns:
            The dynamics with ``f = None`` (the front applies T).
        """

    def sample(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
               mask: np.ndarray, resolve: bool) -> SampleForces:
        """The forces of :meth:`dynamics` that a closed loop records at each sample.

        Same arguments; the arrays may be the engine's buffers (valid until its next
        call), so that the loop copies only what it keeps.
        """
        d = self.dynamics(t, q, v, tau, mask, resolve)
        return SampleForces(d.F, d.phi, d.lam, d.active)

    @abstractmethod
    def advance(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int, contacts: ContactSet) -> tuple[np.ndarray, np.ndarray]:
        """Integrate [t, t + dt] by ``substeps`` RK4 substeps with τ held.

        Lift-offs and touch-downs go through ``contacts``. q, v and tau are what the
        caller gave when the backend checks them itself (see the compiled engine), else
        checked float vectors.

        Returns:
            (q, v) at t + dt, new arrays.
        """

    @property
    def checks_state(self) -> bool:
        """Whether :meth:`advance` checks q, v and τ itself (the front then does not)."""
        return False


def check_rank(q, D, J, w, idx) -> None:
    """Raise SingularJacobian when D J of the constraints idx lost rank."""
    if not idx:
        return
    A = D[idx] @ J
    sv = np.linalg.svd(A, compute_uv=False)
    scale = float(np.max(w[idx])) * float(np.linalg.norm(J, 2))
    if not sv[-1] > 1e-9 * scale:
        raise SingularJacobian(
            f"the contact Jacobian D J of constraints {idx} lost rank at q = "
            f"{np.round(q, 6).tolist()} (singular values {sv.tolist()})",
            float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"))


def not_finite(t: float, name: str, value: np.ndarray, q, v) -> SimulationDiverged:
    """The error of dynamics whose output ``name`` is not finite."""
    return SimulationDiverged(
        f"the plant dynamics are not finite at t = {t} ({name} = {value.tolist()}); is the "
        "contact Jacobian singular?", t, (t, np.array(q), np.array(v)))


def failed(err, t: float, q, v, dt, substeps) -> SimulationDiverged:
    """The error of a substep that raised ``err`` (one of :data:`FAILURES`)."""
    return SimulationDiverged(
        f"the plant failed at t = {t:.6g} s: {err}. Likely cause: the robot reached a "
        "singular contact configuration, or a step too large for the dynamics (dt = "
        f"{dt:g} s, {substeps} substep(s)).", t, (t, np.array(q), np.array(v)))


def diverged(what: str, t: float, q, v, dt, substeps) -> SimulationDiverged:
    """The error of a state that became non-finite or left its surfaces."""
    return SimulationDiverged(
        f"simulation diverged at t = {t:.6g} s: {what}. Likely causes: an integration "
        f"step too large for the dynamics (dt = {dt:g} s, {substeps} substep(s)), or a "
        "controller boundary layer Δ too thin for the sample time, so that the torque "
        "chatters; also check that the initial state lies on the surfaces "
        "(Plant.project, Plant.consistent_velocity). The last finite state is attached.",
        t, (t, np.array(q), np.array(v)))


def residual_exceeded(i: int, phi: float, max_residual: float, t: float, q, v, dt,
                      substeps) -> SimulationDiverged:
    """The error of an active |φ_i| above max_residual."""
    return diverged(f"constraint {i} has |φ| = {phi:.3g} > max_residual = {max_residual:g}",
                    t, q, v, dt, substeps)
