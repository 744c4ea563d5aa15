"""What a run's summary should make a user look twice at (printed by ``vsc-force run``).

:func:`run_warnings` reads a summary document (:meth:`SimulationResult.summary`) and
returns one line per surprise: the torque saturated in more than
:data:`SATURATION_WARN` of the samples, contact lost more than :data:`LIFT_OFF_WARN`
times after reaching (or touch-down), the reading's error far from the true force's (a
sensor's spikes, noise or bias, not the robot), the run diverged, or the approach's
switch stepped the torque by more than its bound. Each line names the summary key it
comes from.
"""

from __future__ import annotations

SATURATION_WARN = 0.05
"""Fraction of the samples with a clipped torque above which a run warns."""
LIFT_OFF_WARN = 3
"""Lift-offs after reaching (or touch-down) above which a run warns."""
READING_RATIO_WARN = 2.0
"""The reading's max error over the true force's max error above which a run warns."""
READING_GAP_WARN = 1.0
"""... and their difference above this [N]."""
SWITCH_MARGIN = 1.05
"""The switch's torque step may exceed its bound by this factor (rounding) before a warning."""


def _number(summary: dict, *keys: str) -> float | None:
    """The first of ``keys`` the summary holds as a number, else None."""
    for key in keys:
        value = summary.get(key)
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    return None


def lift_offs_after(summary: dict) -> int:
    """Lift-offs at or after the touch-down (approach) or the reaching time."""
    start = _number(summary, "touch_down_time", "reaching_time")
    if start is None:
        start = 0.0
    return sum(1 for e in summary.get("events", [])
               if e.get("kind") == "lift-off" and float(e.get("time", 0.0)) >= start)


def run_warnings(summary: dict) -> list[str]:
    """One line per surprise in a run's summary (module docstring)."""
    out = []
    if summary.get("diverged"):
        out.append(f"the run diverged (summary key diverged): "
                   f"{summary.get('divergence', 'see the message above')}")
    # The conditioning stage counts the samples it clipped; torque_saturation reads the
    # recorded τ (already clipped when the stage has the limits): the larger of the two.
    found = [x for x in (_number(summary, "torque_saturation"),
                         _number(summary, "torque_saturated_fraction")) if x is not None]
    sat = max(found) if found else None
    if sat is not None and sat > SATURATION_WARN:
        out.append(f"the torque saturated in {100 * sat:.3g} % of the samples (above "
                   f"{100 * SATURATION_WARN:g} %, torque_saturation): the controller is "
                   "not getting the torque it asks; lower the gains or check "
                   "plant.torque_limits")
    lifts = lift_offs_after(summary)
    if lifts > LIFT_OFF_WARN:
        out.append(f"contact lost {lifts} times after reaching (events of kind lift-off): "
                   "the force task was not held; check the estimated surface against the "
                   "true one (vsc-force check) and the friction")
    reading = _number(summary, "max_abs_force_error_after_reaching", "max_abs_force_error")
    true = _number(summary, "max_true_force_error")
    if reading is not None and true is not None and reading - true > READING_GAP_WARN \
            and reading > READING_RATIO_WARN * true:
        out.append(f"the reading's force error (max {reading:.4g} N) is the sensor's, not the "
                   f"robot's: the true force error is at most {true:.4g} N "
                   "(max_true_force_error)")
    jump, bound = _number(summary, "switch_torque_jump"), _number(summary, "switch_torque_bound")
    if jump is not None and bound is not None and jump > SWITCH_MARGIN * bound + 1e-9:
        out.append(f"the approach's switch stepped the torque by {jump:.4g} N m, above its "
                   f"bound {bound:.4g} N m (switch_torque_jump, switch_torque_bound)")
    return out
