"""The engines of the compliant contact (``contact="compliant"``): reference and compiled.

Each surface is a spring-damper that never pulls: with the penetration d_i = φ_i/‖∇φ_i‖
(φ_i > 0 inside the material) and its rate ḋ_i = D_i ṗ/‖∇φ_i‖, N_i = max(0, k d_i + c ḋ_i)
for d_i > 0, else 0; F = Dᵀ λ + μ t̂ Σ N_i with λ_i = N_i/‖∇φ_i‖, and M q̈ = τ - f̄ - C v
- g - Jᵀ F (Eq. 1) by RK4 on the Lie group, τ held. The :class:`~vsc_force.plant.Plant`
front validates and keeps the events (:class:`~..contacts.ObservedContacts`);
:func:`compliant_engine` picks one. The compiled one runs per RK4 stage ``pin.aba``,
``pin.computeMinverse`` and :func:`vsc_force.kernels.compliant_stage.stage`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidInput, InvalidSurface, SimulationDiverged
from ...kernels.plant_layout import F_MU, F_VREG
from ...model.disturbances import Disturbance
from ...model.robot import LWA
from ...model.surfaces import SurfaceStack
from ..contact_geometry import ContactGeometry, tangential_velocity
from ..contacts import ObservedContacts
from ..parameters import ContactDynamics, SampleForces
from .base import FAILURES, WORLD, PlantBackend, failed

Record = Callable[[float, np.ndarray], None]
"""The contact state's report: (time [s], which surfaces are penetrated (m bools))."""


@dataclass(frozen=True)
class CompliantWorld:
    """What a compliant engine is fixed to (the true robot and surfaces, k, c, μ).

    Attributes:
        model: The true robot's Pinocchio model.
        frame_id: Contact frame.
        surfaces: The true surfaces.
        friction: μ ≥ 0 [-].
        sliding_regularization: v_reg > 0 [m/s].
        disturbance: f̄(t), or None when zero.
        stiffness: k > 0 [N/m].
        damping: c ≥ 0 [N s/m].
    """

    model: pin.Model
    frame_id: int
    surfaces: SurfaceStack
    friction: float
    sliding_regularization: float
    disturbance: Disturbance | None
    stiffness: float
    damping: float

    def tau_eff(self, t: float, tau: np.ndarray) -> np.ndarray:
        """τ - f̄(t) (nv)."""
        return tau if self.disturbance is None else tau - self.disturbance(t)


class ContactState(NamedTuple):
    """The contact at (q, v) of the numpy engine (arrays over the m surfaces)."""

    d: np.ndarray       # penetration φ_i/‖∇φ_i‖ [m] (negative: apart)
    lam: np.ndarray     # λ_i = N_i/‖∇φ_i‖
    F: np.ndarray       # force of the robot on the environment (3) [N]
    J: np.ndarray       # contact-point Jacobian (3 x nv), LOCAL_WORLD_ALIGNED
    pdot: np.ndarray    # ṗ (3) [m/s]
    D: np.ndarray       # ∂Φ/∂p (m x 3)
    kappa: np.ndarray   # ṗᵀ∇²φ_i ṗ
    phi: np.ndarray     # Φ


def diverged(t: float, q, v, world: CompliantWorld, h: float) -> SimulationDiverged:
    """The error of a substep whose state became non-finite."""
    return SimulationDiverged(
        f"simulation diverged at t = {t:.6g} s in the compliant plant (stiffness "
        f"{world.stiffness:g} N/m, substep {h:g} s): the contact may be too stiff for the "
        "substep, or the torque chatters", t, (t, np.array(q), np.array(v)))


def _not_finite(t, q, v) -> SimulationDiverged:
    return SimulationDiverged(f"the compliant plant's dynamics are not finite at t = {t}", t,
                              (t, np.array(q), np.array(v)))


