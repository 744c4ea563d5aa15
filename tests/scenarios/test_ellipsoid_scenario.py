"""The built-in ``ur5_ellipsoid`` scenario: a new surface kind in closed loop.

The ellipsoid was added with its class and its kernel primitive only
(docs/architecture.md, "adding a kind"); here the whole stack (scenario table,
default Ψ on it, bounds, compiled controller and plant) runs on it. The full 4 s run is
slow; a short one stays in the default run.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from vsc_force.cli import main
from vsc_force.model.surfaces import Ellipsoid
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario


def run(tmp_path, *overrides) -> dict:
    argv = ["run", "ur5_ellipsoid", "--quiet", "--out", str(tmp_path)]
    for item in overrides:
        argv += ["--set", item]
    assert main(argv) == 0
    return json.loads((tmp_path / "summary.json").read_text())


def check(s: dict) -> None:
    assert s["contact_lost"] is False
    assert s["max_constraint_residual"] <= 1e-6
    assert s["max_abs_position_error"] <= 2e-3
    assert s["min_force"] > 0.0


def test_the_scenario_is_on_a_misplaced_tilted_ellipsoid():
    # The surfaces only: without the [uncertainty] box the bounds are not sampled (quicker).
    ex = build_experiment(Scenario.load("ur5_ellipsoid", ["uncertainty={}"]))
    true, estimate = ex.plant.surfaces[0], ex.controller.coordinates.surfaces[0]
    assert type(true) is Ellipsoid and type(estimate) is Ellipsoid
    assert np.linalg.norm(true.center - estimate.center) == pytest.approx(0.005, rel=1e-3)
    assert not np.allclose(true.rotation, np.eye(3))
    assert abs(true.value(ex.robot.frame_position(ex.q0, "tool0"))) < 1e-9  # on the true one


def test_short_closed_loop_run(tmp_path):
    check(run(tmp_path, "duration=0.4"))


@pytest.mark.slow
def test_full_run_tracks_within_two_millimetres(tmp_path):
    s = run(tmp_path)
    check(s)
    assert s["max_abs_position_error_after_reaching"] <= 2e-3
    assert s["rms_force_error_after_reaching"] <= 0.05 * s["mean_desired_force"]
