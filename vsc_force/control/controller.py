"""The robust VSC motion and force controller of Theorem 1 (Eqs. 21-25, Remark 6).

Everything the controller uses is an estimate: its own robot model M̂, Ĉ, ĝ, its own
surfaces Φ̂ (hence Ĵ_q), zero friction (L̂ = D̂ᵀ) and no disturbance. It measures q, v
and the force reading f = T F.

Switching function (Eq. 21), with e_p = r_p - r_pd and e_f = f - f_d (Eq. 19):

    s = [s_f; s_p],   s_f = K_f ∫ e_f dt,   s_p = ė_p + K_p e_p.

Reference velocity and acceleration (Eq. 24):

    ṙ_eq = [-s_f; ṙ_pd - K_p e_p],   r̈_eq = [-K_f e_f; r̈_pd - K_p ė_p].

Torque (Eq. 23) with the boundary layer of Remark 6:

    τ = Ĵ_qᵀ (T1 + T2),
    T1 = M̂(r) r̈_eq + Ĉ(r, ṙ) ṙ_eq + ĝ(r) + B̂(r) f - K_s s,
    T2 = -ε s/‖s‖ for ‖s‖ > Δ,  -ε s/Δ for ‖s‖ ≤ Δ,

and ε at its lower bound (Eq. 25, with δ_F for δ_ḟ per the errata):

    ε = [δ_M ‖r̈_eq‖ + δ_C ‖ṙ_eq‖ + δ_g + δ_F + δ_B ‖f‖ + γ ‖T1‖ + ε1] / (1 - γ).

Fast path: the r-space matrices of Eq. (10) are never formed. With a = Ĵ_q⁻¹ ṙ_eq and
b = Ĵ_q⁻¹ (r̈_eq - dĴ_q/dt a), Ĵ_qᵀ T1 = M̂ b + Ĉ a + ĝ + Jᵀ D̂ᵀ (T D̂ᵀ)⁻¹ f - Ĵ_qᵀ K_s s,
and T1 = Ĵ_q⁻ᵀ (Ĵ_qᵀ T1), all from one LU factorization of Ĵ_q. Two implementations:

- compiled (:mod:`vsc_force.fast`, with numba, the extra ``fast``): three Pinocchio calls
  on the controller's own ``pin.Data`` and one kernel on preallocated buffers, used when
  numba is importable, ``VSC_FORCE_NO_JIT`` is not set and the controller's surfaces,
  Ψ and trajectories are supported (``controller.path`` says which path runs and
  ``controller.jit_reason`` why not the compiled one);
- numpy: :meth:`ConstraintCoordinates.evaluate` and a few numpy calls (always available).

:func:`reference_torque` evaluates Eqs. 21-25 literally with the matrices of
:mod:`vsc_force.model.transformed`; the tests hold both paths to it within 1e-10.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import LinAlgWarning, lu_factor, lu_solve

from ..exceptions import InvalidInput
from ..model.coordinates import ConstraintCoordinates, CoordinateState
from ..model.forces import ForceSelection
from ..model.trajectories import Trajectory
from ..model.transformed import transformed_dynamics
from .bounds import RobustBounds
from .step_checks import raise_bad_state, raise_not_finite


def _shape(x) -> tuple:
    return tuple(np.shape(x))


CONTROLLER_KINDS = ("vsc", "nominal", "none")


def _positive_vector(value, name: str, dim: int) -> np.ndarray:
    try:
        scalar = np.ndim(value) == 0
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be numbers, got {value!r}") from None
    if scalar:
        arr = np.full(dim, arr[0])
    if arr.size != dim:
        raise InvalidInput(f"{name} must have length {dim} (a scalar is broadcast), got "
                           f"{arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInput(f"{name} must be positive, got {arr.tolist()}")
    return arr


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
        eps1 = float(eps1)
        delta = float(boundary_layer)
        if not np.isfinite(eps1) or eps1 <= 0:
            raise InvalidInput(f"eps1 must be positive, got {eps1}")
        if not np.isfinite(delta) or delta <= 0:
            raise InvalidInput(f"boundary_layer (Δ) must be positive, got {delta}")
        return cls(Kf=_positive_vector(Kf, "Kf", m), Kp=_positive_vector(Kp, "Kp", nv - m),
                   Ks=_positive_vector(Ks, "Ks", nv), eps1=eps1, boundary_layer=delta)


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
        self._f_shape = (m,)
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

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Clear the force integral ∫e_f, the sample clock and the log."""
        self._integral = np.zeros(self.m)
        self._last_t: float | None = None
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

    # ------------------------------------------------------------------ the law
    def _errors(self, t: float, state: CoordinateState, f: np.ndarray):
        m, g = self.m, self.gains
        r_pd, dr_pd, ddr_pd = self.position_trajectory(t)
        f_d = self.force_trajectory(t)[0]
        r_p = state.r[m:]
        e_p = r_p - r_pd
        de_p = state.r_dot[m:] - dr_pd
        e_f = f - f_d
        # ∫ e_f dt by the trapezoidal rule over the controller's own samples.
        if self._last_t is not None:
            dt = t - self._last_t
            self._integral = self._integral + 0.5 * dt * (e_f + self._last_e_f)
        self._last_t, self._last_e_f = t, e_f
        s = np.concatenate([g.Kf * self._integral, de_p + g.Kp * e_p])         # Eq. 21
        rdot_eq = np.concatenate([-s[:m], dr_pd - g.Kp * e_p])                  # Eq. 24
        rddot_eq = np.concatenate([-g.Kf * e_f, ddr_pd - g.Kp * de_p])         # Eq. 24
        return r_p, r_pd, e_p, e_f, f_d, s, rdot_eq, rddot_eq

    def switching_unit(self, s: np.ndarray) -> np.ndarray:
        """s/‖s‖ outside the boundary layer, s/Δ inside (Remark 6)."""
        norm = float(np.linalg.norm(s))
        delta = self.gains.boundary_layer
        return s / norm if norm > delta else s / delta

    def step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Joint torque τ for the sample at time t (Eq. 23).

        Args:
            t: Sample time [s].
            q: Measured configuration (nq).
            v: Measured velocity (nv).
            f: Force reading f = T F (m) [N].

        Returns:
            τ (nv), a new array, to be held until the next sample.

        Raises:
            InvalidInput: The force reading does not have m components.
            InvalidSurface: The contact point is where an estimated surface is not
                differentiable (a sphere's centre, a cylinder's axis).
            InvalidInput: q or v of the wrong length, or a non-finite q, v or f.
            SingularJacobian: The torque is not finite because Ĵ_q is singular at q.
        """
        fast = self._fast
        if fast is not None:
            if type(f) is not np.ndarray or f.shape != self._f_shape:
                f = self._force_reading(f)
            return fast(t, q, v, f).copy()
        f = self._force_reading(f)
        robot = self.coordinates.robot
        if _shape(q) != (robot.nq,) or _shape(v) != (robot.nv,):
            raise_bad_state(robot.nq, robot.nv, q, v)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
            raise_not_finite(robot.nq, robot.nv, q, v, f)
        tau = self._numpy_step(t, q, v, f)
        if not np.all(np.isfinite(tau)) or not np.all(np.isfinite(self._log.s)):
            raise_not_finite(robot.nq, robot.nv, q, v, f)
        return tau

    def _numpy_step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        state = self.coordinates.evaluate(q, v, check=False)
        r_p, r_pd, e_p, e_f, f_d, s, rdot_eq, rddot_eq = self._errors(t, state, f)
        log = ControllerLog(r_p=r_p, r_pd=r_pd, e_p=e_p, e_f=e_f, f_d=f_d, s=s,
                            phi_hat=state.r[: self.m].copy())
        self._log = log
        if self.kind == "none":
            return np.zeros(self.nv)
        terms = state.terms
        with warnings.catch_warnings():  # a singular J^_q is reported by step()
            warnings.simplefilter("ignore", LinAlgWarning)
            lu = lu_factor(state.Jq, check_finite=False)
        a = lu_solve(lu, rdot_eq, check_finite=False)
        b = lu_solve(lu, rddot_eq - state.dJq @ a, check_finite=False)
        Dt = state.D.T
        T = self.force_selection.matrix(state.D)
        F_hat = Dt @ np.linalg.solve(T @ Dt, f)
        tau1 = (terms.M @ b + terms.C @ a + terms.g + terms.J.T @ F_hat
                - state.Jq.T @ (self.gains.Ks * s))
        if self.kind == "nominal":
            return tau1
        T1 = lu_solve(lu, tau1, trans=1, check_finite=False)
        eps = self.epsilon(rdot_eq, rddot_eq, f, T1)
        log.eps = eps
        return tau1 - eps * (state.Jq.T @ self.switching_unit(s))

    def _force_reading(self, f) -> np.ndarray:
        f = np.asarray(f, dtype=float).reshape(-1)
        if f.size != self.m:
            raise InvalidInput(f"force reading must have m = {self.m} components, got "
                               f"{f.size}")
        return f

    def epsilon(self, rdot_eq, rddot_eq, f, T1) -> float:
        """ε of Eq. (25) at its lower bound (δ_M multiplies ‖r̈_eq‖, errata)."""
        b = self.bounds
        return (b.delta_M * np.linalg.norm(rddot_eq) + b.delta_C * np.linalg.norm(rdot_eq)
                + b.delta_g + b.delta_F + b.delta_B * np.linalg.norm(f)
                + b.gamma * np.linalg.norm(T1) + self.gains.eps1) / (1.0 - b.gamma)


def reference_torque(controller: VscController, t: float, q: np.ndarray, v: np.ndarray,
                     f: np.ndarray, integral: np.ndarray | None = None) -> np.ndarray:
    """Eqs. (21)-(25) evaluated literally with the r-space matrices of Eq. (10).

    Independent of :meth:`VscController.step`'s fast path; used to test it. Does not
    change the controller's state.

    Args:
        controller: The controller whose models, gains and bounds are used.
        t: Time [s].
        q: Configuration.
        v: Velocity.
        f: Force reading (m) [N].
        integral: ∫ e_f dt to use (default the controller's current integral).
    """
    c = controller
    m, g, bnd = c.m, c.gains, c.bounds
    f = np.asarray(f, dtype=float).reshape(-1)
    st = c.coordinates.evaluate(q, v, check=False)
    T = c.force_selection.matrix(st.D)
    td = transformed_dynamics(st, L=st.D.T, T=T)           # L̂ = D̂ᵀ (μ̂ = 0)
    r_pd, dr_pd, ddr_pd = c.position_trajectory(t)
    f_d = c.force_trajectory(t)[0]
    e_p = st.r[m:] - r_pd
    de_p = st.r_dot[m:] - dr_pd
    e_f = f - f_d
    integ = c.integral if integral is None else np.asarray(integral, dtype=float)
    s = np.concatenate([np.diag(g.Kf) @ integ, de_p + np.diag(g.Kp) @ e_p])
    rdot_eq = np.concatenate([-s[:m], dr_pd - np.diag(g.Kp) @ e_p])
    rddot_eq = np.concatenate([-np.diag(g.Kf) @ e_f, ddr_pd - np.diag(g.Kp) @ de_p])
    T1 = td.M @ rddot_eq + td.C @ rdot_eq + td.g + td.B @ f - np.diag(g.Ks) @ s
    if c.kind == "none":
        return np.zeros(c.nv)
    if c.kind == "nominal":
        return st.Jq.T @ T1
    eps = (bnd.delta_M * np.linalg.norm(rddot_eq) + bnd.delta_C * np.linalg.norm(rdot_eq)
           + bnd.delta_g + bnd.delta_F + bnd.delta_B * np.linalg.norm(f)
           + bnd.gamma * np.linalg.norm(T1) + g.eps1) / (1 - bnd.gamma)
    ns = np.linalg.norm(s)
    T2 = -eps * (s / ns if ns > g.boundary_layer else s / g.boundary_layer)
    return st.Jq.T @ (T1 + T2)


def build_controller(coordinates: ConstraintCoordinates, force_selection: ForceSelection,
                     position_trajectory: Trajectory, force_trajectory: Trajectory,
                     bounds: RobustBounds, *, Kf: Sequence[float] | float,
                     Kp: Sequence[float] | float, Ks: Sequence[float] | float, eps1: float,
                     boundary_layer: float, kind: str = "vsc",
                     jit: bool | None = None) -> VscController:
    """Convenience constructor that checks and broadcasts the gains."""
    gains = Gains.build(coordinates.m, coordinates.nv, Kf, Kp, Ks, eps1, boundary_layer)
    return VscController(coordinates, force_selection, gains, bounds, position_trajectory,
                         force_trajectory, kind, jit=jit)
