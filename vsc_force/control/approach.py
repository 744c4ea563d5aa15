"""Approach in free space and the bumpless switch to the VSC law (docs/theory.md, Approach).

The free-space law is Eq. (23) with the force rows of r = [Φ̂; Ψ] given a position reference
along the estimated normals (:class:`NormalProfile`) and Ψ held: the reaching argument of
Theorem 1 needs only s = ṙ - ṙ_eq. At touch-down the VSC law takes over with ∫e_f, f_d(0)
and r_pd chosen so that s, ṙ_eq's Ψ rows and r̈_eq are continuous (:func:`switch_to_contact`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..exceptions import ScenarioError
from ..model.trajectories import Trajectory
from ..model.transformed import transformed_dynamics
from ..validation import check_table, integer, real
from . import law
from .controller import ControllerLog, VscController

APPROACH_KEYS = ("speed", "contact_threshold", "max_distance", "settle", "start_distance",
                 "ramp", "confirm_samples", "unwind")
APPROACH_KINDS = ("vsc", "nominal")


@dataclass(frozen=True)
class ApproachSpec:
    """The ``[approach]`` table.

    Attributes:
        speed: Approach speed along the estimated normal [m/s].
        contact_threshold: Touch-down when the conditioned reading reaches it [N].
        max_distance: The reference stops this far from the start [m].
        settle: Blend time of f_d and r_pd after touch-down [s].
        start_distance: Start this far outside the estimated surface [m].
        ramp: Time to reach (and to leave) the approach speed [s].
        confirm_samples: Consecutive samples above the threshold that confirm contact.
        unwind: Time over which the approach's s_Φ handed to ∫e_f is taken out [s].
    """

    speed: float
    contact_threshold: float
    max_distance: float
    settle: float
    start_distance: float
    ramp: float
    confirm_samples: int
    unwind: float


def approach_from_spec(spec: Mapping, key: str = "approach") -> ApproachSpec:
    """Check an ``[approach]`` table (one-line errors naming the key).

    Raises:
        ScenarioError: An unknown key, a missing one or a value out of range.
    """
    check_table(spec, key, APPROACH_KEYS, ScenarioError)
    for name in ("speed", "contact_threshold", "max_distance", "start_distance"):
        if name not in spec:
            raise ScenarioError(f"{key}.{name}: missing (the keys are {list(APPROACH_KEYS)})")

    def number(name, default=None, **kw):
        return real(spec.get(name, default), f"{key}.{name}", error=ScenarioError, **kw)

    out = ApproachSpec(
        speed=number("speed", positive=True),
        contact_threshold=number("contact_threshold", positive=True),
        max_distance=number("max_distance", positive=True),
        settle=number("settle", 0.2, positive=True),
        start_distance=number("start_distance", positive=True),
        ramp=number("ramp", 0.1, positive=True),
        confirm_samples=integer(spec.get("confirm_samples", 3), f"{key}.confirm_samples",
                                minimum=1, error=ScenarioError),
        unwind=number("unwind", 0.025, positive=True))
    if out.speed * out.ramp > out.max_distance:
        raise ScenarioError(f"{key}.max_distance = {out.max_distance:g} m is shorter than the "
                            f"ramps speed * ramp = {out.speed * out.ramp:g} m; lower speed or "
                            "ramp, or raise max_distance")
    return out


def smoothstep(x: float) -> tuple[float, float, float]:
    """σ(x) = 3x² - 2x³ on [0, 1] (0 before, 1 after) and its two derivatives."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    return x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x), 6.0 - 12.0 * x


