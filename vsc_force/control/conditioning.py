"""Controller input conditioning (``[controller.force_input]``) and output limits.

A stage in front of :meth:`VscController.step`: a force reading outside the range is
replaced by the last one inside it for up to ``hold_samples`` samples, then clamped
(counted), optionally low-passed, and handed to the law (so ε of Eq. 25 sees the
conditioned reading); the torque is clipped to the actuators' limits; after the step ∫e_f
is clamped to ±integral_limit (anti-windup) and, while the torque saturates, kept at its
value before the step (conditional integration). Defaults: range = 2 max|f_d| + 10 N
(0 on the side a one-signed f_d never reaches), hold_samples = 1, integral_limit = Δ/K_f
(so that K_f |∫e_f| ≤ Δ), no filter, no damping (``damping``: :mod:`.damping`, added to
τ before the clip). See docs/theory.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInput, ScenarioError
from ..kernels import conditioning_kernels as ck
from ..kernels.jit import jit_available
from ..validation import check_table, integer, real, vector
from .damping import OFF as NO_DAMPING
from .damping import DampingSpec, ForceLoopDamping, damping_from_spec

FORCE_INPUT_KEYS = ("range", "hold_samples", "filter_hz", "integral_limit",
                    "conditional_integration", "damping")
DEFAULT_HOLD_SAMPLES = 1
"""A reading outside the range is an outlier for this many samples (docs/theory.md)."""
OFF = "none"


@dataclass(frozen=True)
class ForceInputSpec:
    """The conditioning of one controller.

    Attributes:
        range: Readings are clamped to [low, high] (two arrays of m) [N]; None: off.
        hold_samples: A component outside the range is replaced by its last reading
            inside it for up to this many consecutive samples, then clamped.
        filter_hz: Cut-off of the first-order low-pass on the reading [Hz]; 0: off.
        integral_limit: |∫e_f| ≤ integral_limit (m) [N s]; None: off.
        conditional_integration: Hold ∫e_f while the torque saturates.
        damping: The force-loop damping added to τ (:class:`.damping.DampingSpec`).
    """

    range: tuple[np.ndarray, np.ndarray] | None
    hold_samples: int
    filter_hz: float
    integral_limit: np.ndarray | None
    conditional_integration: bool
    damping: DampingSpec = NO_DAMPING


def default_range(f_d_min: np.ndarray, f_d_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The default reading interval (low, high) (m each) [N].

    ±(2 max|f_d| + 10 N), and 0 on the side a desired force of one sign never reaches.
    """
    lo, hi = np.asarray(f_d_min, dtype=float), np.asarray(f_d_max, dtype=float)
    r = 2.0 * np.maximum(np.abs(lo), np.abs(hi)) + 10.0
    return np.where(lo >= 0.0, 0.0, -r), np.where(hi <= 0.0, 0.0, r)


def default_integral_limit(Kf: np.ndarray, boundary_layer: float) -> np.ndarray:
    """The default anti-windup limit Δ / K_f (m) [N s]: then |s_f,i| = K_f,i |∫e_f,i| ≤ Δ."""
    return boundary_layer / np.asarray(Kf, dtype=float)


def force_input_from_spec(spec: Mapping | None, m: int, f_d_min: np.ndarray,
                          f_d_max: np.ndarray, Kf: np.ndarray,
                          boundary_layer: float,
                          key: str = "controller.force_input",
                          switching: bool = True) -> ForceInputSpec:
    """Check ``[controller.force_input]`` and fill in the documented defaults.

    ``range`` and ``integral_limit`` take a positive number, a list of m, or ``"none"``;
    a given range r clamps to [-r, r]. The default integral limit Δ/K_f belongs to the
    switching law (``switching``: it keeps s_f inside the boundary layer); the nominal
    law (ε = 0) has no boundary layer, and its default is no limit.

    Raises:
        ScenarioError: An unknown key or a value out of range (names ``key.name``).
    """
    spec = {} if spec is None else spec
    check_table(spec, key, FORCE_INPUT_KEYS, ScenarioError)

    def limit(name, default):
        value = spec.get(name)
        if value is None:
            return default
        if value == OFF:
            return None
        if isinstance(value, str):
            raise ScenarioError(f"{key}.{name}: expected a positive number, a list of {m} or "
                                f"\"none\", got {value!r}")
        scalar = not isinstance(value, list | tuple)
        arr = vector([value] if scalar else value, f"{key}.{name}", None, positive=True,
                     error=ScenarioError)
        if arr.size == 1:
            arr = np.full(m, arr[0])
        if arr.size != m:
            raise ScenarioError(f"{key}.{name}: expected 1 or m = {m} values, got {arr.size}")
        return arr

    conditional = spec.get("conditional_integration", True)
    if not isinstance(conditional, bool):
        raise ScenarioError(f"{key}.conditional_integration: expected true or false, got "
                            f"{conditional!r}")
    given = limit("range", None)
    if "range" not in spec:
        rng = default_range(f_d_min, f_d_max)
    else:
        rng = None if given is None else (-given, given)
    return ForceInputSpec(
        range=rng,
        hold_samples=integer(spec.get("hold_samples", DEFAULT_HOLD_SAMPLES),
                             f"{key}.hold_samples", minimum=0, maximum=1000,
                             error=ScenarioError),
        filter_hz=real(spec.get("filter_hz", 0.0), f"{key}.filter_hz", nonnegative=True,
                       error=ScenarioError),
        integral_limit=limit("integral_limit", default_integral_limit(Kf, boundary_layer)
                             if switching else None),
        conditional_integration=conditional,
        damping=damping_from_spec(spec.get("damping"), f"{key}.damping"))