def spring_contact(w_: CompliantWorld, data, geometry: ContactGeometry, q: np.ndarray,
                   v: np.ndarray) -> ContactState:
    """The spring-damper contact at (q, v) (docs/sensing.md), with Pinocchio's ``data``."""
    model = w_.model
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    J = pin.computeFrameJacobian(model, data, q, w_.frame_id, LWA)[:3]
    p = data.oMf[w_.frame_id].translation.copy()
    pdot = J @ v
    phi, D, w, kappa = geometry.evaluate(p, pdot)
    d = phi / w
    ddot = (D @ pdot) / w
    N = np.where(d > 0.0, np.maximum(0.0, w_.stiffness * d + w_.damping * ddot), 0.0)
    lam = N / w
    F = D.T @ lam
    pressed = N > 0.0
    if w_.friction and np.any(pressed):
        vt = tangential_velocity(D[pressed], pdot)
        that = vt / max(math.sqrt(float(vt @ vt)), w_.sliding_regularization)
        F = F + w_.friction * that * float(np.sum(N))
    return ContactState(d, lam, F, J, pdot, D, kappa, phi)


class CompliantEngine(PlantBackend):
    """What both compliant engines share: the observed contacts, penetration and energy."""

    contact, active_argument, measures_penetration = "compliant", "ignore", True

    def __init__(self, world: CompliantWorld):
        super().__init__(world)
        self._probe = (world.model.createData(), ContactGeometry(world.surfaces))

    stiffness = property(lambda self: self.world.stiffness, doc="k [N/m].")
    damping = property(lambda self: self.world.damping, doc="c [N s/m].")

    def contact_state(self) -> ObservedContacts:
        """The surfaces touched, reported after every substep."""
        return ObservedContacts(self.world.surfaces.m)

    def _depth(self, q: np.ndarray) -> np.ndarray:
        return spring_contact(self.world, *self._probe, q, np.zeros(self.world.model.nv)).d

    def reset(self, q: np.ndarray | None, contacts: ObservedContacts) -> None:
        """Clear the events; with q the surfaces penetrated at q start touched."""
        contacts.reset(None if q is None else self._depth(q) > 0.0)

    def penetration(self, q: np.ndarray) -> np.ndarray:
        """max(0, d_i) (m) [m] at q."""
        return np.maximum(0.0, self._depth(np.asarray(q, float)))

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """½ vᵀ M v + Σ ½ k d_i² (d_i > 0) [J]: conserved without gravity, damping, friction."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        M = pin.crba(self.world.model, self._probe[0], q)
        M = np.triu(M) + np.triu(M, 1).T
        d = np.maximum(0.0, self._depth(q))
        return float(0.5 * v @ M @ v + 0.5 * self.world.stiffness * d @ d)


class CompliantReference(CompliantEngine):
    """The numpy engine: ``pin.aba`` at τ - f̄ - Jᵀ F (the reference of the compiled one)."""

    name, path = "reference", "numpy"

    def __init__(self, world: CompliantWorld):
        super().__init__(world)
        self._data = world.model.createData()
        self._geometry = ContactGeometry(world.surfaces)

    def spring(self, q: np.ndarray, v: np.ndarray) -> ContactState:
        """The spring-damper contact at (q, v) (docs/sensing.md)."""
        return spring_contact(self.world, self._data, self._geometry, q, v)

    def _accel(self, t, q, v, tau):
        c = self.spring(q, v)
        a = pin.aba(self.world.model, self._data, q, v,
                    self.world.tau_eff(t, tau) - c.J.T @ c.F)
        return a, c

    def dynamics(self, t: float, q, v, tau, mask=None, resolve=False) -> ContactDynamics:
        """Forward dynamics at (q, v, τ, t) (checked inputs); ``f`` is None.

        ``mask`` and ``resolve`` are not used: the penetration decides the contacts.
        """
        a, c = self._accel(t, q, v, tau)
        model, data = self.world.model, self._data
        pin.forwardKinematics(model, data, q, v, a)
        acc = pin.getFrameClassicalAcceleration(model, data, self.world.frame_id, LWA).linear
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(c.F))):
            raise _not_finite(t, q, v)
        return ContactDynamics(a=a, lam=c.lam, F=c.F, f=None, phi=np.array(c.phi),
                               phi_dot=c.D @ c.pdot, phi_ddot=c.D @ acc + c.kappa,
                               active=c.lam > 0.0, residual=np.zeros(len(c.phi)))

    def advance(self, t, q, v, tau, dt, substeps, contacts: ObservedContacts):
        """RK4 over [t, t + dt] in ``substeps`` steps; the contacts after each substep."""
        record: Record = contacts.observe
        h = dt / substeps
        model, integrate = self.world.model, pin.integrate
        zero = np.zeros(model.nv)
        for j in range(substeps):
            tj = t + j * h
            try:
                a1 = self._accel(tj, q, v, tau)[0]
                q2, v2 = integrate(model, q, 0.5 * h * v), v + 0.5 * h * a1
                a2 = self._accel(tj + 0.5 * h, q2, v2, tau)[0]
                q3, v3 = integrate(model, q, 0.5 * h * v2), v + 0.5 * h * a2
                a3 = self._accel(tj + 0.5 * h, q3, v3, tau)[0]
                q4, v4 = integrate(model, q, h * v3), v + h * a3
                a4 = self._accel(tj + h, q4, v4, tau)[0]
                q_new = integrate(model, q, (h / 6.0) * (v + 2 * v2 + 2 * v3 + v4))
                v_new = v + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
                if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(v_new))):
                    raise diverged(tj, q, v, self.world, h)
                q, v = q_new, v_new
                record(tj + h, self.spring(q, zero).d > 0.0)
            except FAILURES as err:
                raise failed(err, tj, q, v, dt, substeps) from err
        return q, v


class CompliantCompiled(CompliantEngine):
    """The numba engine: the reference engine's results to round-off."""

    name, path = "compiled", "compiled"

    def __init__(self, world: CompliantWorld):
        from ...kernels import compliant_stage as cs
        from ...kernels import plant_stage

        cs.ensure_compiled()
        super().__init__(world)
        self._cs, self._ps = cs, plant_stage
        self._data = world.model.createData()
        self.kernel = plant_stage.PlantKernel(world.model, self._data, world.frame_id,
                                              list(world.surfaces), world.disturbance,
                                              False, 0.0, 0.0)
        self.kernel.fw[F_MU], self.kernel.fw[F_VREG] = (world.friction,
                                                          world.sliding_regularization)
        self.cw = cs.new_work(world.stiffness, world.damping, world.surfaces.m)

    def _raise(self, code: int, t: float, q, v, dt=None, substeps=None):
        if code == self._ps.NON_FINITE:
            if dt is None:
                raise _not_finite(t, q, v)
            raise diverged(t, q, v, self.world, dt / substeps)
        err = InvalidSurface(self._ps.FAILURES.get(code, f"compliant kernel code {code}"))
        if dt is None:
            raise err
        raise failed(err, t, q, v, dt, substeps) from err

    def _evaluate(self, t: float, q, v, tau) -> None:
        """``pin.aba`` and M⁻¹ at (q, v, τ), then the kernel's contact terms (or raise)."""
        w, K = self.world, self.kernel
        pin.aba(w.model, self._data, q, v, w.tau_eff(t, tau), WORLD)
        pin.computeMinverse(w.model, self._data)
        code = self._cs.evaluate(K.ptrs, self.cw, np.ascontiguousarray(v))
        if code:
            self._raise(code, t, q, v)

    def dynamics(self, t: float, q, v, tau, mask=None, resolve=False) -> ContactDynamics:
        """Forward dynamics at (q, v, τ, t) (checked inputs); ``f`` is None."""
        K = self.kernel
        self._evaluate(t, q, v, tau)
        o = K.outputs
        lam = o["lam"].copy()
        return ContactDynamics(a=o["a"].copy(), lam=lam, F=o["F"].copy(), f=None,
                               phi=K.phi.copy(), phi_dot=o["phi_dot"].copy(),
                               phi_ddot=o["phi_ddot"].copy(), active=lam > 0.0,
                               residual=np.zeros(len(lam)))

    def sample(self, t: float, q, v, tau, mask=None, resolve=False) -> SampleForces:
        """F, Φ, λ and the pushing set at a state the plant returned: the kernel's buffers.

        What :meth:`dynamics` gives of them, without its copies (valid until the next call).
        """
        K = self.kernel
        self._evaluate(t, q, v, tau)
        lam = K.outputs["lam"]
        return SampleForces(K.outputs["F"], K.phi, lam, lam > 0.0)

    def advance(self, t, q, v, tau, dt, substeps, contacts: ObservedContacts):
        """RK4 over [t, t + dt]; the contacts when the penetrated set changed and at the end.

        Args:
            t: Start time [s].
            q: Configuration (nq), checked.
            v: Velocity (nv), checked.
            tau: Torque held (nv), checked.
            dt: Period [s].
            substeps: RK4 steps.
            contacts: The front's contact state (its last penetrated set, or None).
        """
        active, record = contacts.observed, contacts.observe
        w, K, cs = self.world, self.kernel, self._cs
        h = dt / substeps
        self.cw[cs.C_IN:] = -1.0 if active is None else np.asarray(active, dtype=float)
        code = self._ps.begin(K.ptrs, q, v, tau, t, h, substeps, w.friction,
                              w.sliding_regularization, math.inf)
        if code >= self._ps.DIVERGED:
            raise InvalidInput(f"q, v and tau must be finite vectors of nq = {w.model.nq}, "
                               f"nv = {w.model.nv} and nv numbers")
        model, data, ptrs, cw = w.model, self._data, K.ptrs, self.cw
        aba, minverse, stage = pin.aba, pin.computeMinverse, cs.stage
        qb, vb, tb = K.qb, K.vb, K.tb
        dist = w.disturbance if K.python_disturbance else None
        for n in range(4 * substeps):
            if dist is not None:  # the stage times of the numpy engine, to the last bit
                tk = t + (n // 4) * h
                tb[:] = K.tau - dist(tk + (0.0, 0.5 * h, 0.5 * h, h)[n % 4])
            aba(model, data, qb, vb, tb, WORLD)
            minverse(model, data)
            code = stage(ptrs, cw)
            if code:
                if code != cs.EVENT:
                    self._raise(code, K.substep_time(), K.q, K.v, dt, substeps)
                record(K.substep_time(), cw[cs.C_IN:] > 0.5)
        pin.forwardKinematics(model, data, K.q)
        code = cs.settle(ptrs, cw)
        if code not in (0, cs.EVENT):
            self._raise(code, t + dt, K.q, K.v, dt, substeps)
        record(t + dt, cw[cs.C_IN:] > 0.5)
        return K.q.copy(), K.v.copy()


def compliant_engine(world: CompliantWorld, jit: bool | None):
    """The engine for the world: compiled when it can run it (jit None or True).

    Returns:
        (the engine, why the compiled one is not used; "" when it is).

    Raises:
        InvalidInput: jit=True and the compiled engine cannot run this world.
    """
    if jit not in (None, True, False):
        raise InvalidInput(f"jit must be None, True or False, got {jit!r}")
    if jit is False:
        return CompliantReference(world), "jit=False"
    from ...kernels.jit import jit_available
    from ...kernels.plant_stage import unsupported

    ok, reason = jit_available()
    if ok:
        reason = unsupported(world.model, world.surfaces, world.disturbance)
    if not reason:
        try:
            return CompliantCompiled(world), ""
        except Exception as err:  # numba failed: the numpy engine still runs
            reason = f"the compiled compliant plant could not be built ({err})"
    if jit:
        raise InvalidInput(f"the compiled compliant plant is unavailable: {reason}")
    return CompliantReference(world), reason
