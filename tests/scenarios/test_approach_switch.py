"""The approach's switch stays bumpless with the force-loop damping and the sensor's spikes."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.scenarios.approach import APPROACH, TOUCHED
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.run_warnings import run_warnings
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

SHORT = ["approach.start_distance=0.01", "approach.max_distance=0.04"]
# A lightly damped compliant table (ζ = 0.15, ums2_realistic's) and the controller's
# damping of the force loop, -c_a dΦ̂/dt (docs/sensing.md), with the scenario's sensor.
DAMPED = ['plant.contact={kind="compliant",stiffness=1.0e6,damping=1000.0}',
          'controller.force_input.damping={kind="normal_velocity"}']


@pytest.mark.slow  # about 7 s (0.95 s simulated on the compliant plant)
def test_switch_with_the_force_loop_damping_is_within_its_bound():
    ex = build_experiment(Scenario.load("ums2_approach", [*DAMPED, *SHORT]))
    result = simulate(ex, duration=0.95, analyse=False)
    s = result.summary()
    assert s["approach_status"] == TOUCHED and s["sensor_spikes"] > 0
    assert "force_loop_damping" in s  # the damping ran (its gain from the rule)
    k = int(np.argmax(result.phase > APPROACH))
    scale = float(np.linalg.norm(result.tau[k]))
    assert s["switch_torque_jump"] <= s["switch_torque_bound"] + 1e-9 * scale
    assert not any("switch" in w for w in run_warnings(s))
    # Without the fade-in the damping's -c_a dΦ̂/dt at 5 cm/s stepped τ by about 100 N.
    assert s["max_abs_position_error_after_settling"] <= 2e-3
