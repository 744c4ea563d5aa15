"""A compliant contact plant (``[plant.contact] kind = "compliant"``): numpy + ``pin.aba``.

Each surface is a spring-damper that never pulls: with the penetration d_i = φ_i/‖∇φ_i‖
(φ_i > 0 inside the material) and its rate ḋ_i = D_i ṗ/‖∇φ_i‖, the normal force is
N_i = max(0, k d_i + c ḋ_i) for d_i > 0 and 0 otherwise. The force of the robot on the
environment is the rigid plant's F = Dᵀ λ + μ t̂ wᵀ λ with λ_i = N_i/‖∇φ_i‖ (regularized
Coulomb friction, ``forces.interaction_matrix``), and the unconstrained dynamics

    M(q) q̈ = τ - f̄(t) - C v - g - Jᵀ F        (Eq. 1 with F from the penetration)

are integrated by RK4 on the configuration Lie group (``pin.integrate``), τ held.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import ScenarioError, SimulationDiverged
from ..model.coordinates import ConstraintCoordinates
from ..model.robot import LWA as _LWA
from ..validation import integer, real, vector
from .contact_geometry import ContactGeometry, tangential_velocity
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
    """

    jit_reason = "the compliant plant has no compiled path yet"

    def __init__(self, rigid: Plant, stiffness: float, damping: float):
        self.rigid = rigid
        self.robot, self.frame, self.frame_id = rigid.robot, rigid.frame, rigid.frame_id
        self.surfaces, self.friction = rigid.surfaces, rigid.friction
        self.disturbance = rigid.disturbance
        self._dist = (None if rigid.disturbance is None or rigid.disturbance.is_zero
                      else rigid.disturbance)
        self.sliding_regularization = rigid.sliding_regularization
        self.stiffness = real(stiffness, "plant.contact.stiffness", positive=True,
                              error=ScenarioError)
        self.damping = real(damping, "plant.contact.damping", nonnegative=True,
                            error=ScenarioError)
        self.unilateral = True
        self._model = rigid.robot.model
        self._data = self._model.createData()
        self._geometry = ContactGeometry(self.surfaces)
        self.reset()

    path = "numpy"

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
            self._active = self._contact(np.asarray(q, float), np.zeros(self.nv))[0] > 0.0

    # ------------------------------------------------------------ contact law
    def _contact(self, q, v):
        """(d (m) [m], ḋ (m), λ (m), F (3), J (3 x nv), p, ṗ, D, w, κ) at (q, v)."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        J = pin.computeFrameJacobian(model, data, q, self.frame_id, _LWA)[:3]
        p = data.oMf[self.frame_id].translation.copy()
        pdot = J @ v
        phi, D, w, kappa = self._geometry.evaluate(p, pdot)
        d = phi / w
        ddot = (D @ pdot) / w
        N = np.where(d > 0.0, np.maximum(0.0, self.stiffness * d + self.damping * ddot), 0.0)
        lam = N / w
        F = D.T @ lam
        pressed = N > 0.0
        if self.friction and np.any(pressed):
            vt = tangential_velocity(D[pressed], pdot)
            that = vt / max(math.sqrt(float(vt @ vt)), self.sliding_regularization)
            F = F + self.friction * that * float(np.sum(N))
        return d, ddot, lam, F, J, p, pdot, D, w, kappa, phi

    def penetration(self, q: np.ndarray) -> np.ndarray:
        """max(0, d_i) (m) [m] at q."""
        return np.maximum(0.0, self._contact(np.asarray(q, float), np.zeros(self.nv))[0])

    def _accel(self, t, q, v, tau):
        c = self._contact(q, v)
        tau_eff = tau if self._dist is None else tau - self._dist(t)
        a = pin.aba(self._model, self._data, q, v, tau_eff - c[4].T @ c[3])
        return a, c

    # ------------------------------------------------------------ public face
    def dynamics(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 T: np.ndarray | None = None,
                 active: Sequence[bool] | None = None) -> ContactDynamics:
        """Forward dynamics at (q, v, τ, t); ``active`` is ignored (the penetration decides).

        Returns:
            The rigid plant's fields; ``residual`` is zero and ``active`` marks the
            surfaces that push.
        """
        q, v, tau = self._inputs(q, v, tau)
        T = self.rigid.selection_matrix(T)
        a, (_, _, lam, F, _, _, pdot, D, _, kappa, phi) = self._accel(t, q, v, tau)
        pin.forwardKinematics(self._model, self._data, q, v, a)
        acc = pin.getFrameClassicalAcceleration(self._model, self._data, self.frame_id,
                                                _LWA).linear
        out = ContactDynamics(a=a, lam=lam, F=F, f=None if T is None else T @ F,
                              phi=np.array(phi), phi_dot=D @ pdot, phi_ddot=D @ acc + kappa,
                              active=lam > 0.0, residual=np.zeros(self.m))
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(F))):
            raise SimulationDiverged(f"the compliant plant's dynamics are not finite at t = "
                                     f"{t}", t, (t, q.copy(), v.copy()))
        return out

    def _inputs(self, q, v, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nq, nv = self.rigid.nq, self.rigid.nv
        return (vector(q, f"q (nq = {nq})", nq), vector(v, f"v (nv = {nv})", nv),
                vector(tau, f"tau (nv = {nv})", nv))

    def advance(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """RK4 over [t, t + dt] in ``substeps`` steps with τ held (events at substep ends).

        Raises:
            SimulationDiverged: The state became non-finite (carries the last finite one).
        """
        q, v, tau = self._inputs(q, v, tau)
        dt = real(dt, "dt", positive=True)
        substeps = integer(substeps, "substeps", minimum=1)
        h = dt / substeps
        model = self._model
        for j in range(substeps):
            tj = t + j * h
            a1 = self._accel(tj, q, v, tau)[0]
            q2 = pin.integrate(model, q, 0.5 * h * v)
            v2 = v + 0.5 * h * a1
            a2 = self._accel(tj + 0.5 * h, q2, v2, tau)[0]
            q3 = pin.integrate(model, q, 0.5 * h * v2)
            v3 = v + 0.5 * h * a2
            a3 = self._accel(tj + 0.5 * h, q3, v3, tau)[0]
            q4 = pin.integrate(model, q, h * v3)
            v4 = v + h * a3
            a4 = self._accel(tj + h, q4, v4, tau)[0]
            q_new = pin.integrate(model, q, (h / 6.0) * (v + 2 * v2 + 2 * v3 + v4))
            v_new = v + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
            if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(v_new))):
                raise SimulationDiverged(
                    f"simulation diverged at t = {tj:.6g} s in the compliant plant (stiffness "
                    f"{self.stiffness:g} N/m, substep {h:g} s): the contact may be too stiff "
                    "for the substep, or the torque chatters", tj, (tj, q.copy(), v.copy()))
            q, v = q_new, v_new
            self._record(tj + h, q)
        return q, v

    def _record(self, t: float, q: np.ndarray) -> None:
        d = self._contact(q, np.zeros(self.nv))[0]
        now = d > 0.0
        before = now if self._active is None else self._active
        for i in np.flatnonzero(now != before):
            self.events.append(ContactEvent(time=float(t), kind=TOUCH_DOWN if now[i]
                                            else LIFT_OFF, constraint=int(i)))
        self._active = now

    def project(self, q_guess: np.ndarray, coordinates: ConstraintCoordinates | None = None,
                keep: Sequence[int] = ()) -> np.ndarray:
        """The rigid plant's projection onto Φ = 0 (zero penetration)."""
        return self.rigid.project(q_guess, coordinates, keep)

    def consistent_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The rigid plant's: v with Φ̇ = 0 for every surface."""
        return self.rigid.consistent_velocity(q, v)

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """½ vᵀ M v + Σ ½ k d_i² (d_i > 0) [J]: conserved without gravity, damping, friction."""
        M = pin.crba(self._model, self._data, q)
        M = np.triu(M) + np.triu(M, 1).T
        d = np.maximum(0.0, self._contact(q, v)[0])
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


def penetration(plant, q: np.ndarray) -> np.ndarray:
    """The penetration of each surface [m]: 0 for the rigid plant, else the engine's own."""
    depth = getattr(plant, "penetration", None)  # compliant and MuJoCo engines have one
    return np.zeros(plant.m) if depth is None else depth(q)
