"""The built-in freeform scenarios: ``panda_freeform`` (a scanned heightfield, a raster) and
``ur5_implicit`` (an expression, a spiral), in closed loop, and their bad-input refusals.

Short runs stay in the default suite; the whole raster, the ``nominal`` comparison and the
MuJoCo agreement are slow (docs/surfaces.md gives their measured numbers).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vsc_force.cli import main
from vsc_force.exceptions import VscForceError
from vsc_force.model.freeform import HeightField, Implicit
from vsc_force.model.paths import Raster
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario

F_D = 15.0  # [N] both scenarios' force


def run(tmp_path: Path, name: str, *overrides) -> tuple[dict, dict]:
    argv = ["run", name, "--quiet", "--out", str(tmp_path)]
    for item in overrides:
        argv += ["--set", item]
    assert main(argv) == 0
    arrays = dict(np.load(tmp_path / "result.npz"))
    return json.loads((tmp_path / "summary.json").read_text()), arrays


def true_force_rms(a: dict, t0: float) -> float:
    """rms(f_true - f_d) [N] from t0 on."""
    keep = a["t"] >= t0
    return float(np.sqrt(np.mean((a["f_true"] - a["f_d"])[keep] ** 2)))


def test_panda_freeform_believes_a_scan_of_the_true_panel():
    ex = build_experiment(Scenario.load("panda_freeform", ["uncertainty={}"]))
    true, scan = ex.plant.surfaces[0], ex.controller.coordinates.surfaces[0]
    assert type(true) is HeightField and type(scan) is HeightField
    assert true.heights.shape == (121, 121) and scan.heights.shape == (16, 16)
    assert isinstance(ex.controller.position_trajectory.base, Raster)
    assert ex.controller.path == "compiled" and ex.plant.path != "numpy"
    p0 = ex.robot.frame_position(ex.q0, "panda_hand_tcp")
    assert abs(true.value(p0)) < 1e-9
    assert 5e-5 < abs(scan.value(p0)) < 2e-3  # the scan's offset, tilt and noise


def test_panda_freeform_short_run(tmp_path):
    # Without the [uncertainty] box the bounds are not sampled over worlds (quicker).
    s, a = run(tmp_path, "panda_freeform", "duration=1.5", "uncertainty={}")
    assert s["max_abs_position_error"] <= 2e-3
    assert true_force_rms(a, 0.5) <= 0.05 * F_D
    assert s["contact_lost"] is False


def test_ur5_implicit_short_run(tmp_path):
    ex = build_experiment(Scenario.load("ur5_implicit", ["uncertainty={}"]))
    assert type(ex.plant.surfaces[0]) is Implicit and ex.controller.path == "compiled"
    s, a = run(tmp_path, "ur5_implicit", "duration=2.0", "uncertainty={}")
    assert s["max_abs_position_error"] <= 2e-3 and s["contact_lost"] is False
    assert true_force_rms(a, 0.5) <= 0.05 * F_D


@pytest.mark.slow
def test_panda_freeform_whole_raster_against_nominal(tmp_path):
    s, a = run(tmp_path / "vsc", "panda_freeform")
    assert s["max_abs_position_error"] <= 2e-3
    assert true_force_rms(a, 0.5) <= 0.05 * F_D
    assert s["contact_lost"] is False
    nominal, _ = run(tmp_path / "nominal", "panda_freeform", 'controller.kind="nominal"')
    assert nominal["max_abs_position_error"] >= 5 * s["max_abs_position_error"]


@pytest.mark.slow
def test_panda_freeform_mujoco_agrees_with_the_rigid_engine(tmp_path):
    pytest.importorskip("mujoco")
    # The first three raster lines (the whole raster, docs/surfaces.md: 0.993 mm against
    # 0.994 mm, runs for minutes on MuJoCo and is measured there, not here).
    common = ('plant.contact={kind="rigid"}', "duration=6.0", "uncertainty={}")
    rigid, _ = run(tmp_path / "rigid", "panda_freeform", *common)
    mj, _ = run(tmp_path / "mujoco", "panda_freeform", *common, 'plant.engine="mujoco"')
    assert rigid["max_abs_position_error"] <= 2e-3 and mj["max_abs_position_error"] <= 2e-3
    ratio = mj["max_abs_position_error"] / rigid["max_abs_position_error"]
    assert abs(ratio - 1.0) <= 0.30, ratio


@pytest.mark.parametrize("override, needle", [
    ("plant.surfaces.0.heights=[[0.0, nan, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]",
     r"plant\.surfaces\.0.*heights: 1 entries are not finite.*\[0, 1\]"),
    ('controller.surfaces.0.of.heights="panel.txt"', r"controller\.surfaces\.0.*\.npy"),
    ('controller.surfaces.0.resolution=-0.005', r"controller\.surfaces\.0.*resolution"),
])
def test_panda_freeform_bad_inputs_name_the_key(override, needle):
    with pytest.raises(VscForceError, match=needle) as info:
        build_experiment(Scenario.load("panda_freeform", ["uncertainty={}", override]))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("expression, needle", [
    ("z0 - z + w", r"plant\.surfaces\.0.*unknown symbol 'w'"),
    ("z0 - z +", r"plant\.surfaces\.0.*syntax error"),
])
def test_ur5_implicit_bad_expressions_name_the_key(expression, needle):
    with pytest.raises(VscForceError, match=needle) as info:
        build_experiment(Scenario.load("ur5_implicit", [
            "uncertainty={}", f'plant.surfaces.0.expression="{expression}"']))
    assert "\n" not in str(info.value)
