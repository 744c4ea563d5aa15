"""The true constrained robot: forward dynamics, integration and contact events.

The plant is what the controller acts on: the true robot model, the true surfaces Φ, the
true friction coefficient μ and the disturbance f̄(t). At a state (q, v), a torque τ and a
time t it solves (Eq. 1 with Eq. 3)

    M(q) q̈ + C(q, v) v + g(q) + Jᵀ(q) F + f̄(t) = τ,   F = L(p, ṗ, μ) λ,

for q̈ and the multipliers λ of the active constraints, imposing each active φ_i(p(q)) = 0
at the acceleration level with Baumgarte stabilization

    φ̈_i = -2 ζ ω φ̇_i - ω² φ_i,   φ̈ = D p̈ + ṗᵀ∇²φ ṗ,   p̈ = J q̈ + J̇ v.

With q̈_free = M⁻¹(τ - C v - g - f̄) (``pin.aba``) and Y = M⁻¹ Jᵀ L (``pin.computeMinverse``)
this is the k x k system (D J Y) λ = Φ̈_free - Φ̈_target, q̈ = q̈_free - Y λ.

Friction is Coulomb's law through ``forces.interaction_matrix``: L = Dᵀ + μ t̂ (w ∘ s)ᵀ
with w_i = ‖∇φ_i‖, s_i = sgn λ_i and the regularized sliding direction
t̂ = v_t / max(‖v_t‖, v_reg) (Eq. 44 for the UMS-2). μ = 0 is exactly frictionless.

The state is integrated by fixed-step RK4 on the configuration Lie group (``pin.integrate``)
with τ held constant over a sample period split into substeps. Contacts are unilateral by
default: a constraint whose λ_i turns negative at the start of a substep is released
(free motion, ``pin.aba``), and a released constraint whose contact point reaches the
surface again (φ_i ≥ 0) is re-imposed with a plastic impact. See ``docs/plant.md``.

:meth:`Plant.advance` runs each RK4 stage as ``pin.aba`` (WORLD convention),
``pin.computeMinverse`` and one call of the compiled kernel of :mod:`.plant_kernel`, which
reads Pinocchio's buffers in place, when numba is available (``Plant.path``), and so does
:meth:`Plant.dynamics`; the numpy code of this module is the reference and the fallback.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import dsymm, dsymv

from ..exceptions import (
    InvalidInput,
    InvalidSurface,
    ProjectionFailed,
    SimulationDiverged,
    SingularJacobian,
)
from ..kernels import plant_stage as plant_kernel
from ..kernels.jit import jit_available
from ..model.coordinates import ConstraintCoordinates
from ..model.disturbances import Disturbance
from ..model.forces import DEFAULT_SLIDING_REGULARIZATION
from ..model.robot import Robot
from ..model.surfaces import Surface, SurfaceStack
from .contact_geometry import ContactGeometry, tangential_velocity
from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent

_WORLD = pin.Convention.WORLD
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

DEFAULT_STEP = 0.00125 / 4
"""Default integration substep [s]: the paper's 1.25 ms sample time split in 4."""

DEFAULT_BAUMGARTE_DAMPING = 1.0
"""Default Baumgarte damping ratio ζ [-]: critical damping, no overshoot."""

DEFAULT_BAUMGARTE_FREQUENCY = 100.0
"""Default Baumgarte natural frequency ω [rad/s]: a 10 ms time constant."""

DEFAULT_MAX_RESIDUAL = 1e-3
"""Default divergence threshold on |φ_i| of an active constraint [units of φ, m]."""

TOUCH_DOWN_TOLERANCE = 1e-9
"""Penetration φ_i [units of φ] that re-imposes a released constraint even if it never
separated (φ_i < 0) after its lift-off."""

_FAILURES = (SingularJacobian, InvalidSurface, np.linalg.LinAlgError, ZeroDivisionError)
"""What a substep may raise that :meth:`Plant.advance` reports as SimulationDiverged."""

_PROJECTION_TOL = 1e-12
_PROJECTION_ACCEPT = 1e-10
_PROJECTION_ITERATIONS = 100


@dataclass(frozen=True)
class ContactDynamics:
    """The plant's forward dynamics at one state (q, v), torque τ and time t.

    Attributes:
        a: q̈ (nv) [m/s² or rad/s²].
        lam: λ (m), zero where a constraint is inactive; λ_i > 0 is a push [N per unit
            of ‖∇φ_i‖].
        F: World force of the robot on the environment, F = L λ (3) [N].
        f: The reading f = T F (m) [N], or None when no T was given.
        phi: Φ(p(q)) (m) [units of φ].
        phi_dot: Φ̇ = D J v (m).
        phi_ddot: Φ̈ = D p̈ + ṗᵀ∇²φ ṗ (m), for every constraint.
        active: Which constraints were imposed (m, bool).
        residual: Φ̈ minus the Baumgarte target -2ζωΦ̇ - ω²Φ (m), zero where inactive.
    """

    a: np.ndarray
    lam: np.ndarray
    F: np.ndarray
    f: np.ndarray | None
    phi: np.ndarray
    phi_dot: np.ndarray
    phi_ddot: np.ndarray
    active: np.ndarray
    residual: np.ndarray


