"""A compliant contact plant (``[plant.contact] kind = "compliant"``): the front.

Each surface is a spring-damper that never pulls: with the penetration d_i = φ_i/‖∇φ_i‖
(φ_i > 0 inside the material) and its rate ḋ_i = D_i ṗ/‖∇φ_i‖, N_i = max(0, k d_i + c ḋ_i)
for d_i > 0, else 0; F = Dᵀ λ + μ t̂ Σ N_i with λ_i = N_i/‖∇φ_i‖, and M q̈ = τ - f̄ - C v
- g - Jᵀ F (Eq. 1) by RK4 on the Lie group, τ held. :class:`CompliantPlant` checks the
calls, keeps the events and runs an engine of :mod:`vsc_force.plant.backends.compliant`
(compiled when it can, numpy otherwise).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from ..exceptions import ScenarioError
from ..model.coordinates import ConstraintCoordinates
from ..validation import integer, real, vector
from .backends.compliant import CompliantReference, CompliantWorld, compliant_engine
from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent
from .front import ContactDynamics, Plant

CONTACT_KINDS = ("rigid", "compliant")

CONTACT_KEYS = {"rigid": (), "compliant": ("stiffness", "damping")}



class CompliantPlant:
    """The true robot on compliant surfaces, with the public face of :class:`Plant`.

    Args:
        rigid: The rigid plant of the same world (robot, frame, surfaces, friction,
            disturbance, sliding regularization); kept for :meth:`project` and
            :meth:`consistent_velocity`.
        stiffness: k > 0 [N/m].
        damping: c ≥ 0 [N s/m].
        jit: None: the compiled engine when it can run the world, else numpy; True:
            compiled or InvalidInput; False: numpy.
    """

    def __init__(self, rigid: Plant, stiffness: float, damping: float,
                 jit: bool | None = None):
        self.rigid = rigid
        self.robot, self.frame, self.frame_id = rigid.robot, rigid.frame, rigid.frame_id
        self.surfaces, self.friction = rigid.surfaces, rigid.friction
        self.disturbance = rigid.disturbance
        self.sliding_regularization = rigid.sliding_regularization
        self.stiffness = real(stiffness, "plant.contact.stiffness", positive=True,
                              error=ScenarioError)
        self.damping = real(damping, "plant.contact.damping", nonnegative=True,
                            error=ScenarioError)
        self.unilateral = True
        self._model = rigid.robot.model
        world = CompliantWorld(
            model=self._model, frame_id=self.frame_id, surfaces=self.surfaces,
            friction=self.friction, sliding_regularization=self.sliding_regularization,
            disturbance=(None if rigid.disturbance is None or rigid.disturbance.is_zero
                         else rigid.disturbance),
            stiffness=self.stiffness, damping=self.damping)
        self._world = world
        self._reference = CompliantReference(world)
        self._engine, self.jit_reason = compliant_engine(world, jit)
        self._data = self._model.createData()
        self.reset()

    def __getstate__(self):
        # The compiled engine holds addresses into its own buffers: a copy (deepcopy,
        # pickle) builds its own engine.
        state = self.__dict__.copy()
        state["_engine"] = self._engine.path
        return state

    def __setstate__(self, state):
        path = state.pop("_engine")
        self.__dict__.update(state)
        self._engine, reason = compliant_engine(self._world,
                                                None if path == "compiled" else False)
        if path == "compiled" and reason:  # e.g. unpickled where numba is missing
            self.jit_reason = reason

    @property
    def path(self) -> str:
        """What :meth:`advance` and :meth:`dynamics` run: ``"compiled"`` or ``"numpy"``."""
        return self._engine.path

    @property
    def m(self) -> int:
        """Number of surfaces."""
        return self.surfaces.m

    @property
    def nv(self) -> int:
        """Number of joint velocities."""
        return self.robot.nv

    @property
    def nq(self) -> int:
        """Number of configuration coordinates."""
        return self.robot.nq

    @property
    def active(self) -> np.ndarray:
        """Which surfaces are penetrated (m, bool; a copy; all before the first step)."""
        return np.ones(self.m, dtype=bool) if self._active is None else self._active.copy()

    def reset(self, q: np.ndarray | None = None) -> None:
        """Clear the event list (the contact state follows the configuration)."""
        self.events: list[ContactEvent] = []
        self._active: np.ndarray | None = None
        if q is not None:
            self._active = self._depth(np.asarray(q, float)) > 0.0

    def _depth(self, q: np.ndarray) -> np.ndarray:
        return self._reference.contact(q, np.zeros(self.nv)).d

    def penetration(self, q: np.ndarray) -> np.ndarray:
        """max(0, d_i) (m) [m] at q."""
        return np.maximum(0.0, self._depth(np.asarray(q, float)))

    # ------------------------------------------------------------ public face
    def dynamics(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 T: np.ndarray | None = None,
                 active: Sequence[bool] | None = None) -> ContactDynamics:
        """Forward dynamics at (q, v, τ, t); ``active`` is ignored (the penetration decides).

        Returns:
            The rigid plant's fields; ``residual`` is zero and ``active`` marks the
            surfaces that push.

        Raises:
            InvalidInput: A shape is wrong or a value is not finite.
            SimulationDiverged: The dynamics are not finite at this state.
        """
        t = real(t, "t [s]")
        q, v, tau = self._inputs(q, v, tau)
        T = self.rigid.selection_matrix(T)
        out = self._engine.dynamics(t, q, v, tau)
        return out if T is None else replace(out, f=T @ out.F)

    def sample(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray):
        """F, Φ, λ and the pushing set of :meth:`dynamics` at a state the plant returned.

        The closed loop's reading at each sample (``simulate``, ``advance_sampling``): no
        input checks (q, v come from :meth:`advance`, τ from the controller) and the
        arrays may be the engine's buffers, valid until the plant's next call.

        Raises:
            SimulationDiverged: The dynamics are not finite at this state.
        """
        return self._engine.sample(t, q, v, tau)

    def _inputs(self, q, v, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nq, nv = self.nq, self.nv
        return (np.ascontiguousarray(vector(q, f"q (nq = {nq})", nq)),
                np.ascontiguousarray(vector(v, f"v (nv = {nv})", nv)),
                np.ascontiguousarray(vector(tau, f"tau (nv = {nv})", nv)))

    def advance(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """RK4 over [t, t + dt] in ``substeps`` steps with τ held (events at substep ends).

        Raises:
            InvalidInput: A shape is wrong, a value is not finite, dt ≤ 0 or substeps < 1.
            SimulationDiverged: The state became non-finite (carries the last finite one).
        """
        t = real(t, "t [s]")
        q, v, tau = self._inputs(q, v, tau)
        dt = real(dt, "dt", positive=True)
        substeps = integer(substeps, "substeps", minimum=1)
        return self._engine.advance(t, q, v, tau, dt, substeps, self._active, self._record)

    def _record(self, t: float, now: np.ndarray) -> None:
        """The engine's report of the penetrated set at t: events where it changed."""
        before = now if self._active is None else self._active
        for i in np.flatnonzero(now != before):
            self.events.append(ContactEvent(time=float(t), kind=TOUCH_DOWN if now[i]
                                            else LIFT_OFF, constraint=int(i)))
        self._active = np.array(now, dtype=bool)

    def project(self, q_guess: np.ndarray, coordinates: ConstraintCoordinates | None = None,
                keep: Sequence[int] = ()) -> np.ndarray:
        """The rigid plant's projection onto Φ = 0 (zero penetration)."""
        return self.rigid.project(q_guess, coordinates, keep)

    def consistent_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The rigid plant's: v with Φ̇ = 0 for every surface."""
        return self.rigid.consistent_velocity(q, v)

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """½ vᵀ M v + Σ ½ k d_i² (d_i > 0) [J]: conserved without gravity, damping, friction."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        M = pin.crba(self._model, self._data, q)
        M = np.triu(M) + np.triu(M, 1).T
        d = np.maximum(0.0, self._depth(q))
        return float(0.5 * v @ M @ v + 0.5 * self.stiffness * d @ d)


def contact_plant(spec: Mapping | None, rigid: Plant, key: str = "plant.contact"):
    """The plant a ``[plant.contact]`` table asks for: ``rigid`` itself or a compliant one.

    Raises:
        ScenarioError: An unknown kind or key, or a stiffness/damping out of range.
    """
    if not spec:
        return rigid
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{key}: expected a table with a kind in {list(CONTACT_KINDS)}")
    kind = spec.get("kind", "rigid")
    if kind not in CONTACT_KINDS:
        raise ScenarioError(f"{key}.kind: expected one of {list(CONTACT_KINDS)}, got {kind!r}")
    for name in spec:
        if name != "kind" and name not in CONTACT_KEYS[kind]:
            raise ScenarioError(f"{key}: unknown key {name!r} for kind {kind!r}; valid keys "
                                f"are {['kind', *CONTACT_KEYS[kind]]}")
    if kind == "rigid":
        return rigid
    if "stiffness" not in spec:
        raise ScenarioError(f"{key}.stiffness: a compliant contact needs a stiffness [N/m]")
    return CompliantPlant(rigid, spec["stiffness"], spec.get("damping", 0.0))

