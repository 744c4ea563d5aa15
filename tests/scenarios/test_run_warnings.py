"""The warnings and the printed summary of ``vsc-force run`` (from summary documents)."""

from __future__ import annotations

import io

from vsc_force.cli import print_summary
from vsc_force.scenarios.run_warnings import (
    LIFT_OFF_WARN,
    SATURATION_WARN,
    lift_offs_after,
    run_warnings,
)


def _summary(**more) -> dict:
    base = {"scenario": "x", "duration": 1.0, "sample_time": 0.001, "wall_time": 1.0,
            "max_abs_position_error": 1e-3, "max_abs_position_error_after_reaching": 1e-3,
            "rms_position_error": 5e-4, "max_abs_force_error": 1.0, "rms_force_error": 0.5,
            "min_force": 10.0, "contact_lost": False, "events": [],
            "max_constraint_residual": 1e-9, "reaching_time": 0.1,
            "reaching_time_bound": 0.2, "contact_certificate": None}
    base.update(more)
    return base


def test_a_quiet_run_has_no_warning():
    assert run_warnings(_summary(torque_saturation=0.0, max_true_force_error=0.9)) == []


def test_torque_saturation_above_5_percent_warns():
    assert run_warnings(_summary(torque_saturation=SATURATION_WARN)) == []
    (line,) = run_warnings(_summary(torque_saturation=0.9975))
    assert "99.8 %" in line and "torque_saturation" in line
    # The stage's count of clipped samples, where the recorded τ is already clipped.
    assert run_warnings(_summary(torque_saturated_fraction=0.5))
    assert run_warnings(_summary(torque_saturation=0.0, torque_saturated_fraction=0.5))


def test_contact_lost_after_reaching_counts_only_later_lift_offs():
    events = [{"kind": "lift-off", "time": 0.05}] + [
        {"kind": "lift-off", "time": 0.2 + 0.01 * i} for i in range(LIFT_OFF_WARN)]
    s = _summary(events=events)
    assert lift_offs_after(s) == LIFT_OFF_WARN and run_warnings(s) == []
    s["events"].append({"kind": "lift-off", "time": 0.9})
    (line,) = run_warnings(s)
    assert f"contact lost {LIFT_OFF_WARN + 1} times" in line


def test_sensor_error_far_from_the_true_one_warns():
    (line,) = run_warnings(_summary(max_abs_force_error=12.5, max_true_force_error=0.27))
    assert "12.5 N" in line and "0.27 N" in line
    assert run_warnings(_summary(max_abs_force_error=1.2, max_true_force_error=0.9)) == []


def test_switch_step_above_its_bound_warns():
    assert run_warnings(_summary(switch_torque_jump=0.0, switch_torque_bound=0.0)) == []
    (line,) = run_warnings(_summary(switch_torque_jump=39.5, switch_torque_bound=0.0128))
    assert "39.5" in line and "0.0128" in line


def test_diverged_warns():
    assert run_warnings(_summary(diverged=True))
    assert run_warnings(_summary(diverged=False)) == []


def _printed(summary) -> list[str]:
    out = io.StringIO()
    print_summary(summary, out)
    return out.getvalue().splitlines()


def test_summary_leads_with_the_true_force():
    lines = _printed(_summary(rms_true_force_error=0.27, max_true_force_error=0.5,
                              min_true_force=20.0, torque_saturation=0.0))
    assert lines[1].strip().startswith("true force error")
    assert "0.27 N" in lines[1] and "min true force 20 N" in lines[1]
    assert any(x.strip().startswith("reading error") for x in lines)


def test_vsc_only_lines_only_for_the_vsc():
    vsc = "\n".join(_printed(_summary(controller_kind="vsc")))
    osc = "\n".join(_printed(_summary(controller_kind="osc_force")))
    assert "reaching time" in vsc and "Eq. 26" in vsc
    assert "reaching time" not in osc and "Theorem 2" not in osc