class _Kinematics:
    """What one RK4 stage knows about the contact point (private, mutable, short-lived)."""

    __slots__ = ("D", "J", "Minv", "a0", "acc", "kappa", "p", "pdot", "phi", "v", "w")


def _finite_float(value, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise InvalidInput(f"{name} must be finite, got {value!r}")
    return out


class Plant:
    """The true constrained robot of Eq. (1) on its true surfaces.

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
        jit: Run :meth:`advance` and :meth:`dynamics` through the compiled kernel
            (:mod:`~vsc_force.kernels.plant_stage`, numba): ``None`` (default) when available,
            ``False`` never, ``True`` always (raise when it is unavailable). Both paths
            give the same results (to round-off); :attr:`path` says which one runs and
            :attr:`jit_reason` why not the compiled one.

    Raises:
        InvalidInput: A parameter is out of range, the disturbance has the wrong nv, or
            ``jit=True`` where the compiled kernel is unavailable (the message says why).
        UnknownFrame: The frame does not exist (the message lists the frames).
        InvalidSurface: The surfaces are not 1 to 3 surfaces.
    """

    def __init__(self, robot: Robot, frame: str, surfaces: SurfaceStack | Sequence[Surface],
                 friction: float = 0.0, disturbance: Disturbance | None = None, *,
                 unilateral: bool = True,
                 baumgarte_damping: float = DEFAULT_BAUMGARTE_DAMPING,
                 baumgarte_frequency: float = DEFAULT_BAUMGARTE_FREQUENCY,
                 sliding_regularization: float = DEFAULT_SLIDING_REGULARIZATION,
                 max_residual: float = DEFAULT_MAX_RESIDUAL, jit: bool | None = None):
        if not isinstance(robot, Robot):
            raise InvalidInput(f"robot must be a vsc_force Robot, got {type(robot).__name__}")
        self.robot = robot
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        if isinstance(surfaces, Surface):
            surfaces = [surfaces]
        self.surfaces = surfaces if isinstance(surfaces, SurfaceStack) else SurfaceStack(surfaces)
        self.friction = _finite_float(friction, "friction μ")
        if self.friction < 0:
            raise InvalidInput(f"friction μ must be >= 0, got {friction!r}")
        if disturbance is not None:
            if not isinstance(disturbance, Disturbance):
                raise InvalidInput(f"disturbance must be a Disturbance or None, got "
                                   f"{type(disturbance).__name__}")
            if disturbance.nv != robot.nv:
                raise InvalidInput(f"disturbance has nv = {disturbance.nv} entries but the "
                                   f"robot has nv = {robot.nv}")
        self.disturbance = disturbance
        self._dist = None if disturbance is None or disturbance.is_zero else disturbance
        if not isinstance(unilateral, (bool, np.bool_)):
            raise InvalidInput(f"unilateral must be True or False, got {unilateral!r}")
        self.unilateral = bool(unilateral)
        self.baumgarte_damping = _finite_float(baumgarte_damping, "baumgarte_damping ζ")
        self.baumgarte_frequency = _finite_float(baumgarte_frequency,
                                                 "baumgarte_frequency ω [rad/s]")
        if self.baumgarte_damping < 0:
            raise InvalidInput(f"baumgarte_damping ζ must be >= 0, got {baumgarte_damping!r}")
        if self.baumgarte_frequency < 0:
            raise InvalidInput(f"baumgarte_frequency ω must be >= 0 [rad/s], got "
                               f"{baumgarte_frequency!r}")
        self.sliding_regularization = _finite_float(sliding_regularization,
                                                    "sliding_regularization [m/s]")
        if self.sliding_regularization <= 0:
            raise InvalidInput(f"sliding_regularization must be > 0 [m/s], got "
                               f"{sliding_regularization!r}")
        self.max_residual = _finite_float(max_residual, "max_residual")
        if self.max_residual <= 0:
            raise InvalidInput(f"max_residual must be > 0, got {max_residual!r}")

        self._model = robot.model
        self._data = robot.model.createData()
        self._geometry = ContactGeometry(self.surfaces)
        self._kd = 2.0 * self.baumgarte_damping * self.baumgarte_frequency
        self._kp = self.baumgarte_frequency ** 2
        self._lower = np.tril_indices(robot.nv, -1)
        if jit not in (None, True, False):
            raise InvalidInput(f"jit must be None, True or False, got {jit!r}")
        self._kernel, self.jit_reason = self._build_kernel(jit)
        if jit and self._kernel is None:
            raise InvalidInput(f"the compiled plant is unavailable: {self.jit_reason}")
        self.reset()

    def _build_kernel(self, jit):
        """(the compiled kernel, "") or (None, why not)."""
        if jit is False:
            return None, "jit=False"
        ok, reason = jit_available()
        if not ok:
            return None, reason
        reason = plant_kernel.unsupported(self._model, self.surfaces, self._dist)
        if reason:
            return None, reason
        try:
            plant_kernel.ensure_compiled()
            kernel = plant_kernel.PlantKernel(self._model, self._data, self.frame_id,
                                              list(self.surfaces), self._dist,
                                              self.unilateral, self._kd, self._kp)
        except Exception as err:  # any failure leaves the numpy path
            return None, f"the compiled plant could not be built ({type(err).__name__}: {err})"
        return kernel, ""

    def __getstate__(self):
        # The kernel holds addresses into this plant's buffers: a copy (deepcopy, pickle)
        # builds its own instead of sharing them.
        state = self.__dict__.copy()
        state["_kernel"] = self._kernel is not None
        return state

    def __setstate__(self, state):
        compiled = state.pop("_kernel")
        self.__dict__.update(state)
        self._kernel = None
        if compiled:
            self._kernel, self.jit_reason = self._build_kernel(None)
        self._set_active(self._active)

    @property
    def path(self) -> str:
        """What :meth:`advance` and :meth:`dynamics` run: ``"compiled"`` or ``"numpy"``."""
        return "numpy" if self._kernel is None else "compiled"

    # ------------------------------------------------------------------ state
    @property
    def m(self) -> int:
        """Number of constraints."""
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
        """Which constraints are currently imposed (m, bool; a copy)."""
        return self._active.copy()

    def reset(self, q: np.ndarray | None = None) -> None:
        """Make every constraint active and clear the event list.

        Args:
            q: Optional initial configuration (nq). With it, a unilateral plant starts
                with the constraints whose contact point is clearly off the surface
                (φ_i(q) < -``TOUCH_DOWN_TOLERANCE``) released, so that a run can start in
                free motion above a surface.
        """
        self._active = np.ones(self.m, dtype=bool)
        self._armed = np.zeros(self.m, dtype=bool)
        self.events: list[ContactEvent] = []
        if q is not None and self.unilateral:
            q = np.asarray(q, dtype=float)
            self.robot.check_state(q)
            p = self._contact_jacobian(q)[0]
            free = self._geometry.value(p) < -TOUCH_DOWN_TOLERANCE
            self._active = ~free
            self._armed = free.copy()
        self._set_active(self._active)

    def _set_active(self, active: np.ndarray) -> None:
        self._active = active
        self._idx = [int(i) for i in np.flatnonzero(active)]
        if self._kernel is not None:
            self._kernel.set_active(self._idx)

    # ------------------------------------------------------------------ checks
    def _vector(self, value, name: str, size: int, what: str) -> np.ndarray:
        """A finite float vector of the given length (cheap when it already is one)."""
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(f"{name} must be {what} = {size} numbers, got {value!r}") \
                from None
        if arr.shape != (size,):
            raise InvalidInput(f"{name} must have length {what} = {size}, got shape "
                               f"{arr.shape}")
        if not np.isfinite(arr).all():
            raise InvalidInput(f"{name} must be finite, got {arr.tolist()}")
        return arr

    def _check_tau(self, tau) -> np.ndarray:
        return self._vector(tau, "tau", self.nv, "nv")

    def _check_state(self, q, v):
        return (self._vector(q, "q", self.nq, "nq"), self._vector(v, "v", self.nv, "nv"))

    def _check_selection(self, T) -> np.ndarray | None:
        if T is None:
            return None
        try:
            T = np.asarray(T, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(f"T must be an m x 3 matrix, got {T!r}") from None
        if T.ndim == 1 and T.shape == (3,) and self.m == 1:
            T = T[None, :]
        if T.shape != (self.m, 3) or not np.all(np.isfinite(T)):
            raise InvalidInput(f"T must be a finite m x 3 = {self.m} x 3 matrix (Eq. 4), "
                               f"got shape {T.shape}")
        return T

    # ------------------------------------------------------------------ kernels
    def _tau_eff(self, t: float, tau: np.ndarray) -> np.ndarray:
        """τ - f̄(t)."""
        return tau if self._dist is None else tau - self._dist(t)

    def _kinematics(self, q, v, tau_eff, constrained: bool) -> _Kinematics:
        """q̈_free and, when constrained, M⁻¹, J, p, ṗ, p̈_free and the surface terms."""
        model, data, fid = self._model, self._data, self.frame_id
        kin = _Kinematics()
        kin.a0 = pin.aba(model, data, q, v, tau_eff, _WORLD)
        if not constrained:
            return kin
        # Upper triangle of M⁻¹, reusing the ABA pass; used through BLAS symv/symm.
        kin.Minv = pin.computeMinverse(model, data)
        J = pin.getFrameJacobian(model, data, fid, _LWA)[:3]  # data.J from the WORLD ABA
        kin.J = J
        pin.forwardKinematics(model, data, q, v, kin.a0)
        kin.p = pin.updateFramePlacement(model, data, fid).translation
        # Classical acceleration of the contact point at q̈_free: J q̈_free + J̇ v.
        kin.acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear
        kin.v = v
        # ṗ = J v is only needed for friction and curvature (a frictionless plane: Φ̇ = A v).
        kin.pdot = J @ v if self.friction or not self._geometry.all_planes else None
        kin.phi, kin.D, kin.w, kin.kappa = self._geometry.evaluate(kin.p, kin.pdot)
        return kin

    def _solve(self, kin: _Kinematics, idx: list[int]):
        """q̈ and λ (len(idx)) with the constraints ``idx`` imposed.

        Returns:
            (a, lam, signs, that): q̈ (nv), λ (k), the friction signs s (k, or None) and
            the regularized sliding direction t̂ (3, or None when μ = 0).
        """
        mu = self.friction
        J, Minv = kin.J, kin.Minv
        if len(idx) == 1:
            i = idx[0]
            n = kin.D[i]
            A = n @ J
            phid = float(A @ kin.v)
            rhs = (float(n @ kin.acc) + kin.kappa[i]
                   + self._kd * phid + self._kp * kin.phi[i])
            if not mu:
                Y = dsymv(1.0, Minv, A)
                lam = rhs / float(A @ Y)
                return kin.a0 - lam * Y, np.array([lam]), None, None
            w = kin.w[i]
            vt = kin.pdot - (phid / (w * w)) * n
            that = vt / max(math.sqrt(float(vt @ vt)), self.sliding_regularization)
            tJ = (mu * w) * (that @ J)
            Y = dsymv(1.0, Minv, A + tJ)
            lam = rhs / float(A @ Y)
            sign = 1.0
            if lam < 0.0:  # friction grows with |λ|: s = -1 if that is self-consistent
                Y_pull = dsymv(1.0, Minv, A - tJ)
                lam_pull = rhs / float(A @ Y_pull)
                if lam_pull <= 0.0:
                    Y, lam, sign = Y_pull, lam_pull, -1.0
            return kin.a0 - lam * Y, np.array([lam]), np.array([sign]), that
        full = len(idx) == self.m
        D = kin.D if full else kin.D[idx]
        phi = kin.phi if full else kin.phi[idx]
        kappa = kin.kappa if full else kin.kappa[idx]
        A = D @ J
        phid = A @ kin.v
        rhs = D @ kin.acc + kappa + self._kd * phid + self._kp * phi
        if not mu:
            Y = dsymm(1.0, Minv, A.T)
            lam = np.linalg.solve(A @ Y, rhs)
            return kin.a0 - Y @ lam, lam, None, None
        w = kin.w if full else kin.w[idx]
        vt = tangential_velocity(D, kin.pdot)
        that = vt / max(math.sqrt(float(vt @ vt)), self.sliding_regularization)
        tJ = mu * (that @ J)
        signs = np.ones(len(idx))
        Y = dsymm(1.0, Minv, (A + np.outer(w, tJ)).T)
        lam = np.linalg.solve(A @ Y, rhs)
        if np.any(lam < 0.0):
            # Friction grows with |λ_i|: look for self-consistent signs s = sgn λ, first
            # the pattern the all-push solution suggests, then the others. If none is
            # (a Painlevé-type paradox, only with pulls and large μ), keep s = +1.
            first = tuple(np.where(lam < 0.0, -1.0, 1.0))
            patterns = [first] + [p for p in itertools.product((1.0, -1.0), repeat=len(idx))
                                  if p != first and any(x < 0 for x in p)]
            for pattern in patterns:
                s = np.array(pattern)
                Y_s = dsymm(1.0, Minv, (A + np.outer(w * s, tJ)).T)
                lam_s = np.linalg.solve(A @ Y_s, rhs)
                if np.all((lam_s < 0.0) == (s < 0.0)):
                    Y, lam, signs = Y_s, lam_s, s
                    break
        return kin.a0 - Y @ lam, lam, signs, that

    def _accel(self, q, v, tau_eff, idx) -> np.ndarray:
        """q̈ of one RK4 stage with the active set ``idx`` held fixed."""
        if not idx:
            return pin.aba(self._model, self._data, q, v, tau_eff, _WORLD)
        return self._solve(self._kinematics(q, v, tau_eff, True), idx)[0]

    def _release(self, kin, idx, t, record: bool):
        """Active-set loop: drop the most negative λ_i until every λ ≥ 0.

        Returns:
            (idx, (a, lam, signs, that)) for the final active set.
        """
        idx = list(idx)
        while idx:
            sol = self._solve(kin, idx)
            lam = sol[1]
            j = 0 if len(idx) == 1 else int(np.argmin(lam))
            if lam[j] >= 0.0:
                return idx, sol
            if record:
                self.events.append(ContactEvent(time=t, kind=LIFT_OFF, constraint=idx[j],
                                                force=float(lam[j])))
            del idx[j]
        return idx, (kin.a0, np.zeros(0), None, None)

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
        t = _finite_float(t, "t [s]")
        q, v = self._check_state(q, v)
        tau = self._check_tau(tau)
        T = self._check_selection(T)
        if active is None:
            mask, resolve = self._active, self.unilateral
        else:
            mask = np.asarray(active, dtype=bool).reshape(-1)
            if mask.shape != (self.m,):
                raise InvalidInput(f"active must be m = {self.m} booleans, got {active!r}")
            resolve = False
        idx = [int(i) for i in np.flatnonzero(mask)]
        if self._kernel is not None:
            return self._dynamics_compiled(t, q, v, tau, T, mask, idx, resolve)
        kin = self._kinematics(q, v, self._tau_eff(t, tau), True)
        self._check_rank(q, kin.D, kin.J, kin.w, idx)
        if resolve:
            idx, (a, lam_k, signs, that) = self._release(kin, idx, t, record=False)
        elif idx:
            a, lam_k, signs, that = self._solve(kin, idx)
        else:
            a, lam_k, signs, that = kin.a0, np.zeros(0), None, None
        m = self.m
        lam = np.zeros(m)
        lam[idx] = lam_k
        F = np.zeros(3)
        if idx:
            F = kin.D[idx].T @ lam_k
            if that is not None:
                F = F + self.friction * that * float((kin.w[idx] * signs) @ lam_k)
        if kin.pdot is None:
            kin.pdot = kin.J @ v
        phi_dot = kin.D @ kin.pdot
        pddot = kin.acc + kin.J @ (a - kin.a0)
        phi_ddot = kin.D @ pddot + kin.kappa
        enforced = np.zeros(m, dtype=bool)
        enforced[idx] = True
        target = -self._kd * phi_dot - self._kp * kin.phi
        residual = np.where(enforced, phi_ddot - target, 0.0)
        f = None if T is None else T @ F
        out = ContactDynamics(a=a, lam=lam, F=F, f=f, phi=np.array(kin.phi),
                              phi_dot=phi_dot, phi_ddot=phi_ddot, active=enforced,
                              residual=residual)
        for name in ("a", "lam", "F", "phi_dot", "phi_ddot", "residual"):
            if not np.all(np.isfinite(getattr(out, name))):
                raise SimulationDiverged(
                    f"the plant dynamics are not finite at t = {t} ({name} = "
                    f"{getattr(out, name).tolist()}); is the contact Jacobian singular?",
                    t, (t, q.copy(), v.copy()))
        return out

    @staticmethod
    def _check_rank(q, D, J, w, idx) -> None:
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

    def _dynamics_compiled(self, t, q, v, tau, T, mask, idx, resolve) -> ContactDynamics:
        """:meth:`dynamics` through the compiled kernel.

        ``pin.aba`` (WORLD), ``pin.computeMinverse`` and ``plant_kernel.evaluate``; the rank
        check and the messages are the numpy path's.
        """
        K = self._kernel
        pin.aba(self._model, self._data, q, v, self._tau_eff(t, tau), _WORLD)
        pin.computeMinverse(self._model, self._data)
        args = (bool(resolve), self.friction, self.sliding_regularization)
        try:
            code = plant_kernel.evaluate(K.ptrs, v, mask, *args)
        except TypeError:  # a strided vector or mask
            code = plant_kernel.evaluate(K.ptrs, np.ascontiguousarray(v),
                                         np.ascontiguousarray(mask), *args)
        if code in (plant_kernel.AT_CENTRE, plant_kernel.ON_AXIS):
            raise InvalidSurface(plant_kernel.FAILURES[code])
        if not K.rank_is_clear():  # near a loss of rank: the SVD test decides
            self._check_rank(q, K.D, K.J, K.w, idx)
        if code == plant_kernel.SINGULAR:
            raise np.linalg.LinAlgError(plant_kernel.FAILURES[code])
        out = {name: x.copy() for name, x in K.outputs.items()}
        if code == plant_kernel.NON_FINITE:
            name = plant_kernel.OUTPUT_NAMES[K.info()[0]]
            raise SimulationDiverged(
                f"the plant dynamics are not finite at t = {t} ({name} = "
                f"{out[name].tolist()}); is the contact Jacobian singular?",
                t, (t, q.copy(), v.copy()))
        return ContactDynamics(f=None if T is None else T @ out["F"], phi=K.phi.copy(),
                               active=K.enforced.astype(bool), **out)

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
        t = _finite_float(t, "t [s]")
        if self._kernel is not None:
            return self._advance_compiled(t, q, v, tau, dt, substeps)
        q, v = self._check_state(q, v)
        tau = self._check_tau(tau)
        dt, substeps = self._check_step(dt, substeps)
        h = dt / substeps
        # Overflow is caught by the divergence guard: no numpy warnings on the way.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for k in range(int(substeps)):
                tk = t + k * h
                try:
                    q, v = self._substep(tk, q, v, tau, h, dt, substeps)
                except _FAILURES as err:
                    raise self._failed(err, tk, q, v, dt, substeps) from err
            if self._idx:
                # The returned state is guarded too (substeps check their start states).
                pin.forwardKinematics(self._model, self._data, q)
                p = pin.updateFramePlacement(self._model, self._data, self.frame_id).translation
                phi = self._geometry.value(p)
                for i in self._idx:
                    if not abs(phi[i]) <= self.max_residual:
                        raise self._diverged(
                            f"constraint {i} has |φ| = {abs(phi[i]):.3g} > max_residual = "
                            f"{self.max_residual:g}", t + dt, q, v, dt, substeps)
        return q, v  # fresh arrays: every substep builds new ones

    @staticmethod
    def _check_step(dt, substeps) -> tuple[float, int]:
        dt = _finite_float(dt, "dt [s]")
        if dt <= 0:
            raise InvalidInput(f"dt must be > 0 [s], got {dt!r}")
        if (isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer))
                or substeps < 1):
            raise InvalidInput(f"substeps must be an integer >= 1, got {substeps!r}")
        return dt, int(substeps)

    def _advance_compiled(self, t, q, v, tau, dt, substeps):
        """:meth:`advance` through the compiled kernel (``plant_kernel``).

        Per RK4 stage: ``pin.aba`` (WORLD), ``pin.computeMinverse`` while a constraint is
        active, and one kernel call; events, touch-downs and errors come back as codes.
        """
        K = self._kernel
        dt, substeps = self._check_step(dt, substeps)
        h = dt / substeps
        ptrs = K.ptrs
        args = (t, h, substeps, self.friction, self.sliding_regularization,
                self.max_residual)
        try:
            code = plant_kernel.begin(ptrs, q, v, tau, *args)
        except TypeError:  # not float64 vectors: convert them (or raise the usual error)
            q = np.array(self._array(q, "q", self.nq, "nq"))
            v = np.array(self._array(v, "v", self.nv, "nv"))
            tau = np.array(self._array(tau, "tau", self.nv, "nv"))
            code = plant_kernel.begin(ptrs, q, v, tau, *args)
        if code >= plant_kernel.DIVERGED:  # a wrong length or a non-finite entry
            self._check_state(q, v)
            self._check_tau(tau)
            raise InvalidInput(f"q, v and tau must be finite vectors of nq = {self.nq}, "
                               f"nv = {self.nv} and nv numbers")
        model, data, world = self._model, self._data, _WORLD
        aba, minverse, stage = pin.aba, pin.computeMinverse, plant_kernel.stage
        qb, vb, tb = K.qb, K.vb, K.tb
        free = plant_kernel.FREE
        constrained = code == 0
        if K.python_disturbance:
            tau, dist, h2 = K.tau.copy(), self._dist, 0.5 * h
            for k in range(substeps):
                tk = t + k * h
                for ts in (tk, tk + h2, tk + h2, tk + h):
                    tb[:] = tau - dist(ts)
                    aba(model, data, qb, vb, tb, world)
                    if constrained:
                        minverse(model, data)
                    code = stage(ptrs)
                    if code:
                        if code > free:
                            code = self._kernel_event(code, h, dt, substeps)
                        constrained = code == 0
        else:
            for _ in range(4 * substeps):
                aba(model, data, qb, vb, tb, world)
                if constrained:
                    minverse(model, data)
                code = stage(ptrs)
                if code:
                    if code > free:
                        code = self._kernel_event(code, h, dt, substeps)
                    constrained = code == 0
        if self._idx:
            # The returned state is guarded too (substeps check their start states).
            pin.forwardKinematics(model, data, K.q)
            code = plant_kernel.guard(ptrs)
            if code == plant_kernel.DIVERGED:
                i, phi = K.info()
                raise self._diverged(
                    f"constraint {i} has |φ| = {phi:.3g} > max_residual = "
                    f"{self.max_residual:g}", t + dt, K.q, K.v, dt, substeps)
            if code:
                raise InvalidSurface(plant_kernel.FAILURES[code])
        return K.q.copy(), K.v.copy()

    def _kernel_event(self, code, h, dt, substeps) -> int:
        """Handle a kernel code above FREE: raise, record lift-offs, check touch-down.

        Returns:
            The code for the next stage: 0 (constrained) or FREE.
        """
        K = self._kernel
        tk = K.substep_time()
        if code == plant_kernel.DIVERGED:
            i, phi = K.info()
            raise self._diverged(f"constraint {i} has |φ| = {phi:.3g} > max_residual = "
                                 f"{self.max_residual:g}", tk, K.q, K.v, dt, substeps)
        if code == plant_kernel.NON_FINITE:
            raise self._diverged("the state became non-finite", tk, K.q, K.v, dt, substeps)
        if code in plant_kernel.FAILURES:
            message = plant_kernel.FAILURES[code]
            err = (np.linalg.LinAlgError(message) if code == plant_kernel.SINGULAR
                   else InvalidSurface(message))
            raise self._failed(err, tk, K.q, K.v, dt, substeps) from err
        if code & plant_kernel.LIFTED:
            for i, force in K.lift_offs():
                self.events.append(ContactEvent(time=tk, kind=LIFT_OFF, constraint=i,
                                                force=force))
                self._armed[i] = False
            mask = np.zeros(self.m, dtype=bool)
            mask[K.active()] = True
            self._set_active(mask)
        if code & plant_kernel.TOUCH:
            q, v = K.qn.copy(), K.vn.copy()
            try:
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    q, v = self._touch_down(tk + h, q, v)
            except _FAILURES as err:
                raise self._failed(err, tk, K.q, K.v, dt, substeps) from err
            K.q[:] = K.qb[:] = q
            K.v[:] = K.vb[:] = v
        return 0 if self._idx else plant_kernel.FREE

    def _array(self, value, name: str, size: int, what: str) -> np.ndarray:
        """A float vector of the given length (finiteness is the kernel's check)."""
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            return self._vector(value, name, size, what)  # raises
        if arr.shape != (size,):
            return self._vector(value, name, size, what)  # raises
        return arr

    def _failed(self, err, t: float, q, v, dt, substeps) -> SimulationDiverged:
        return SimulationDiverged(
            f"the plant failed at t = {t:.6g} s: {err}. Likely cause: the robot reached a "
            "singular contact configuration, or a step too large for the dynamics (dt = "
            f"{dt:g} s, {substeps} substep(s)).", t, (t, np.array(q), np.array(v)))

    def _diverged(self, what: str, t: float, q, v, dt, substeps) -> SimulationDiverged:
        return SimulationDiverged(
            f"simulation diverged at t = {t:.6g} s: {what}. Likely causes: an integration "
            f"step too large for the dynamics (dt = {dt:g} s, {substeps} substep(s)), or a "
            "controller boundary layer Δ too thin for the sample time, so that the torque "
            "chatters; also check that the initial state lies on the surfaces "
            "(Plant.project, Plant.consistent_velocity). The last finite state is attached.",
            t, (t, np.array(q), np.array(v)))

    def _substep(self, t, q, v, tau, h, dt, substeps):
        idx = self._idx
        tau1 = self._tau_eff(t, tau)
        if idx:
            kin = self._kinematics(q, v, tau1, True)
            phi = kin.phi
            for i in idx:
                if not abs(phi[i]) <= self.max_residual:
                    raise self._diverged(
                        f"constraint {i} has |φ| = {abs(phi[i]):.3g} > max_residual = "
                        f"{self.max_residual:g}", t, q, v, dt, substeps)
            if self.unilateral:
                new_idx, sol = self._release(kin, idx, t, record=True)
                if len(new_idx) != len(idx):
                    mask = np.zeros(self.m, dtype=bool)
                    mask[new_idx] = True
                    for i in set(idx) - set(new_idx):
                        self._armed[i] = False
                    self._set_active(mask)
                    idx = self._idx
                a1 = sol[0]
            else:
                a1 = self._solve(kin, idx)[0]
        else:
            a1 = pin.aba(self._model, self._data, q, v, tau1, _WORLD)
        h2 = 0.5 * h
        integrate, model = pin.integrate, self._model
        tau_mid = self._tau_eff(t + h2, tau)
        v2 = v + h2 * a1
        a2 = self._accel(integrate(model, q, h2 * v), v2, tau_mid, idx)
        v3 = v + h2 * a2
        a3 = self._accel(integrate(model, q, h2 * v2), v3, tau_mid, idx)
        v4 = v + h * a3
        a4 = self._accel(integrate(model, q, h * v3), v4, self._tau_eff(t + h, tau), idx)
        h6 = h / 6.0
        q_new = integrate(model, q, h6 * (v + 2.0 * (v2 + v3) + v4))
        v_new = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        if not (math.isfinite(float(v_new @ v_new)) and math.isfinite(float(q_new @ q_new))):
            raise self._diverged("the state became non-finite", t, q, v, dt, substeps)
        if self.unilateral and len(idx) < self.m:
            q_new, v_new = self._touch_down(t + h, q_new, v_new)
        return q_new, v_new

    # ------------------------------------------------------------------ contact changes
    def _contact_jacobian(self, q):
        """(p, J) at q, from the plant's own data."""
        model, data, fid = self._model, self._data, self.frame_id
        pin.computeJointJacobians(model, data, q)
        p = pin.updateFramePlacement(model, data, fid).translation.copy()
        return p, pin.getFrameJacobian(model, data, fid, _LWA)[:3].copy()

    def _minv(self, q) -> np.ndarray:
        Minv = pin.computeMinverse(self._model, self._data, q)
        Minv[self._lower] = Minv.T[self._lower]
        return Minv

    def _touch_down(self, t, q, v):
        """Re-impose released constraints whose contact point reached the surface."""
        p, J = self._contact_jacobian(q)
        phi = self._geometry.value(p)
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
        D = self._geometry.evaluate(p, pdot)[1][idx]
        speeds = D @ pdot
        q = self._project_inertial(q, idx)
        v_new, impulse = self._project_velocity(q, v, idx)
        for i in hits:
            self.events.append(ContactEvent(time=t, kind=TOUCH_DOWN, constraint=i,
                                            normal_speed=float(speeds[idx.index(i)]),
                                            impulse=impulse))
        self._set_active(mask)
        return q, v_new

    def _project_inertial(self, q, idx, iterations: int = 20):
        """Newton steps onto φ_i = 0 (i in idx), minimal in the M metric."""
        for _ in range(iterations):
            p, J = self._contact_jacobian(q)
            phi, D, _, _ = self._geometry.evaluate(p, np.zeros(3))
            err = phi[idx]
            if float(np.max(np.abs(err))) < _PROJECTION_TOL:
                break
            A = D[idx] @ J
            Y = self._minv(q) @ A.T
            q = pin.integrate(self._model, q, -Y @ np.linalg.solve(A @ Y, err))
        return q

    def _project_velocity(self, q, v, idx):
        """v⁺ = v - M⁻¹Aᵀ(AM⁻¹Aᵀ)⁻¹A v with A = D J (rows idx); returns (v⁺, ‖M Δv‖)."""
        p, J = self._contact_jacobian(q)
        D = self._geometry.evaluate(p, J @ v)[1][idx]
        A = D @ J
        Y = self._minv(q) @ A.T
        mult = np.linalg.solve(A @ Y, A @ v)
        return v - Y @ mult, float(np.linalg.norm(A.T @ mult))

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
        keep = [int(k) for k in keep]
        m = self.m
        if coordinates is None:
            if keep:
                raise InvalidInput("keep needs the coordinates that define Psi")
            return self._project_plain(q)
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
            q_out, _ = coords.solve(target, q, rows=rows, tol=_PROJECTION_TOL,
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

    def _project_plain(self, q0: np.ndarray) -> np.ndarray:
        q = q0.copy()
        residual = float("inf")
        for _ in range(_PROJECTION_ITERATIONS):
            try:
                p, J = self._contact_jacobian(q)
                phi, D, _, _ = self._geometry.evaluate(p, np.zeros(3))
            except InvalidSurface as exc:
                raise ProjectionFailed(f"could not project q onto the surfaces: {exc}") \
                    from exc
            residual = float(np.max(np.abs(phi)))
            if not math.isfinite(residual):
                break
            if residual < _PROJECTION_TOL:
                return q
            A = D @ J
            step = A.T @ np.linalg.solve(A @ A.T + 1e-10 * np.eye(self.m), phi)
            norm = float(np.linalg.norm(step))
            if norm > 0.5:
                step *= 0.5 / norm
            q = pin.integrate(self._model, q, -step)
        if residual <= _PROJECTION_ACCEPT:
            return q
        raise ProjectionFailed(
            f"could not project q_guess = {np.round(q0, 6).tolist()} onto the surfaces: "
            f"final residual max|Φ| = {residual:.3g} after {_PROJECTION_ITERATIONS} damped "
            "Newton iterations; start closer to the surfaces")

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
        q, v = self._check_state(q, v)
        if not self._idx:
            return v.copy()
        return self._project_velocity(q, v, self._idx)[0]