class NormalProfile:
    """The distance d_ref(t) covered along the normal: ramp up, cruise, ramp down, stop.

    Speed v σ(t/t_r) for t < t_r, v until T - t_r, v σ((T - t)/t_r) until T, then 0, with
    T = 2 t_r + (D - v t_r)/v, so that d_ref(T) = D (∫₀¹ σ = 1/2).

    Args:
        speed: v [m/s].
        ramp: t_r [s].
        distance: D [m] (≥ v t_r).
    """

    def __init__(self, speed: float, ramp: float, distance: float):
        self.speed, self.ramp, self.distance = speed, ramp, distance
        self.end = 2.0 * ramp + (distance - speed * ramp) / speed

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(d_ref [m], ḋ_ref [m/s], d̈_ref [m/s²]) at t [s]."""
        v, tr, T = self.speed, self.ramp, self.end

        def ramped(x):  # distance v tr S(x), S = ∫σ = x³ - x⁴/2, speed v σ, accel v σ'/tr
            x = min(max(x, 0.0), 1.0)
            s, ds, _ = smoothstep(x)
            return v * tr * (x ** 3 - 0.5 * x ** 4), v * s, v * ds / tr

        if t >= T:
            return self.distance, 0.0, 0.0
        if t <= tr:
            return ramped(t / tr)
        if t < T - tr:
            return 0.5 * v * tr + v * (t - tr), v, 0.0
        d, s, a = ramped((T - t) / tr)
        return self.distance - d, s, -a


class ApproachLaw:
    """The free-space law: Eq. (23) with a velocity reference w ḋ_ref(t) on Φ̂ and Ψ held.

    With w = ‖∇φ̂‖ at the start and e_p = Ψ - Ψ_hold (docs/theory.md, Approach):
    s = [Φ̂̇ - w ḋ_ref; ė_p + K_p e_p], ṙ_eq = [w ḋ_ref; -K_p e_p],
    r̈_eq = [w d̈_ref; -K_p ė_p], then T1, ε (Eq. 25) and T2 exactly as the VSC's
    (:func:`vsc_force.control.law.torque`). It has the controller's step interface, so the
    input conditioning stage can wrap it.

    Args:
        controller: The scenario's VSC controller (estimated model, gains, bounds).
        spec: The approach table.
        q_start: The start configuration (nq).
    """

    def __init__(self, controller: VscController, spec: ApproachSpec, q_start: np.ndarray):
        if controller.kind not in APPROACH_KINDS:
            raise ScenarioError(f"approach: needs controller.kind in {list(APPROACH_KINDS)}, "
                                f"got {controller.kind!r}")
        self.controller, self.spec, self.m = controller, spec, controller.m
        st = controller.coordinates.evaluate(q_start, np.zeros(controller.nv), check=False)
        self.phi0, self.psi_hold = st.r[:self.m].copy(), st.r[self.m:].copy()
        self.w = np.linalg.norm(st.D, axis=1)                  # ‖∇φ̂_i‖ at the start
        self.profile = NormalProfile(spec.speed, spec.ramp, spec.max_distance)
        self.integral = np.zeros(self.m)
        self.log: ControllerLog | None = None
        self.last: tuple | None = None  # (state, T, errors) of the last step

    def reset(self) -> None:
        """Clear the log."""
        self.log, self.last = None, None

    def set_integral(self, value) -> None:
        """No force integral in free space (the conditioning stage's anti-windup hook)."""

    def travel(self, phi_hat: np.ndarray) -> float:
        """Distance moved along the estimated normal since the start [m] (the least row)."""
        return float(np.min((phi_hat - self.phi0) / self.w))

    def errors(self, t: float, state, f: np.ndarray) -> law.Errors:
        """The approach's errors and reference motion (class docstring) at t [s]."""
        m, Kp = self.m, self.controller.gains.Kp
        _, dd, ddd = self.profile(t)
        e_p, de_p = state.r[m:] - self.psi_hold, state.r_dot[m:]
        s = np.concatenate([state.r_dot[:m] - self.w * dd, de_p + Kp * e_p])
        rdot_eq = np.concatenate([self.w * dd, -Kp * e_p])
        rddot_eq = np.concatenate([self.w * ddd, -Kp * de_p])
        return law.Errors(e_p, de_p, np.asarray(f, float).copy(), self.integral.copy(), s,
                          rdot_eq, rddot_eq)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """τ (nv) of the free-space law at t [s] from the conditioned reading f (m) [N]."""
        ctrl, g = self.controller, self.controller.gains
        state = ctrl.coordinates.evaluate(q, v, check=False)
        T = ctrl.force_selection.matrix(state.D)
        err = self.errors(t, state, f)
        tau, eps = law.torque(ctrl.kind, state, T, f, err, g.Ks, ctrl.bounds, g.eps1,
                              g.boundary_layer)
        self.log = ControllerLog(r_p=state.r[self.m:].copy(), r_pd=self.psi_hold.copy(),
                                 e_p=err.e_p, e_f=err.e_f, f_d=np.zeros(self.m), s=err.s,
                                 eps=eps, phi_hat=state.r[:self.m].copy())
        self.last = (state, T, err)
        return tau


class SettleForce(Trajectory):
    """f_d^s(τ) = f_0 + (f_d(τ) - f_0) σ(τ/T_s) + I_0 σ'(τ/T_u)/T_u (docs/theory.md).

    From f_0 at touch-down to the task's f_d(τ) at τ = T_s; the last term takes the
    transferred ∫e_f(0) = I_0 out of the force integral within T_u
    (∫₀^τ I_0 σ'(u/T_u)/T_u du = I_0 σ(τ/T_u)), so that
    s_f = K_f (I_0 (1 - σ(τ/T_u)) + ∫(f - f_d^s(τ) + I_0 σ'/T_u) dτ).

    Args:
        force: The task's f_d(τ), τ the time since touch-down [s].
        start: f_0 (m) [N].
        settle: T_s [s].
        integral: I_0 (m) [N s].
        unwind: T_u [s].
    """

    def __init__(self, force: Trajectory, start: np.ndarray, settle: float,
                 integral: np.ndarray, unwind: float):
        self.base, self.start, self.settle, self.dim = force, start, settle, force.dim
        self.integral, self.unwind = integral, unwind

    def __call__(self, t):
        """(f_d^s, ḟ_d^s, f̈_d^s) at τ = t [s]."""
        f, df, ddf = self.base(t)
        T, U = self.settle, self.unwind
        s, ds, dds = smoothstep(t / T)
        _, du, ddu = smoothstep(t / U)
        d3u = -12.0 if 0.0 < t < U else 0.0
        ds, dds = ds / T, dds / T ** 2
        gap, i0 = f - self.start, self.integral
        return (self.start + gap * s + i0 * du / U,
                df * s + gap * ds + i0 * ddu / U ** 2,
                ddf * s + 2.0 * df * ds + gap * dds + i0 * d3u / U ** 3)


class SettlePosition(Trajectory):
    """r_pd^s(τ) = Ψ_c + σ(τ/T_s)(r_pd(τ) - r_pd(0)): at rest at Ψ_c, the task's after T_s.

    Args:
        position: The task's r_pd(τ).
        start: Ψ_c (nv - m), where the approach held Ψ.
        settle: T_s [s].
    """

    def __init__(self, position: Trajectory, start: np.ndarray, settle: float):
        self.base, self.settle, self.dim = position, settle, position.dim
        self.start, self.origin = start, position(0.0)[0]

    def __call__(self, t):
        """(r_pd^s, ṙ_pd^s, r̈_pd^s) at τ = t [s]."""
        r, dr, ddr = self.base(t)
        s, ds, dds = smoothstep(t / self.settle)
        ds, dds = ds / self.settle, dds / self.settle ** 2
        gap = r - self.origin
        return (self.start + gap * s, dr * s + gap * ds, ddr * s + 2.0 * dr * ds + gap * dds)


@dataclass(frozen=True)
class Switch:
    """The VSC controller that takes over at touch-down and the torque jump's bound.

    Attributes:
        controller: The VSC law in task time τ = t - t_c.
        force_start: f_d^s(0) (m) [N].
        integral: ∫e_f at τ = 0 (m) [N s].
        bound: The bound on ‖τ_VSC - τ_approach‖ at the switch sample [N or N m].
        clamped: The integral had to be clamped to the anti-windup limit (the bound then
            does not hold).
    """

    controller: VscController
    force_start: np.ndarray
    integral: np.ndarray
    bound: float
    clamped: bool


def switch_to_contact(approach: ApproachLaw, reading: np.ndarray,
                      integral_limit: np.ndarray | None) -> Switch:
    """The VSC law for the contact phase, continuous with the approach's last step.

    With the approach's last s_Φ and r̈_eq,Φ at the switch sample (same q, v, f):
    ∫e_f(0) = s_Φ / K_f makes s continuous, f_d^s(0) = f + r̈_eq,Φ / K_f makes
    r̈_eq = -K_f e_f continuous, r_pd^s (:class:`SettlePosition`) makes the Ψ rows equal.
    Only ṙ_eq,Φ changes (by -φ̂̇: the VSC assumes Φ̇ = 0), so (docs/theory.md)

        ‖Δτ‖ ≤ ‖Ĵ_qᵀ‖ (‖Ĉ_r[:, :m] φ̂̇‖ + δ_C ‖φ̂̇‖) / (1 - γ)   (VSC; nominal: no δ_C, γ).

    Args:
        approach: The free-space law after its step at the switch sample.
        reading: The conditioned reading at that sample (m) [N].
        integral_limit: The anti-windup limit (m) [N s], or None.
    """
    state, T, err = approach.last
    ctrl, g, m = approach.controller, approach.controller.gains, approach.m
    spec = approach.spec
    integral = err.s[:m] / g.Kf
    clamped = False
    if integral_limit is not None:
        held = np.clip(integral, -integral_limit, integral_limit)
        clamped = bool(np.any(held != integral))
        integral = held
    f0 = np.asarray(reading, float) + err.rddot_eq[:m] / g.Kf
    force = SettleForce(ctrl.force_trajectory, f0, spec.settle, integral, spec.unwind)
    position = SettlePosition(ctrl.position_trajectory, approach.psi_hold, spec.settle)
    vsc = VscController(ctrl.coordinates, ctrl.force_selection, g, ctrl.bounds, position,
                        force, ctrl.kind, jit=None if ctrl.path == "compiled" else False)
    vsc.set_integral(integral)
    C = transformed_dynamics(state, L=state.D.T, T=T).C
    phidot = state.r_dot[:m]
    b = ctrl.bounds
    core = float(np.linalg.norm(C[:, :m] @ phidot))
    if ctrl.kind == "vsc":
        core = (core + b.delta_C * float(np.linalg.norm(phidot))) / (1.0 - b.gamma)
    bound = float(np.linalg.norm(state.Jq.T, 2)) * core
    return Switch(controller=vsc, force_start=f0, integral=integral, bound=bound,
                  clamped=clamped)
