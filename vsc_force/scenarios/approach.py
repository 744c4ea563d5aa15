"""The ``[approach]`` phases of a run: free space, touch-down, settle, contact.

:func:`build_approach` checks the table and finds the start configuration (``start_distance``
outside the estimated surface, Ψ as at the experiment's q0); :class:`ApproachRun` is the
phase machine :func:`~vsc_force.scenarios.simulation.simulate` steps instead of the
controller, and its :meth:`~ApproachRun.summary` adds the summary.json keys (docs/approach.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.approach import (
    APPROACH_KINDS,
    ApproachLaw,
    ApproachSpec,
    Switch,
    approach_from_spec,
    smoothstep,
    switch_to_contact,
)
from ..exceptions import ScenarioError

APPROACH, SETTLE, CONTACT = 0, 1, 2
"""The values of ``phase`` in result.npz."""
TOUCHED = "touched"
NO_CONTACT = "no contact within max_distance"
NO_CONTACT_YET = "no contact within duration"
HOLD = 0.2
"""Time [s] the reference waits at max_distance before the run ends without contact."""
SETTLED = 0.3
"""The force and position are judged from t_c + max(settle, SETTLED) [s] on."""


@dataclass(frozen=True)
class ApproachPlan:
    """The checked ``[approach]`` table and the start it implies.

    Attributes:
        spec: The table.
        q_start: Start configuration (nq): ``start_distance`` outside the estimated
            surfaces, Ψ = Ψ(q0).
    """

    spec: ApproachSpec
    q_start: np.ndarray


def build_approach(experiment) -> ApproachPlan | None:
    """The approach of an experiment's scenario, or None without ``[approach]``.

    Raises:
        ScenarioError: A bad key, a controller kind without a free-space law, or a start
            that cannot be reached or is not in free space.
    """
    table = experiment.scenario.data.get("approach")
    if table is None:
        return None
    spec = approach_from_spec(table)
    kind = experiment.scenario.data["controller"]["kind"]
    if kind not in APPROACH_KINDS:
        raise ScenarioError(f"approach: needs controller.kind in {list(APPROACH_KINDS)}, got "
                            f"{kind!r}")
    coords, m = experiment.coordinates_hat, experiment.m
    q0 = experiment.q0
    st = coords.evaluate(q0, np.zeros(coords.nv), check=False)
    target = st.r.copy()
    target[:m] = -spec.start_distance * np.linalg.norm(st.D, axis=1)
    q, residual = coords.solve(target, q0)
    if not residual <= 1e-9:
        raise ScenarioError(f"approach.start_distance: no configuration {spec.start_distance:g}"
                            f" m outside the estimated surface with Psi = Psi(q0) (residual "
                            f"{residual:.3g}); start closer")
    phi = experiment.coordinates.evaluate(q, np.zeros(coords.nv), check=False).r[:m]
    if np.any(phi >= 0.0):
        raise ScenarioError(f"approach.start_distance: the start {spec.start_distance:g} m "
                            f"outside the estimated surface is inside the true one (phi = "
                            f"{np.round(phi, 6).tolist()}); start farther away")
    return ApproachPlan(spec=spec, q_start=q)


class ApproachRun:
    """One run's phase machine: the approach law, touch-down, the switch, the VSC law.

    Args:
        plan: The approach plan.
        stage: The conditioning stage (:class:`~vsc_force.control.conditioning.
            ConditionedController`) around the scenario's controller.
    """

    def __init__(self, plan: ApproachPlan, stage):
        self.plan, self.spec, self.stage = plan, plan.spec, stage
        self.law = ApproachLaw(stage.controller, plan.spec, plan.q_start)
        self.phase, self.count, self.finished = APPROACH, 0, False
        self.t_c: float | None = None
        self.switch: Switch | None = None
        self.jump: float | None = None
        self.e_p_touch: np.ndarray | None = None

    def start(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at t = 0: the start configuration at rest."""
        q = self.plan.q_start.copy()
        return q, np.zeros(self.law.controller.nv)

    @property
    def log(self):
        """The log of the law that ran last."""
        return self.law.log if self.switch is None else self.switch.controller.log

    def step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """τ for the sample at t [s] from the raw reading f; updates the phase."""
        stage, spec = self.stage, self.spec
        fc = stage.condition(f)
        if self.switch is None:
            self.count = self.count + 1 if np.all(fc >= spec.contact_threshold) else 0
            if self.count < spec.confirm_samples:
                if t >= self.law.profile.end + HOLD:
                    self.finished = True
                return stage.act(t, q, v, fc, self.law)
            limits = stage.torque_limits
            tau_app = self.law.step(t, q, v, fc)
            if limits is not None:
                tau_app = np.clip(tau_app, -limits, limits)
            self.e_p_touch = self.law.log.e_p.copy()
            self.switch = switch_to_contact(self.law, fc, stage.spec.integral_limit)
            self.t_c = t
            tau = stage.act(0.0, q, v, fc, self.switch.controller, damping_scale=0.0)
            self.jump = float(np.linalg.norm(tau - tau_app))
        else:
            # The force-loop damping (absent in free space) fades in over T_u = unwind,
            # σ(τ/T_u): the switch sample's step stays the law's (switch_to_contact).
            fade = smoothstep((t - self.t_c) / spec.unwind)[0]
            tau = stage.act(t - self.t_c, q, v, fc, self.switch.controller, damping_scale=fade)
        self.phase = SETTLE if t - self.t_c < spec.settle else CONTACT
        return tau

    def summary(self, rec: dict, events: list) -> dict:
        """summary.json entries from the recorded arrays and the plant's events."""
        t = rec["t"]
        out = {"approach_status": TOUCHED if self.t_c is not None else
               (NO_CONTACT if self.finished else NO_CONTACT_YET),
               "touch_down_time": self.t_c,
               "peak_true_force": float(np.max(rec["f_true"])),
               "switch_torque_jump": self.jump,
               "switch_torque_bound": None if self.switch is None else self.switch.bound,
               "switch_integral_clamped": None if self.switch is None else
               self.switch.clamped,
               "touch_down_position_error": None if self.e_p_touch is None else
               float(np.max(np.abs(self.e_p_touch), initial=0.0))}
        touches = [e["time"] for e in events if e.get("kind") == "touch-down"]
        first = min(touches) if touches else self.t_c
        out["lift_offs_after_touch_down"] = (0 if first is None else sum(
            1 for e in events if e.get("kind") == "lift-off" and e["time"] >= first))
        if self.t_c is None:
            out.update(settled_time=None, max_abs_position_error_after_settling=None,
                       max_true_force_error_ratio_after_settling=None,
                       rms_true_force_error_ratio_after_settling=None)
            return out
        t_s = self.t_c + max(self.spec.settle, SETTLED)
        after = t >= t_s - 1e-12
        out["settled_time"] = t_s
        if np.any(after):
            f_d = rec["f_d"][after]
            ratio = np.abs(rec["f_true"][after] - f_d) / np.maximum(np.abs(f_d), 1e-9)
            out["max_abs_position_error_after_settling"] = float(
                np.max(np.abs(rec["e_p"][after]), initial=0.0))
            out["max_true_force_error_ratio_after_settling"] = float(np.max(ratio))
            out["rms_true_force_error_ratio_after_settling"] = float(np.sqrt(np.mean(
                (rec["f_true"][after] - f_d) ** 2)) / max(float(np.mean(np.abs(f_d))), 1e-9))
        else:
            out["max_abs_position_error_after_settling"] = None
            out["max_true_force_error_ratio_after_settling"] = None
            out["rms_true_force_error_ratio_after_settling"] = None
        return out


def campaign_metrics(summary: dict) -> dict:
    """The campaign metrics of an ``[approach]`` run, judged from settling on.

    The in-contact metrics span the whole run (the free flight, the impact and its bounce);
    here ``max_position_error`` and ``rms_force_error_ratio`` are the after-settling
    entries of :meth:`ApproachRun.summary` (NaN without contact), and ``contact_lost``
    means no touch-down or more than the one lift-off after it that an approach may have.
    """
    def num(key):
        value = summary.get(key)
        return float("nan") if value is None else float(value)

    return {"max_position_error": num("max_abs_position_error_after_settling"),
            "rms_force_error_ratio": num("rms_true_force_error_ratio_after_settling"),
            "contact_lost": (summary.get("approach_status") != TOUCHED
                             or summary.get("lift_offs_after_touch_down", 0) > 1)}
