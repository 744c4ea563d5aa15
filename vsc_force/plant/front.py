"""The true robot that the controller acts on: :class:`Plant`, one front over every engine.

The front validates its parameters once (:class:`~.parameters.PlantParameters`), checks
every call's inputs, holds the contact state and its events (the imposed set of the rigid
contact, :class:`~.contacts.ContactSet`, or the surfaces a compliant or MuJoCo contact
touches, :class:`~.contacts.ObservedContacts`) and projects states onto the surfaces;
the dynamics and the integration run in an engine chosen once at construction
(:mod:`.backends`): the rigid contact of Eq. (1) with Eq. (3) (compiled or reference), the
compliant contact (compiled or reference) or MuJoCo. The models are derived in
docs/plant.md, docs/sensing.md and docs/mujoco.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..exceptions import (
    FrozenParameter,
    InvalidInput,
    InvalidSurface,
    ProjectionFailed,
    ScenarioError,
    SingularJacobian,
)
from ..model.coordinates import ConstraintCoordinates
from ..model.disturbances import Disturbance
from ..model.forces import DEFAULT_SLIDING_REGULARIZATION
from ..model.robot import Robot
from ..model.surfaces import Surface, SurfaceStack
from ..validation import integer, plain_vectors, real, shown, vector
from . import backends
from .backends.base import PlantBackend
from .contact_geometry import ContactGeometry
from .contacts import PROJECTION_TOL, project_minimal_norm, project_velocity
from .events import ContactEvent
from .parameters import (
    DEFAULT_BAUMGARTE_DAMPING,
    DEFAULT_BAUMGARTE_FREQUENCY,
    DEFAULT_MAX_RESIDUAL,
    ContactDynamics,
    PlantParameters,
    PlantWorld,
    SampleForces,
)

_PROJECTION_ACCEPT = 1e-10
_PROJECTION_ITERATIONS = 100
_set = object.__setattr__


class Plant:
    """The true robot of Eq. (1) on its true surfaces, simulated by one engine.

    Everything is fixed at construction: assigning an attribute raises
    :class:`~vsc_force.exceptions.FrozenParameter` (a different world is a new Plant).

    Args:
        robot: The true robot (its own ``pin.Data`` is created; ``robot.data`` is not
            touched).
        frame: Contact frame name.
        surfaces: The true surfaces Φ (m ≤ 3), a stack or a sequence.
        friction: Coulomb coefficient μ ≥ 0 of every surface.
        disturbance: Joint-space disturbance f̄(t), or None.
        unilateral: Contacts can lift off and touch down again (Section 4); False keeps
            every constraint imposed (bilateral, λ may be negative).
        baumgarte_damping: ζ ≥ 0 [-].
        baumgarte_frequency: ω ≥ 0 [rad/s]; 0 disables the stabilization.
        sliding_regularization: v_reg > 0 [m/s]: below this sliding speed friction fades
            linearly to zero (``forces.sliding_direction``).
        max_residual: An active |φ_i| above this stops :meth:`advance` with
            :class:`SimulationDiverged` [units of φ].
        jit: ``None`` (default): the compiled engine when it can run this world, else
            the reference one; ``False``: the reference engine; ``True``: the compiled
            engine (raise when it is unavailable).
        backend: ``"compiled"`` or ``"reference"`` (``vsc_force.plant.backends.names()``);
            raise when it cannot run this world. Give ``jit`` or ``backend``, not both.
            :attr:`path` says which engine runs and :attr:`jit_reason` why not the
            compiled one. Not for MuJoCo.
        contact: ``"rigid"`` (Eq. 3 imposed, lift-off and touch-down events) or
            ``"compliant"`` (a spring-damper that never pulls, docs/sensing.md).
        stiffness: k > 0 of the compliant contact [N/m].
        damping: c ≥ 0 of the compliant contact [N s/m].
        engine: ``"pinocchio"`` (the contact above) or ``"mujoco"`` (MuJoCo's soft contact,
            docs/mujoco.md; ``contact`` must be ``"rigid"``).
        mujoco: The ``[plant.mujoco]`` options (``mujoco_model.MujocoOptions``), or None.
        timestep: MuJoCo's step h [s] when the options give none (default 0.3125 ms).
        max_penetration: A MuJoCo penetration beyond this stops :meth:`advance` [m].
        check_at: A configuration (nq) at which the MuJoCo model is checked against
            Pinocchio's (``mujoco_model.check_model``); None skips.

    Raises:
        InvalidInput: A parameter is out of range, the disturbance has the wrong nv, or
            the requested engine is unavailable (the message says why).
        UnknownFrame: The frame does not exist (the message lists the frames).
        InvalidSurface: The surfaces are not 1 to 3 surfaces.
        ScenarioError: A compliant contact without a positive stiffness.
        MujocoUnavailable, MujocoModelError: MuJoCo is missing or cannot build the world.
    """

    def __init__(self, robot: Robot, frame: str, surfaces: SurfaceStack | Sequence[Surface],
                 friction: float = 0.0, disturbance: Disturbance | None = None, *,
                 unilateral: bool = True,
                 baumgarte_damping: float = DEFAULT_BAUMGARTE_DAMPING,
                 baumgarte_frequency: float = DEFAULT_BAUMGARTE_FREQUENCY,
                 sliding_regularization: float = DEFAULT_SLIDING_REGULARIZATION,
                 max_residual: float = DEFAULT_MAX_RESIDUAL, jit: bool | None = None,
                 backend: str | None = None, contact: str = "rigid",
                 stiffness: float | None = None, damping: float = 0.0,
                 engine: str = "pinocchio", mujoco=None, timestep: float | None = None,
                 max_penetration: float = 0.005, check_at: np.ndarray | None = None):
        if not isinstance(robot, Robot):
            raise InvalidInput(f"robot must be a vsc_force Robot, got {type(robot).__name__}")
        frame_id = robot.frame_id(frame)
        if isinstance(surfaces, Surface):
            surfaces = [surfaces]
        if not isinstance(surfaces, SurfaceStack):
            surfaces = SurfaceStack(surfaces)
        parameters = PlantParameters(friction, unilateral, baumgarte_damping,
                                     baumgarte_frequency, sliding_regularization,
                                     max_residual)
        if disturbance is not None:
            if not isinstance(disturbance, Disturbance):
                raise InvalidInput(f"disturbance must be a Disturbance or None, got "
                                   f"{type(disturbance).__name__}")
            if disturbance.nv != robot.nv:
                raise InvalidInput(f"disturbance has nv = {disturbance.nv} entries but the "
                                   f"robot has nv = {robot.nv}")
        name, reason = self._engine_name(jit, backend)
        spec = self._engine_spec(name, contact, stiffness, damping, engine, mujoco,
                                 timestep, max_penetration, check_at)
        world = PlantWorld(robot=robot, model=robot.model, data=robot.model.createData(),
                           frame_id=frame_id, surfaces=surfaces,
                           geometry=ContactGeometry(surfaces),
                           disturbance=None if disturbance is None or disturbance.is_zero
                           else disturbance, parameters=parameters)
        built, why = backends.build(world, spec)
        _set(self, "frame", frame)
        _set(self, "disturbance", disturbance)
        _set(self, "_world", world)
        _set(self, "_spec", spec)
        _set(self, "_engine", built)
        _set(self, "jit_reason", reason or why)
        _set(self, "_contacts", built.contact_state())
        _set(self, "_shapes", ((robot.nq,), (robot.nv,)))
        built.reset(None, self._contacts)

    @staticmethod
    def _engine_spec(name, contact, stiffness, damping, engine, mujoco, timestep,
                     max_penetration, check_at) -> backends.EngineSpec:
        """The checked engine choice (contact model, simulator, their own parameters)."""
        if contact not in backends.CONTACTS:
            raise InvalidInput(f"contact must be one of {list(backends.CONTACTS)}, got "
                               f"{shown(contact)}")
        if engine not in backends.ENGINES:
            raise InvalidInput(f"engine must be one of {list(backends.ENGINES)}, got "
                               f"{shown(engine)}")
        if engine != "pinocchio":
            if contact != "rigid":
                raise InvalidInput(f"contact={contact!r}: the {engine} engine has its own "
                                   "contact model; use contact='rigid'")
            if name is not None:
                raise InvalidInput(f"backend/jit: the {engine} engine has no compiled and "
                                   "reference variants")
            return backends.EngineSpec(engine=engine, mujoco=mujoco, timestep=timestep,
                                       max_penetration=max_penetration, check_at=check_at)
        if contact == "compliant":
            if stiffness is None:
                raise ScenarioError("plant.contact.stiffness: a compliant contact needs a "
                                    "stiffness [N/m]")
            stiffness = real(stiffness, "plant.contact.stiffness", positive=True,
                             error=ScenarioError)
            damping = real(damping, "plant.contact.damping", nonnegative=True,
                           error=ScenarioError)
            return backends.EngineSpec(contact=contact, backend=name, stiffness=stiffness,
                                       damping=damping)
        return backends.EngineSpec(backend=name)

    @staticmethod
    def _engine_name(jit, backend) -> tuple[str | None, str]:
        """(the engine name or None for the default, the reason when jit=False)."""
        if jit not in (None, True, False):
            raise InvalidInput(f"jit must be None, True or False, got {shown(jit)}")
        if backend is not None:
            if jit is not None:
                raise InvalidInput(f"give jit or backend, not both (jit={jit!r}, "
                                   f"backend={backend!r})")
            if not isinstance(backend, str):
                raise InvalidInput(f"backend must be one of {backends.names()}, got "
                                   f"{shown(backend)}")
            return backend, "" if backend == "compiled" else f"backend={backend!r}"
        if jit is None:
            return None, ""
        return ("compiled", "") if jit else ("reference", "jit=False")

    def __getattr__(self, name: str):
        # The engine's own extras (MuJoCo's timestep, options, model_check_error, ...).
        if name.startswith("_") or "_engine" not in self.__dict__:
            raise AttributeError(name)
        try:
            return getattr(self.__dict__["_engine"], name)
        except AttributeError:
            raise AttributeError(f"'Plant' ({self.path} engine) has no attribute "
                                 f"{name!r}") from None

    def __setattr__(self, name, value):
        if name == "force_listener" and hasattr(self._engine, name):
            setattr(self._engine, name, value)  # MuJoCo's per-step force hook
            return
        raise FrozenParameter(f"Plant.{name} is fixed at construction; build a new "
                              f"Plant(..., {name}=...) for a different world")

    def __getstate__(self):
        # An engine may hold addresses into this plant's buffers (or MuJoCo's state): a
        # copy (deepcopy, pickle) builds its own engine on its own copy of the world.
        state = self.__dict__.copy()
        state["_engine"] = self._engine.portable()
        return state

    def __setstate__(self, state):
        name = state.pop("_engine")
        spec = state["_spec"]
        if spec.engine == "pinocchio":
            spec = replace(spec, backend=name, jit=None)
        try:
            engine, _ = backends.build(state["_world"], spec)
        except InvalidInput as err:  # e.g. unpickled where numba is missing
            engine, _ = backends.build(state["_world"], replace(spec, backend=None))
            state["jit_reason"] = str(err)
        self.__dict__.update(state, _engine=engine)

    # ------------------------------------------------------------------ what it is
    @property
    def parameters(self) -> PlantParameters:
        """The frozen parameters (friction, Baumgarte gains, ...)."""
        return self._world.parameters

    @property
    def backend(self) -> PlantBackend:
        """The engine that runs :meth:`dynamics` and :meth:`advance`."""
        return self._engine

    @property
    def path(self) -> str:
        """What runs :meth:`advance`: ``"compiled"``, ``"numpy"`` or ``"mujoco"``."""
        return self._engine.path

    contact = property(lambda self: self._engine.contact,
                       doc='The contact model: "rigid", "compliant" or "mujoco".')
    engine = property(lambda self: self._spec.engine, doc='"pinocchio" or "mujoco".')
    measures_penetration = property(
        lambda self: self._engine.measures_penetration,
        doc="Whether :meth:`penetration` is defined (the compliant and MuJoCo contacts).")

    robot = property(lambda self: self._world.robot, doc="The true robot.")
    frame_id = property(lambda self: self._world.frame_id, doc="Contact frame index.")
    surfaces = property(lambda self: self._world.surfaces, doc="The true surfaces Φ.")
    friction = property(lambda self: self.parameters.friction, doc="μ [-].")
    unilateral = property(lambda self: self.parameters.unilateral,
                          doc="Whether contacts can lift off.")
    baumgarte_damping = property(lambda self: self.parameters.baumgarte_damping,
                                 doc="ζ [-].")
    baumgarte_frequency = property(lambda self: self.parameters.baumgarte_frequency,
                                   doc="ω [rad/s].")
    sliding_regularization = property(lambda self: self.parameters.sliding_regularization,
                                      doc="v_reg [m/s].")
    max_residual = property(lambda self: self.parameters.max_residual,
                            doc="Divergence threshold on an active |φ_i|.")

    @property
    def m(self) -> int:
        """Number of constraints."""
        return self._world.m

    @property
    def nv(self) -> int:
        """Number of joint velocities."""
        return self._world.model.nv

    @property
    def nq(self) -> int:
        """Number of configuration coordinates."""
        return self._world.model.nq

    # ------------------------------------------------------------------ state
    @property
    def active(self) -> np.ndarray:
        """Which constraints are currently imposed (m, bool; a copy)."""
        return self._contacts.mask.copy()

    @property
    def events(self) -> list[ContactEvent]:
        """The lift-offs and touch-downs since the last :meth:`reset`."""
        return self._contacts.events

    def reset(self, q: np.ndarray | None = None) -> None:
        """Make every constraint active and clear the event list.

        Args:
            q: Optional initial configuration (nq). With it, a unilateral plant starts
                with the constraints whose contact point is clearly off the surface
                (φ_i(q) < -``TOUCH_DOWN_TOLERANCE``) released, so that a run can start in
                free motion above a surface.
        """
        if q is not None:
            q = np.asarray(q, dtype=float)
            self.robot.check_state(q)
        self._engine.reset(q, self._contacts)

    # ------------------------------------------------------------------ checks
    def _state(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        return (vector(q, f"q (nq = {self.nq})", self.nq),
                vector(v, f"v (nv = {self.nv})", self.nv))

    def selection_matrix(self, T) -> np.ndarray | None:
        """T checked as an m x 3 force selection (Eq. 4), or None."""
        if T is None:
            return None
        try:
            T = np.asarray(T, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(f"T must be an m x 3 matrix, got {shown(T)}") from None
        if T.ndim == 1 and T.shape == (3,) and self.m == 1:
            T = T[None, :]
        if T.shape != (self.m, 3) or not np.all(np.isfinite(T)):
            raise InvalidInput(f"T must be a finite m x 3 = {self.m} x 3 matrix (Eq. 4), "
                               f"got shape {T.shape}")
        return T

    # ------------------------------------------------------------------ dynamics
    def dynamics(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 T: np.ndarray | None = None,
                 active: Sequence[bool] | None = None) -> ContactDynamics:
        """Constrained forward dynamics at (q, v, τ, t); does not change the plant.

        Args:
            t: Time [s] (for f̄(t)).
            q: Configuration (nq).
            v: Velocity (nv).
            tau: Joint torque τ (nv) [N or N m].
            T: Force selection T (m x 3) of Eq. (4); the reading f = T F is returned.
            active: Constraints to impose (m bools), exactly; default the plant's active
                set, from which a unilateral plant drops the constraints whose λ_i would
                be negative, as :meth:`advance` would at this state.

        Returns:
            q̈, λ, F, f and the constraint terms and residuals.

        Raises:
            InvalidInput: A shape is wrong or a value is not finite.
            SingularJacobian: The contact Jacobian D J of the active constraints lost rank.
            SimulationDiverged: The dynamics are not finite at this state.
        """
        sq, sv = self._shapes
        if not (type(t) is float and plain_vectors((q, sq), (v, sv), (tau, sv))):
            t = real(t, "t [s]")
            q, v = self._state(q, v)
            tau = vector(tau, f"tau (nv = {self.nv})", self.nv)
        T = self.selection_matrix(T)
        if active is None:
            mask, resolve = self._contacts.mask, self.unilateral
        elif self._engine.active_argument == "refuse":
            raise InvalidInput(f"active: the {self.path} engine decides the contacts itself; "
                               "pass active=None")
        elif self._engine.active_argument == "ignore":
            mask, resolve = self._contacts.mask, False
        else:
            mask = np.asarray(active, dtype=bool).reshape(-1)
            if mask.shape != (self.m,):
                raise InvalidInput(f"active must be m = {self.m} booleans, got "
                                   f"{shown(active)}")
            resolve = False
        out = self._engine.dynamics(t, q, v, tau, mask, resolve)
        if T is None:
            return out
        return replace(out, f=T @ out.F)

    def sample(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> SampleForces:
        """F, Φ, λ and the active set of :meth:`dynamics` at a state the plant returned.

        The closed loop's reading at each sample (``simulate``): no input checks (q, v
        come from :meth:`advance`, τ from the controller) and the arrays may be the
        engine's buffers, valid until the plant's next call. F, Φ and λ are contiguous
        float64 vectors on every engine (the compiled loop reads them as they are).

        Raises:
            SingularJacobian: The contact Jacobian of the active constraints lost rank.
            SimulationDiverged: The dynamics are not finite at this state.
        """
        return self._engine.sample(t, q, v, tau, self._contacts.mask, self.unilateral)

    # ------------------------------------------------------------------ integration
    def advance(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Integrate over [t, t + dt] with τ held constant (zero-order hold).

        Each of the ``substeps`` substeps of length h = dt/substeps is one RK4 step on
        the Lie group with the active set fixed. At the start of a substep a unilateral
        plant releases every constraint whose λ_i < 0 (a lift-off event); at its end a
        released constraint with φ_i ≥ 0 is re-imposed by a plastic impact (a
        touch-down event). Events go to :attr:`events`.

        Args:
            t: Time at the start [s].
            q: Configuration at t (nq).
            v: Velocity at t (nv).
            tau: Torque held over the period (nv).
            dt: Sample period [s] (> 0).
            substeps: Number of RK4 substeps (≥ 1).

        Returns:
            (q, v) at t + dt, new arrays.

        Raises:
            InvalidInput: A shape is wrong, a value is not finite, dt ≤ 0 or
                substeps < 1.
            SimulationDiverged: The state became non-finite or an active |φ_i| exceeded
                ``max_residual``; carries the time and the last finite state.
        """
        if not (type(t) is float and t - t == 0.0):  # the checks below name what is wrong
            t = real(t, "t [s]")
        if not (type(dt) is float and dt > 0.0 and dt - dt == 0.0):
            dt = real(dt, "dt [s]", positive=True)
        if not (type(substeps) is int and substeps >= 1):
            substeps = integer(substeps, "substeps", minimum=1)
        engine = self._engine
        if not engine.checks_state:
            q, v = self._state(q, v)
            tau = vector(tau, f"tau (nv = {self.nv})", self.nv)
        return engine.advance(t, q, v, tau, dt, substeps, self._contacts)

    # ------------------------------------------------------------------ initial state
    def project(self, q_guess: np.ndarray, coordinates: ConstraintCoordinates | None = None,
                keep: Sequence[int] = ()) -> np.ndarray:
        """Project a configuration guess onto Φ(p(q)) = 0 (every surface).

        Damped Newton in the tangent space (``pin.integrate``). Without coordinates the
        step is the minimal-norm correction -A⁺Φ with A = D J. With coordinates (any
        :class:`ConstraintCoordinates`; they are rebuilt on this plant's true surfaces and
        robot) the Ψ components listed in ``keep`` are held at their values at
        ``q_guess``, through ``ConstraintCoordinates.solve(..., rows=...)``.

        Args:
            q_guess: Configuration guess (nq).
            coordinates: Ψ definitions, needed for ``keep``.
            keep: Indices k of Ψ (0 ≤ k < nv - m) to keep fixed.

        Returns:
            q on the surfaces (nq).

        Raises:
            InvalidInput: Bad q_guess, keep without coordinates, an index out of range or
                coordinates for another frame.
            ProjectionFailed: Newton did not converge; the message gives the final
                residual.
        """
        q = np.asarray(q_guess, dtype=float)
        self.robot.check_state(q)
        keep = [integer(k, "keep index") for k in keep]
        if coordinates is None:
            if keep:
                raise InvalidInput("keep needs the coordinates that define Psi")
            try:
                q_out, residual = project_minimal_norm(self._world, q, _PROJECTION_ITERATIONS)
            except InvalidSurface as exc:
                raise ProjectionFailed(f"could not project q onto the surfaces: {exc}") \
                    from exc
            if residual <= _PROJECTION_ACCEPT:
                return q_out
            raise ProjectionFailed(
                f"could not project q_guess = {np.round(q, 6).tolist()} onto the surfaces: "
                f"final residual max|Φ| = {residual:.3g} after {_PROJECTION_ITERATIONS} "
                "damped Newton iterations; start closer to the surfaces")
        return self._project_keeping(q, coordinates, keep)

    def _project_keeping(self, q, coordinates, keep: list[int]) -> np.ndarray:
        m = self.m
        if not isinstance(coordinates, ConstraintCoordinates):
            raise InvalidInput(f"coordinates must be ConstraintCoordinates, got "
                               f"{type(coordinates).__name__}")
        if coordinates.frame_id != self.frame_id:
            raise InvalidInput(f"coordinates are for frame {coordinates.frame!r}, the plant's "
                               f"contact frame is {self.frame!r}")
        bad = [k for k in keep if not 0 <= k < self.nv - m]
        if bad:
            raise InvalidInput(f"keep index {bad[0]} is out of range: Psi has nv - m = "
                               f"{self.nv - m} components (0 to {self.nv - m - 1})")
        coords = coordinates.with_surfaces(self.surfaces, self.robot)
        try:
            target = coords.value(q)
            target[:m] = 0.0
            rows = list(range(m)) + [m + k for k in keep]
            q_out, _ = coords.solve(target, q, rows=rows, tol=PROJECTION_TOL,
                                    max_iterations=_PROJECTION_ITERATIONS)
            err = coords.value(q_out)[rows] - target[rows]
        except (InvalidSurface, SingularJacobian, np.linalg.LinAlgError) as exc:
            raise ProjectionFailed(f"could not project q onto the surfaces: {exc}") from exc
        residual = float(np.max(np.abs(err))) if np.all(np.isfinite(err)) else float("inf")
        if not residual <= _PROJECTION_ACCEPT:
            raise ProjectionFailed(
                f"could not project q_guess = {np.round(q, 6).tolist()} onto the surfaces "
                f"keeping Psi components {keep}: final residual {residual:.3g} (|Φ| = "
                f"{np.abs(err[:m]).tolist()}) after {_PROJECTION_ITERATIONS} damped Newton "
                "iterations; start closer to the surfaces or keep fewer components")
        return q_out

    def consistent_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Project v onto {D J v = 0} for the active constraints, in the M metric.

        v⁺ = v - M⁻¹Aᵀ(AM⁻¹Aᵀ)⁻¹A v with A = D J: the velocity a plastic impact would leave
        (the change M (v⁺ - v) = -Aᵀ(...) is a normal impulse).

        Args:
            q: Configuration (nq), on the surfaces.
            v: Velocity guess (nv).

        Returns:
            A velocity with Φ̇ = 0 (nv).
        """
        q, v = self._state(q, v)
        idx = self._contacts.idx
        if not idx:
            return v.copy()
        return project_velocity(self._world, q, v, idx)[0]

    # ------------------------------------------------------------------ contact extras
    def penetration(self, q: np.ndarray) -> np.ndarray:
        """How deep the contact point is in each surface at q (m) [m], 0 where apart.

        The compliant contact's max(0, φ_i/‖∇φ_i‖), MuJoCo's own distance; the rigid
        contact does not penetrate (:attr:`measures_penetration` is False; this raises
        InvalidInput).
        """
        return self._engine.penetration(q)

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """½ vᵀ M v + Σ ½ k d_i² [J] of the compliant contact (InvalidInput otherwise)."""
        return self._engine.energy(q, v)
