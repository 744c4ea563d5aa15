"""Controller-side damping of the force loop on a compliant contact (``force_input.damping``).

The paper's law has no feedback on the normal velocity: on a compliant wall the force
loop is damped by the wall only. This stage adds, along the estimated normals, either
−κ ḟ (``force_rate``, ḟ the backward difference of the conditioned reading) or
−c_a Φ̂̇ (``normal_velocity``, Φ̂̇ = D̂ J v less its part the sliding explains), with a
default gain from the Routh-Hurwitz rule c > (m/m̂) (K_s + ε/Δ). Derivation:
docs/theory.md, "Damping of the force loop on a compliant contact".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import ScenarioError
from ..model.transformed import transformed_dynamics
from ..validation import check_table, real

DAMPING_KINDS = ("none", "force_rate", "normal_velocity")
DAMPING_KEYS = ("kind", "gain", "stiffness", "margin", "filter_hz", "slope_time")
RULE = "rule"
DEFAULT_MARGIN = 1.5
"""σ of the gain rule c = σ (1 + δ_M/m̂) (K_s + ε₀/Δ) (docs/theory.md)."""
DEFAULT_HIGHPASS_HZ = 0.0
"""High-pass cut-off of Φ̂̇ for ``normal_velocity`` [Hz] (docs/theory.md): off."""
DEFAULT_SLOPE_TIME = 0.2
"""Time constant of the sliding part of Φ̂̇ for ``normal_velocity`` [s] (docs/theory.md)."""
SLOPE_SPEED = 0.01
"""Sliding speed below which the slope estimate slows down (regularization) [m/s]."""


@dataclass(frozen=True)
class DampingSpec:
    """The force-loop damping of one controller.

    Attributes:
        kind: ``"none"``, ``"force_rate"`` (−κ ḟ) or ``"normal_velocity"`` (−c_a Φ̂̇).
        gain: κ [s] (force_rate) or c_a [N s/m] (normal_velocity); None: the rule.
        stiffness: The contact stiffness estimate k̂ the force_rate rule needs [N/m]
            (0: not given).
        margin: σ of the rule.
        filter_hz: force_rate: first-order low-pass of ḟ [Hz] (0: off);
            normal_velocity: first-order high-pass of Φ̂̇ [Hz] (0: off).
        slope_time: normal_velocity: time constant of the estimate Θ of the part of Φ̂̇
            the sliding velocity explains (Φ̂̇ ≈ Θ P̂ ṗ on a tilted surface), removed
            before the damping [s] (0: off).
    """

    kind: str = "none"
    gain: float | None = None
    stiffness: float = 0.0
    margin: float = DEFAULT_MARGIN
    filter_hz: float = 0.0
    slope_time: float = 0.0

    @property
    def on(self) -> bool:
        """Whether a damping term is added."""
        return self.kind != "none"


OFF = DampingSpec()


def damping_from_spec(spec, key: str = "controller.force_input.damping") -> DampingSpec:
    """Check ``damping`` (``"none"`` or a table) and fill in the defaults.

    Raises:
        ScenarioError: An unknown kind or key, a gain that is neither ``"rule"`` nor a
            number ≥ 0, a negative or non-finite value, or the force_rate rule without a
            ``stiffness`` (each names ``key.name``).
    """
    if spec is None or spec == "none":
        return OFF
    if isinstance(spec, str):
        raise ScenarioError(f"{key}: expected \"none\" or a table with kind = "
                            f"{' | '.join(DAMPING_KINDS[1:])}, got {spec!r}")
    spec = check_table(spec, key, DAMPING_KEYS, ScenarioError)
    kind = spec.get("kind", "none")
    if kind not in DAMPING_KINDS:
        raise ScenarioError(f"{key}.kind: expected one of {list(DAMPING_KINDS)}, got {kind!r}")
    gain = spec.get("gain", RULE)
    if gain == RULE:
        gain = None
    elif isinstance(gain, str):
        raise ScenarioError(f"{key}.gain: expected a number >= 0 or \"rule\", got {gain!r}")
    else:
        gain = real(gain, f"{key}.gain", nonnegative=True, error=ScenarioError)
    stiffness = real(spec.get("stiffness", 0.0), f"{key}.stiffness", nonnegative=True,
                     error=ScenarioError)
    if kind == "force_rate" and gain is None and stiffness == 0.0:
        raise ScenarioError(f"{key}.stiffness: the force_rate rule kappa = c/k needs the "
                            "contact stiffness estimate [N/m] (or give gain = kappa [s])")
    velocity = kind == "normal_velocity"
    default_hz = DEFAULT_HIGHPASS_HZ if velocity else 0.0
    if not velocity and "slope_time" in spec:
        raise ScenarioError(f"{key}.slope_time: only for kind = \"normal_velocity\"")
    return DampingSpec(
        kind=kind, gain=gain, stiffness=stiffness,
        margin=real(spec.get("margin", DEFAULT_MARGIN), f"{key}.margin", positive=True,
                    error=ScenarioError),
        filter_hz=real(spec.get("filter_hz", default_hz), f"{key}.filter_hz",
                       nonnegative=True, error=ScenarioError),
        slope_time=real(spec.get("slope_time", DEFAULT_SLOPE_TIME if velocity else 0.0),
                        f"{key}.slope_time", nonnegative=True, error=ScenarioError))


def rule_damping(Ks_f: np.ndarray, epsilon: float, boundary_layer: float, delta_M: float,
                 m_hat: np.ndarray, margin: float = DEFAULT_MARGIN) -> np.ndarray:
    """The default normal damping c_i = σ (1 + δ_M/m̂_i) (K_s,i + ε/Δ) (m) [N s/m].

    Routh-Hurwitz of the linearized force loop needs c > (m/m̂) (K_s + ε/Δ) on a wall
    without damping; m ≤ m̂ + δ_M (Eq. 14) bounds the unknown mass ratio.
    """
    m_hat = np.asarray(m_hat, dtype=float)
    return margin * (1.0 + delta_M / m_hat) * (np.asarray(Ks_f, dtype=float)
                                               + epsilon / boundary_layer)


class ForceLoopDamping:
    """The damping torque of one run (state: the previous reading or Φ̂̇, the filter).

    Args:
        spec: The damping.
        sample_time: T_s [s].
    """

    def __init__(self, spec: DampingSpec, sample_time: float):
        self.spec, self.Ts = spec, float(sample_time)
        self._a = math.exp(-2.0 * math.pi * spec.filter_hz * self.Ts) if spec.filter_hz else 0.0
        self._data = None
        self.reset()

    def reset(self) -> None:
        """Forget the previous sample and the gain of the rule."""
        self._prev: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self.slope: np.ndarray | None = None     # Θ (m x 3) [-]
        self.gain: np.ndarray | None = None      # κ (m) [s] or c_a (m) [N s/m]
        self.normal_damping: np.ndarray | None = None   # c (m) [N s/m] of the rule

    def _gain(self, ctrl, q, v, D, T) -> np.ndarray:
        spec, m = self.spec, ctrl.m
        g = ctrl.gains
        st = ctrl.coordinates.evaluate(q, v, check=False)
        m_hat = np.diag(transformed_dynamics(st, L=D.T, T=T).M)[:m]
        eps = 0.0 if ctrl.kind != "vsc" else float(ctrl.log.eps)
        c = rule_damping(g.Ks[:m], eps, g.boundary_layer, ctrl.bounds.delta_M, m_hat,
                         spec.margin)
        self.normal_damping = c
        if spec.gain is not None:
            return np.full(m, spec.gain)
        return c / spec.stiffness if spec.kind == "force_rate" else c

    def torque(self, q: np.ndarray, v: np.ndarray, fc: np.ndarray, ctrl) -> np.ndarray:
        """The damping torque (nv) at a sample, after ``ctrl.step`` (updates the state).

        τ_d = −(D̂ J)ᵀ w with w = (T D̂ᵀ)⁻¹ κ ḟ (force_rate: −κ ḟ as a contact force along
        the estimated normals, the form of the law's B̂ f) or w = c_a r (normal_velocity:
        −c_a Φ̂̇ on the rows Φ̂ of r, Φ̂̇ = D̂ J v less Θ u and/or high-passed).
        """
        cc = ctrl.coordinates
        model = cc.robot.model
        if self._data is None:
            self._data = model.createData()
        data, fid = self._data, cc.frame_id
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        D = cc.surfaces.jacobian(data.oMf[fid].translation)
        DJ = D @ J
        rate_kind = self.spec.kind == "force_rate"
        T = ctrl.force_selection.matrix(D) if rate_kind or self.gain is None else None
        if self.gain is None:
            self.gain = self._gain(ctrl, q, v, D, T)
        if rate_kind:
            x = np.asarray(fc, dtype=float)
            rate = np.zeros_like(x) if self._prev is None else (x - self._prev) / self.Ts
            self._prev = x.copy()
            if self._a:
                rate = rate if self._y is None else self._a * self._y + (1 - self._a) * rate
                self._y = rate
            TD = T @ D.T
            w = self.gain * rate / TD[0, 0] if x.size == 1 else np.linalg.solve(
                TD, self.gain * rate)
        else:
            x = DJ @ v
            if self.spec.slope_time:
                x = self._unslide(x, D, J @ v)
            if self._a:   # high-pass: x minus its first-order low-pass
                self._y = x.copy() if self._y is None else self._a * self._y + (1 - self._a) * x
                x = x - self._y
            w = self.gain * x
        return -(DJ.T @ w)

    def _unslide(self, x: np.ndarray, D: np.ndarray, pdot: np.ndarray) -> np.ndarray:
        """Φ̂̇ minus Θ u, u = P̂ ṗ the velocity in the estimated tangent plane (updates Θ).

        On a true surface tilted from the estimate, Φ̂̇ = Θ u with Θ fixed by the tilt (a
        plane) or slowly varying (a curved surface); a normalized least-mean-squares step
        Θ += (T_s/τ) r uᵀ / (‖u‖² + v₀²) on the residual r = Φ̂̇ − Θ u learns it in τ.
        """
        if x.size == 1:    # the common case, without a linear solve
            n = D[0]
            u = pdot - n * (float(n @ pdot) / float(n @ n))
        else:
            u = pdot - D.T @ np.linalg.solve(D @ D.T, D @ pdot)
        if self.slope is None:
            self.slope = np.zeros((x.size, 3))
        r = x - self.slope @ u
        step = (self.Ts / self.spec.slope_time) / (float(u @ u) + SLOPE_SPEED**2)
        self.slope += (step * r)[:, None] * u[None, :]
        return r