def ck_ready() -> bool:
    """Whether the stage's kernels are compiled (compiles them once when numba may be used)."""
    if ck.kernel.compiled:
        return True
    if not jit_available()[0]:
        return False
    try:
        ck.ensure_compiled()
    except Exception:  # numba could not compile: the Python kernels remain
        return False
    return True


class ConditionedController:
    """A controller behind the input stage and the torque limits (same ``step`` signature).

    Args:
        controller: The :class:`~vsc_force.control.controller.VscController`.
        spec: The conditioning.
        torque_limits: ±limits of the torque (nv), or None.
        sample_time: T_s [s] (for the reading filter).

    Attributes:
        clamped: Samples with a reading outside the range (held or clamped).
        held: Samples with a component held at its last reading inside the range.
        saturated: Samples whose torque was clipped to the limits.
        samples: Samples run.
    """

    def __init__(self, controller, spec: ForceInputSpec, torque_limits: np.ndarray | None,
                 sample_time: float):
        self.controller, self.spec, self.torque_limits = controller, spec, torque_limits
        a = (math.exp(-2.0 * math.pi * spec.filter_hz * sample_time)
             if spec.filter_hz > 0.0 else 0.0)
        self.damping = (ForceLoopDamping(spec.damping, sample_time) if spec.damping.on
                        else None)
        m = getattr(controller, "m", None) or next(
            (x.size for x in (*(spec.range or ()), spec.integral_limit) if x is not None), 1)
        nv = getattr(controller, "nv", None) or (0 if torque_limits is None
                                                 else len(torque_limits))
        # The stage's state and counts live in one work vector (kernels/conditioning_kernels).
        self._w = ck.new_work(m, nv, spec.hold_samples, a, spec.range, spec.integral_limit,
                              spec.conditional_integration, torque_limits)
        at = ck.offsets(m, nv)
        self._fc = self._w[at["fc"]:at["fc"] + m]
        self._before = self._w[at["before"]:at["before"] + m]
        self._guarded = spec.integral_limit is not None or spec.conditional_integration
        # One compiled call before and one after the compiled controller's step: the stage
        # of the loop's every sample (docs/campaigns.md). Else the same kernels in Python.
        fast = getattr(controller, "_fast", None)
        self._fused = None
        if fast is not None and self.damping is None and ck_ready():
            self._fused = fast.integral  # ∫e_f, the compiled step's buffer (a view)
        self.reset()

    def __getattr__(self, name):
        # Everything else (log, gains, bounds, kind, coordinates, ...) is the controller's.
        return getattr(self.__dict__["controller"], name)

    def reset(self) -> None:
        """Reset the controller, the filter and the counts."""
        self.controller.reset()
        if self.damping is not None:
            self.damping.reset()
        ck.reset_work(self._w)
        self._seen = False

    clamped = property(lambda self: int(self._w[ck.C_CLAMPED]),
                       doc="Samples with a reading outside the range (held or clamped).")
    held = property(lambda self: int(self._w[ck.C_HELD]),
                    doc="Samples with a component held at its last reading in the range.")
    saturated = property(lambda self: int(self._w[ck.C_SAT]),
                         doc="Samples whose torque was clipped to the limits.")
    samples = property(lambda self: int(self._w[ck.C_SAMPLES]), doc="Samples run.")

    @property
    def last_reading(self) -> np.ndarray | None:
        """The last conditioned reading (a copy), or None before the first."""
        return self._fc.copy() if self._seen else None

    def _reading(self, f) -> np.ndarray:
        """The reading as a contiguous float vector of m entries (NaN passes: an outlier)."""
        m = int(self._w[ck.C_M])
        try:
            f = np.ascontiguousarray(f, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidInput(f"force reading: expected {m} number(s), got {f!r}") from None
        if f.size != m:
            raise InvalidInput(f"force reading: expected m = {m} values, got {f.size}")
        return f

    def condition(self, f: np.ndarray) -> np.ndarray:
        """The reading the law sees: held or clamped, then filtered (updates the state)."""
        ck.condition(self._reading(f), self._w)
        self._seen = True
        return self._fc.copy()

    def step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """τ for the sample at t from the raw reading f (see the module docstring)."""
        integral = self._fused
        if integral is None:
            return self.act(t, q, v, self.condition(f))
        try:
            code = ck.condition_saving(f, integral, self._w)
        except TypeError:  # not a float64 vector: convert (or name the bad reading)
            code = ck.condition_saving(self._reading(f), integral, self._w)
        if code:  # not m entries: nothing changed
            self._reading(f)
        self._seen = True
        tau = self.controller.step(t, q, v, self._fc)
        ck.guard(tau, self._before, integral, self._w)
        return tau

    def act(self, t: float, q: np.ndarray, v: np.ndarray, fc: np.ndarray,
            controller=None, damping_scale: float = 1.0) -> np.ndarray:
        """τ from a reading already conditioned, by ``controller`` (default this stage's).

        ``damping_scale`` multiplies the force-loop damping's torque (the approach fades it
        in after the switch, :mod:`vsc_force.scenarios.approach`).
        """
        ctrl = self.controller if controller is None else controller
        if self._guarded:
            self._before[:] = ctrl.integral
        tau = ctrl.step(t, q, v, fc)
        if self.damping is not None and getattr(ctrl, "kind", None) in ("vsc", "nominal"):
            tau = tau + damping_scale * self.damping.torque(q, v, fc, ctrl)
        tau = np.ascontiguousarray(tau, dtype=float)
        integral = np.array(ctrl.integral, dtype=float)
        if ck.guard(tau, self._before, integral, self._w) & 2:
            ctrl.set_integral(integral)
        return tau

    def summary(self) -> dict:
        """The summary.json entries of the stage."""
        n = max(self.samples, 1)
        return {"force_input_clamped": int(self.clamped),
                "force_input_held": int(self.held),
                "force_input_clamped_fraction": self.clamped / n,
                "torque_saturated_fraction": self.saturated / n,
                **self._damping_summary()}

    def _damping_summary(self) -> dict:
        d = self.damping
        if d is None or d.gain is None:
            return {}
        return {"force_loop_damping": {"kind": d.spec.kind, "gain": d.gain.tolist(),
                                       "normal_damping_rule": d.normal_damping.tolist()}}


DEFAULT_HORIZON = 60.0
"""Time span over which f_d(t) is sampled for the default reading range [s]."""


def condition(controller, force_input: Mapping | ForceInputSpec | None = None,
              torque_limits: str | Sequence[float] | None = "urdf",
              sample_time: float | None = None,
              horizon: float = DEFAULT_HORIZON) -> ConditionedController:
    """The controller behind the input stage and the torque limits ``simulate`` uses.

    The defaults are the scenario's (module docstring): the reading range
    2 max|f_d| + 10 N (f_d sampled over [0, horizon]), one held sample, ∫e_f clamped to
    Δ/K_f and held while the torque saturates, the URDF's effort limits.

    Args:
        controller: A :class:`~vsc_force.control.controller.VscController` (or a baseline
            with the same ``step``).
        force_input: The keys of ``[controller.force_input]`` (docs/scenarios.md) or a
            :class:`ForceInputSpec`; None: the defaults.
        torque_limits: ``"urdf"`` (the estimated model's effort limits), ``"none"``, None
            (no limits) or nv limits [N or N m].
        sample_time: T_s [s]; needed by ``filter_hz`` and ``damping``.
        horizon: Time over which f_d(t) is sampled for the default range [s].

    Raises:
        InvalidInput: A bad key or value (named), or a filter or damping without
            ``sample_time``.
    """
    if isinstance(controller, ConditionedController):
        raise InvalidInput("condition: the controller is already conditioned; pass its "
                           "bare law (controller.controller)")
    robot = controller.coordinates.robot
    if isinstance(force_input, ForceInputSpec):
        spec = force_input
    else:
        times = np.linspace(0.0, real(horizon, "horizon", positive=True), 4001)
        f_d = np.array([controller.force_trajectory(float(t))[0] for t in times])
        g = controller.gains
        try:
            spec = force_input_from_spec(dict(force_input or {}), controller.m,
                                         f_d.min(axis=0), f_d.max(axis=0), g.Kf,
                                         g.boundary_layer, key="force_input",
                                         switching=controller.kind == "vsc")
        except ScenarioError as err:
            raise InvalidInput(str(err)) from None
    needs_ts = spec.filter_hz > 0.0 or spec.damping.on
    if sample_time is None:
        if needs_ts:
            raise InvalidInput("force_input: filter_hz and damping need sample_time [s]; "
                               "pass sample_time=T_s")
        sample_time = 0.0
    else:
        sample_time = real(sample_time, "sample_time", positive=True)
    if torque_limits is None:
        limits = None
    else:
        from ..plant.actuators import torque_limits_from_spec

        try:
            limits = torque_limits_from_spec(torque_limits if isinstance(torque_limits, str)
                                             else list(torque_limits), robot, "torque_limits")
        except ScenarioError as err:
            raise InvalidInput(str(err)) from None
    return ConditionedController(controller, spec, limits, float(sample_time))
