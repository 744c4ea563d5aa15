"""The robust VSC motion and force controller of Theorem 1: gains, state, log and step.

:class:`VscController` checks each sample's inputs once (:mod:`.inputs`), keeps ∫e_f
and the sample clock, and computes τ of Eq. (23) by one of two implementations: the
literal law of :mod:`.law` (numpy, always available) or the compiled step of
:mod:`.compiled` (numba, when installed and the controller's parts are supported;
``controller.path`` says which runs and ``controller.jit_reason`` why not the compiled
one). docs/theory.md derives the law and maps each equation to its code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidInput, SingularJacobian
from ..model.coordinates import ConstraintCoordinates
from ..model.forces import ForceSelection
from ..model.trajectories import Trajectory
from ..validation import real, vector
from . import law
from .bounds import RobustBounds
from .inputs import StepInputs, raise_not_finite

if TYPE_CHECKING:
    from .conditioning import ConditionedController

CONTROLLER_KINDS = ("vsc", "nominal", "none")


def _diagonal(value, name: str, dim: int) -> np.ndarray:
    """A diagonal gain: positive numbers of length dim, or one number for all of them."""
    if np.ndim(value) == 0 and not isinstance(value, str | bytes):
        value = [real(value, name, positive=True)] * dim
    return vector(value, name, dim, positive=True)


@dataclass(frozen=True)
class Gains:
    """Controller gains of Eqs. (21)-(25) and Remark 6 (diagonal gain matrices).

    Attributes:
        Kf: Diagonal of K_f (m), force-integral weight [1/s per N ... as r_f units].
        Kp: Diagonal of K_p (nv - m) [1/s].
        Ks: Diagonal of K_s (nv), the linear feedback on s.
        eps1: ε1 > 0 of Eq. (25).
        boundary_layer: Δ > 0 of Remark 6.
    """

    Kf: np.ndarray
    Kp: np.ndarray
    Ks: np.ndarray
    eps1: float
    boundary_layer: float

    @classmethod
    def build(cls, m: int, nv: int, Kf, Kp, Ks, eps1: float, boundary_layer: float) -> Gains:
        """Check and broadcast gains for m constraints and nv joints.

        Raises:
            InvalidInput: A gain of the wrong length or not positive (names it).
        """
        return cls(Kf=_diagonal(Kf, "Kf", m), Kp=_diagonal(Kp, "Kp", nv - m),
                   Ks=_diagonal(Ks, "Ks", nv), eps1=real(eps1, "eps1", positive=True),
                   boundary_layer=real(boundary_layer, "boundary_layer Δ", positive=True))


@dataclass
class ControllerLog:
    """What the controller computed at its last step (for recording and plots).

    Attributes:
        r_p: Ψ(q) (nv - m).
        r_pd: Desired Ψ (nv - m).
        e_p: Position error (nv - m).
        e_f: Force error (m) [N].
        f_d: Desired force (m) [N].
        s: Switching function (nv).
        eps: ε of Eq. (25).
        phi_hat: Φ̂(p(q)) (m), the estimated constraint value.
    """

    r_p: np.ndarray
    r_pd: np.ndarray
    e_p: np.ndarray
    e_f: np.ndarray
    f_d: np.ndarray
    s: np.ndarray
    eps: float = 0.0
    phi_hat: np.ndarray = field(default_factory=lambda: np.zeros(0))


class VscController:
    """Discrete-time VSC controller: called once per sample, torque held (ZOH).

    The models, gains, bounds and trajectories are fixed at construction (read-only
    attributes): build a new controller to change them.

    Args:
        coordinates: Constraint coordinates on the controller's *estimated* robot model and
            *estimated* surfaces Φ̂ (this is Ĵ_q).
        force_selection: The force reading's selection T (Eq. 4).
        gains: Controller gains.
        bounds: Robust bounds δ_M, δ_C, δ_g, δ_B, δ_F, γ (Eq. 14, 20).
        position_trajectory: r_pd(t) (dimension nv - m).
        force_trajectory: f_d(t) (dimension m) [N].
        kind: ``"vsc"`` (Theorem 1), ``"nominal"`` (ε = 0, computed torque) or ``"none"``
            (τ = 0).
        jit: Use the compiled step: ``None`` (default) when available, ``False`` never,
            ``True`` always (raise when it is unavailable).

    Raises:
        InvalidInput: A wrong kind, dimension or gain length, or ``jit=True`` where the
            compiled step is unavailable (the message says why).
        AssumptionViolated: γ ≥ 1 (Eq. 20).
    """

    def __init__(self, coordinates: ConstraintCoordinates, force_selection: ForceSelection,
                 gains: Gains, bounds: RobustBounds, position_trajectory: Trajectory,
                 force_trajectory: Trajectory, kind: str = "vsc", *, jit: bool | None = None):
        if kind not in CONTROLLER_KINDS:
            raise InvalidInput(f"controller kind must be one of {list(CONTROLLER_KINDS)}, "
                               f"got {kind!r}")
        m, nv = coordinates.m, coordinates.nv
        if position_trajectory.dim != nv - m:
            raise InvalidInput(f"the position trajectory must have nv - m = {nv - m} "
                               f"components, got {position_trajectory.dim}")
        if force_trajectory.dim != m:
            raise InvalidInput(f"the force trajectory must have m = {m} components, got "
                               f"{force_trajectory.dim}")
        for name, arr, dim in (("Kf", gains.Kf, m), ("Kp", gains.Kp, nv - m),
                               ("Ks", gains.Ks, nv)):
            if arr.size != dim:
                raise InvalidInput(f"{name} must have length {dim}, got {arr.size}")
        bounds.check()
        self._coordinates = coordinates
        self._force_selection = force_selection
        self._gains = gains
        self._bounds = bounds
        self._position_trajectory = position_trajectory
        self._force_trajectory = force_trajectory
        self._kind = kind
        self.m, self.nv = m, nv
        self._inputs = StepInputs(coordinates.robot.nq, nv, m)
        self._fast = None
        if jit is False:
            self.jit_reason = "jit=False"
        else:
            from ..kernels import build_fast_step

            self._fast, self.jit_reason = build_fast_step(self)
            if jit and self._fast is None:
                raise InvalidInput(f"the compiled controller step is unavailable: "
                                   f"{self.jit_reason}")
        self.reset()

    # ------------------------------------------------------------------ configuration
    @property
    def coordinates(self) -> ConstraintCoordinates:
        """Ĵ_q's coordinates: the estimated robot model and surfaces."""
        return self._coordinates

    @property
    def force_selection(self) -> ForceSelection:
        """The force reading's selection T (Eq. 4)."""
        return self._force_selection

    @property
    def gains(self) -> Gains:
        """The gains of Eqs. (21)-(25)."""
        return self._gains

    @property
    def bounds(self) -> RobustBounds:
        """The robust bounds (Eq. 14, 20)."""
        return self._bounds

    @property
    def position_trajectory(self) -> Trajectory:
        """r_pd(t)."""
        return self._position_trajectory

    @property
    def force_trajectory(self) -> Trajectory:
        """f_d(t) [N]."""
        return self._force_trajectory

    @property
    def kind(self) -> str:
        """``"vsc"``, ``"nominal"`` or ``"none"``."""
        return self._kind

    @property
    def path(self) -> str:
        """Which implementation :meth:`step` runs: ``"compiled"`` or ``"numpy"``."""
        return "numpy" if self._fast is None else "compiled"

    def force_reading(self, q: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The reading f = T(x) F (Eq. 4) of a world contact force F at configuration q.

        T is the controller's own force selection at the contact point p(q), on the
        estimated surfaces (the rows the law compares with f_d).

        Args:
            q: Configuration (nq).
            F: Contact force on the tool in world coordinates (3) [N].

        Returns:
            f (m) [N].
        """
        c = self._coordinates
        F = vector(F, "F", 3)
        p = c.robot.frame_position(np.asarray(q, dtype=float), c.frame_id)
        return self._force_selection.matrix_at(c.surfaces, p) @ F

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Clear the force integral ∫e_f, the sample clock and the log."""
        self._integral = np.zeros(self.m)
        self._last_t: float | None = None  # the last accepted sample (numpy path)
        self._last_e_f: np.ndarray | None = None
        self._log: ControllerLog | None = None
        if self._fast is not None:
            self._fast.reset()

    @property
    def integral(self) -> np.ndarray:
        """∫ e_f dt so far (m) [N s], a copy."""
        if self._fast is not None:
            return self._fast.integral.copy()
        return self._integral.copy()

    def set_integral(self, value: np.ndarray) -> None:
        """Overwrite ∫ e_f dt (m) [N s], e.g. to clamp it (anti-windup, both paths)."""
        value = np.asarray(value, dtype=float).reshape(self.m)
        if self._fast is not None:
            self._fast.integral[:] = value
        else:
            self._integral = value.copy()

    @property
    def log(self) -> ControllerLog | None:
        """What the last :meth:`step` computed (a snapshot), or None before the first."""
        fast = self._fast
        if fast is None:
            return self._log
        if not fast.has_run:
            return None
        r_p, r_pd, e_p, e_f, f_d, s, phi_hat = fast.log_arrays()
        return ControllerLog(r_p=r_p, r_pd=r_pd, e_p=e_p, e_f=e_f, f_d=f_d, s=s,
                             eps=fast.eps, phi_hat=phi_hat)

    def log_gather(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Where the compiled step leaves its log, or None on the numpy path (read :attr:`log`).

        (W, idx): after each step, ``W.ravel()[idx]`` is (r_p, r_pd, e_p, e_f, f_d, s,
        phi_hat, ε) concatenated, for a loop that records every sample.
        """
        return None if self._fast is None else self._fast.log_gather()

    # ------------------------------------------------------------------ the step
    def step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Joint torque τ for the sample at time t (Eq. 23).

        Args:
            t: Sample time [s], not before the previous sample's.
            q: Measured configuration (nq).
            v: Measured velocity (nv).
            f: Force reading f = T F (m) [N].

        Returns:
            τ (nv), a new array, to be held until the next sample.

        Raises:
            InvalidInput: t, q, v or f of the wrong type or length, not finite, too
                large (``inputs.MAX_MAGNITUDE``) or t before the last sample; nothing
                changed.
            InvalidSurface: The contact point is where an estimated surface is not
                differentiable (a sphere's centre, a cylinder's axis).
            SingularJacobian: The torque is not finite because Ĵ_q is singular at q.
        """
        fast = self._fast
        if fast is not None:
            # The compiled step checks lengths, entries and the time order itself, before
            # it changes anything; only a t that is not a float is checked here first.
            if type(t) is not float:
                t, q, v, f = self._inputs(t, q, v, f, None)
            return fast.step(t, q, v, f)
        previous = self._last_t
        t, q, v, f = self._inputs(t, q, v, f, previous)
        self._last_t = t
        try:
            tau = self._numpy_step(t, 0.0 if previous is None else t - previous, q, v, f)
        except SingularJacobian:
            tau = None
        if tau is None or not np.all(np.isfinite(tau)) or not np.all(np.isfinite(self._log.s)):
            raise_not_finite(self._inputs.nq, self.nv, q, v, f)
        return tau

    def _numpy_step(self, t: float, dt: float, q: np.ndarray, v: np.ndarray,
                    f: np.ndarray) -> np.ndarray:
        """The literal law (:mod:`.law`) on the controller's state; dt since the last."""
        m, g = self.m, self.gains
        state = self.coordinates.evaluate(q, v, check=False)
        r_pd, dr_pd, ddr_pd = self.position_trajectory(t)
        f_d = self.force_trajectory(t)[0]
        err = law.errors(g.Kf, g.Kp, state.r[m:], state.r_dot[m:], f, r_pd, dr_pd, ddr_pd,
                         f_d, self._integral, dt, self._last_e_f)
        self._integral, self._last_e_f = err.integral, err.e_f
        log = ControllerLog(r_p=state.r[m:], r_pd=r_pd, e_p=err.e_p, e_f=err.e_f, f_d=f_d,
                            s=err.s, phi_hat=state.r[:m].copy())
        self._log = log
        T = self.force_selection.matrix(state.D)
        tau, log.eps = law.torque(self.kind, state, T, f, err, g.Ks, self.bounds, g.eps1,
                                  g.boundary_layer)
        return tau


def build_controller(coordinates: ConstraintCoordinates, force_selection: ForceSelection,
                     position_trajectory: Trajectory, force_trajectory: Trajectory,
                     bounds: RobustBounds, *, Kf: Sequence[float] | float,
                     Kp: Sequence[float] | float, Ks: Sequence[float] | float, eps1: float,
                     boundary_layer: float, kind: str = "vsc",
                     jit: bool | None = None, conditioned: bool = True,
                     force_input: Mapping | None = None,
                     torque_limits: str | Sequence[float] | None = "urdf",
                     sample_time: float | None = None) -> VscController | ConditionedController:
    """The controller for a loop of your own: by default the conditioned one ``simulate`` runs.

    With ``conditioned=True`` (the default) the law of Eq. (23) sits behind the input stage
    of :func:`~vsc_force.control.conditioning.condition`: a reading outside its range
    (2 max|f_d| + 10 N) is held for one sample then clamped, ∫e_f is clamped to Δ/K_f and
    held while the torque saturates, and τ is clipped to the URDF's effort limits. The
    result has the same ``step(t, q, v, f)`` and exposes the law's attributes (``log``,
    ``gains``, ``force_reading``, ...); its ``controller`` is the bare law. A spiky reading
    fed to the bare law (``conditioned=False``) goes straight into ε of Eq. (25) and into
    ∫e_f, which can throw the robot off the surface: ask for it only on purpose.

    Args:
        coordinates: Constraint coordinates on the estimated model and surfaces (Ĵ_q).
        force_selection: The reading's selection T (Eq. 4).
        position_trajectory: r_pd(t) (nv - m).
        force_trajectory: f_d(t) (m) [N].
        bounds: Robust bounds (Eq. 14, 20).
        Kf: K_f, one number or m [1/s].
        Kp: K_p, one number or nv - m [1/s].
        Ks: K_s, one number or nv.
        eps1: ε1 of Eq. (25).
        boundary_layer: Δ of Remark 6.
        kind: ``"vsc"``, ``"nominal"`` or ``"none"``.
        jit: The compiled step: None when available, False never, True always.
        conditioned: Return the conditioned stage (True) or the bare law (False).
        force_input: The keys of ``[controller.force_input]`` (docs/scenarios.md).
        torque_limits: ``"urdf"``, ``"none"``/None or nv limits [N or N m].
        sample_time: T_s [s], needed by ``force_input.filter_hz`` and ``damping``.

    Returns:
        A :class:`~vsc_force.control.conditioning.ConditionedController`, or the bare
        :class:`VscController` with ``conditioned=False``.

    Raises:
        InvalidInput: A bad gain, kind, dimension or conditioning key (named).
    """
    gains = Gains.build(coordinates.m, coordinates.nv, Kf, Kp, Ks, eps1, boundary_layer)
    law_ = VscController(coordinates, force_selection, gains, bounds, position_trajectory,
                         force_trajectory, kind, jit=jit)
    if not conditioned:
        if force_input is not None or sample_time is not None:
            raise InvalidInput("build_controller: force_input and sample_time belong to the "
                               "conditioned controller; drop them or set conditioned=True")
        return law_
    from .conditioning import condition

    return condition(law_, force_input, torque_limits, sample_time)
