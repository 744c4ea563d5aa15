"""Runs that start in free space: ums2_approach and panda_approach.

Short runs start 1 cm from the estimated surface and end 0.55 s after touch-down: the rigid
UMS-2 stays in CI, the compliant, MuJoCo and Panda ones and the full-length runs are
``slow``. The 10 % force band is a max over every sample, so the acceptance runs switch the
sensor's one-sample spikes off; with the scenario's spikes on, the short run is a strict
xfail without the conditioning's outlier hold and a plain test with it (docs/approach.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vsc_force import cli
from vsc_force.control.conditioning import FORCE_INPUT_KEYS
from vsc_force.exceptions import ScenarioError
from vsc_force.kernels.jit import NO_JIT_VARIABLE
from vsc_force.scenarios.approach import (
    APPROACH,
    CONTACT,
    NO_CONTACT,
    SETTLE,
    TOUCHED,
    campaign_metrics,
)
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.results import SimulationResult
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate
from vsc_force.scenarios.uncertainty import uncertain_parameters

RIGID = 'plant.contact={kind="rigid"}'
MUJOCO = 'plant.engine="mujoco"'  # with RIGID: MuJoCo's own soft contact, not the compliant one
NO_SPIKES = "plant.sensor.spikes={rate_hz=0.0,magnitude=0.0}"
REPORTED = ("touch_down_time", "peak_true_force", "lift_offs_after_touch_down",
            "max_abs_position_error_after_settling",
            "max_true_force_error_ratio_after_settling",
            "rms_true_force_error_ratio_after_settling", "switch_torque_jump",
            "switch_torque_bound", "torque_saturated_fraction")
SHORT = ["approach.start_distance=0.01", "approach.max_distance=0.04"]


def _run(name, *sets, duration=None):
    sc = Scenario.load(name, list(sets))
    result = simulate(build_experiment(sc), duration=duration, analyse=False)
    return result, result.summary()


def _accept(result, summary, settle_samples=True):
    """What an approach run must meet: touched, at most one lift-off, force and position bands."""
    assert summary["approach_status"] == TOUCHED
    t_c = summary["touch_down_time"]
    assert t_c is not None and t_c > 0.0
    assert summary["lift_offs_after_touch_down"] <= 1
    assert summary["max_true_force_error_ratio_after_settling"] <= 0.10
    assert summary["max_abs_position_error_after_settling"] <= 2e-3
    assert summary["switch_integral_clamped"] is False
    tau = result.tau
    k = int(np.argmax(result.phase > APPROACH))
    scale = float(np.linalg.norm(tau[k]))
    assert summary["switch_torque_jump"] <= summary["switch_torque_bound"] + 1e-9 * scale
    # The recorded phases: approach, then settle, then contact, never back.
    phase = result.phase
    assert phase[0] == APPROACH and phase[-1] == CONTACT and np.all(np.diff(phase) >= 0)
    assert result.t[k] == pytest.approx(t_c)
    assert np.all(phase[result.t >= t_c + 0.2 + 1e-9] == CONTACT)
    assert np.all(phase[(result.t >= t_c) & (result.t < t_c + 0.2 - 1e-9)] == SETTLE)
    # The free-space samples carry no true force before the physical touch-down.
    first = min(e["time"] for e in summary["events"] if e["kind"] == "touch-down")
    assert np.all(result.f_true[result.t < first - 1e-3] == 0.0)
    assert summary["peak_true_force"] == pytest.approx(float(result.f_true.max()))


def test_ums2_short_rigid():
    result, summary = _run("ums2_approach", RIGID, NO_SPIKES, *SHORT, duration=1.05)
    _accept(result, summary)
    # The wall is 1 cm beyond the estimate: contact after about 2 cm of travel at 5 cm/s.
    assert 0.45 < summary["touch_down_time"] < 0.55
    first = min(e["time"] for e in summary["events"] if e["kind"] == "touch-down")
    assert 0.0 <= summary["touch_down_time"] - first < 0.05
    assert summary["switch_torque_bound"] == 0.0  # Ĉ = 0 on the UMS-2: exact
    # A campaign judges the run from settling on (its whole-run rms includes the impact).
    metrics = campaign_metrics(summary)
    assert metrics["contact_lost"] is False
    assert metrics["max_position_error"] == summary["max_abs_position_error_after_settling"]
    assert metrics["rms_force_error_ratio"] < 0.05 < (summary["rms_force_error"]
                                                      / summary["mean_desired_force"])


# The input conditioning replaces an out-of-range reading by the last good one
# (``hold_samples``); without it a spike is clamped and the band fails (docs/approach.md).
HOLDS_OUTLIERS = "hold_samples" in FORCE_INPUT_KEYS


@pytest.mark.xfail(not HOLDS_OUTLIERS, strict=True, raises=AssertionError, reason=(
    "the scenario's sensor spikes (2 /s of 500 N, clamped by the conditioning range) move "
    "the true force 23 % off f_d after settling; rms 3.7 % (docs/approach.md)"))
def test_ums2_short_rigid_with_the_scenarios_spikes():
    result, summary = _run("ums2_approach", RIGID, *SHORT, duration=1.05)
    assert summary["sensor_spikes"] > 0
    _accept(result, summary)


def _mujoco():
    pytest.importorskip("mujoco")


@pytest.mark.slow  # about 77 s measured on the loaded 2-core machine
def test_ums2_short_mujoco():
    _mujoco()
    result, summary = _run("ums2_approach", MUJOCO, RIGID, NO_SPIKES, *SHORT, duration=1.05)
    _accept(result, summary)
    assert 0.45 < summary["touch_down_time"] < 0.55
    assert 0.0 < result.penetration.max() < 1e-4  # MuJoCo's soft contact, < 0.1 mm


@pytest.mark.slow
def test_panda_short_mujoco():
    _mujoco()
    result, summary = _run("panda_approach", MUJOCO, RIGID, NO_SPIKES, *SHORT, duration=0.85)
    _accept(result, summary)


@pytest.mark.slow  # 208 s measured on the loaded 2-core machine
def test_panda_short_rigid():
    result, summary = _run("panda_approach", RIGID, NO_SPIKES, *SHORT, duration=0.85)
    _accept(result, summary)
    assert summary["switch_torque_bound"] > 0.0


@pytest.mark.slow  # the compliant plant is numpy-only: about 60 s
def test_ums2_short_compliant():
    result, summary = _run("ums2_approach", NO_SPIKES, *SHORT, duration=0.95)
    assert summary["approach_status"] == TOUCHED
    t_c = summary["touch_down_time"]
    after = result.t >= t_c + 0.3
    assert after.sum() > 50
    ratio = np.abs(result.f_true[after] - result.f_d[after]) / result.f_d[after]
    assert ratio.max() <= 0.10
    assert np.abs(result.e_p[after]).max() <= 2e-3
    assert summary["lift_offs_after_touch_down"] <= 1
    assert result.penetration.max() > 0.0


def _far_wall(beyond=0.02):
    """UMS-2 overrides that put the true wall ``beyond`` past max_distance (along x).

    The true wall n·p = s |n| (n = [1, -0.3, 0], shifted s along its unit normal) crosses
    y = 0 at x = s |n| / n_x; the start is at x = -0.01 and the reference stops 0.04 later.
    """
    n = np.array([1.0, -0.3, 0.0])
    x_wall = -0.01 + 0.04 + beyond
    return [RIGID, *SHORT, f"plant.surfaces.0.shift={x_wall * np.linalg.norm(n) / n[0]}"]


def test_no_contact_within_max_distance(tmp_path, capsys):
    sets = _far_wall()
    argv = ["run", "ums2_approach", "--quiet", "--out", str(tmp_path / "out")]
    for s in sets:
        argv += ["--set", s]
    assert cli.main(argv) == cli.APPROACH_FAILED != 0
    assert NO_CONTACT in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    result = SimulationResult.load(tmp_path / "out")
    assert summary["approach_status"] == NO_CONTACT
    assert summary["touch_down_time"] is None and summary["lift_offs_after_touch_down"] == 0
    assert np.all(result.phase == APPROACH)
    assert result.t[-1] < 1.2                       # the run ended, it did not go on
    assert float(np.max(np.abs(result.f_true))) == 0.0
    metrics = campaign_metrics(summary)
    assert metrics["contact_lost"] is True and math.isnan(metrics["max_position_error"])
    # The reference stops at max_distance = 4 cm; the law tracks the normal velocity, not
    # the distance, so the travel along x falls a few mm short (35.7 mm measured), and the
    # tool never gets beyond the reference, let alone to the wall 2 cm past it.
    travel = result.p[:, 0] - result.p[0, 0]
    assert 0.03 < travel.max() <= 0.04 + 1e-3


def test_numpy_and_compiled_controller_paths_agree(monkeypatch):
    """Touch-down and switch (wall at the estimate, 1 cm away) on both controller paths."""
    sets = [RIGID, NO_SPIKES, *SHORT, "plant.surfaces.0.shift=0.0"]
    runs = {}
    for no_jit in (False, True):
        if no_jit:
            monkeypatch.setenv(NO_JIT_VARIABLE, "1")
        else:
            monkeypatch.delenv(NO_JIT_VARIABLE, raising=False)
        ex = build_experiment(Scenario.load("ums2_approach", sets))
        result = simulate(ex, duration=0.45, analyse=False)
        runs[ex.controller.path] = (result, result.summary())
    assert set(runs) <= {"numpy", "compiled"} and "numpy" in runs
    if len(runs) == 1:
        pytest.skip("numba is not available: only the numpy path runs")
    (fast, s_fast), (slow, s_slow) = runs["compiled"], runs["numpy"]
    assert s_fast["touch_down_time"] == s_slow["touch_down_time"] is not None
    assert np.array_equal(fast.phase, slow.phase) and np.any(fast.phase == SETTLE)
    np.testing.assert_allclose(fast.tau, slow.tau, rtol=1e-7, atol=1e-7)


def test_without_approach_every_sample_is_contact():
    result, summary = _run("ums2_paper", duration=0.05)
    assert np.all(result.phase == CONTACT) and "approach_status" not in summary


@pytest.mark.parametrize("sets, words", [
    (["approach.speed=-1.0"], "approach.speed"),
    (["approach.sped=1.0"], "unknown key 'sped'"),
    (["approach.start_distance=0.0"], "approach.start_distance"),
    (["controller.kind=osc_force"], "approach: needs controller.kind"),
    (["approach.start_distance=-0.02"], "approach.start_distance"),
])
def test_bad_approach_is_one_line(sets, words, capsys):
    with pytest.raises(ScenarioError, match=words) as err:
        build_experiment(Scenario.load("ums2_approach", [RIGID, *sets]))
    assert "\n" not in str(err.value)
    argv = ["check", "ums2_approach", "--set", RIGID]
    for s in sets:
        argv += ["--set", s]
    assert cli.main(argv) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_start_inside_the_true_surface_is_refused():
    with pytest.raises(ScenarioError, match="inside the true one"):
        build_experiment(Scenario.load("ums2_approach", [RIGID, "plant.surfaces.0.shift=-0.06"]))


def test_surface_offset_in_the_uncertainty_box():
    sc = Scenario.load("ums2_approach")
    params = dict((p, (lo, hi)) for p, lo, hi in uncertain_parameters(sc.data))
    assert params["surfaces.0.shift"] == (-0.02, 0.02)
    ex = build_experiment(Scenario.load("ums2_approach", [RIGID]))
    offsets = set()
    for world in ex.worlds:
        plane = world.coordinates.surfaces.surfaces[0]
        n = plane.normal / np.linalg.norm(plane.normal)
        offsets.add(round(float(n @ plane.point), 6))
    assert {-0.02, 0.02, 0.01} <= offsets  # the vertices, and the nominal 1 cm


@pytest.mark.slow  # about 70 s each on the loaded machine
@pytest.mark.parametrize("shift, t_c", [(-0.02, 0.70), (0.02, 1.51)])
def test_ums2_at_the_walls_extreme_offsets(shift, t_c):
    """The wall at the vertices of [uncertainty] "surfaces.0.shift" (3 and 7 cm away)."""
    result, summary = _run("ums2_approach", RIGID, NO_SPIKES, f"plant.surfaces.0.shift={shift}",
                           duration=2.2)
    _accept(result, summary)
    assert summary["touch_down_time"] == pytest.approx(t_c, abs=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ums2_approach", "panda_approach"])
@pytest.mark.parametrize("contact", ["rigid", "compliant", "mujoco"])
def test_full_length(name, contact):
    if contact == "mujoco":
        _mujoco()
    sets = [NO_SPIKES] + {"rigid": [RIGID], "compliant": [], "mujoco": [MUJOCO, RIGID]}[contact]
    result, summary = _run(name, *sets)
    print(name, contact, {k: summary.get(k) for k in REPORTED})  # for docs/approach.md (-s)
    _accept(result, summary)
    assert math.isclose(result.t[-1], Scenario.load(name).duration, abs_tol=1e-9)


@pytest.mark.slow
@pytest.mark.xfail(not HOLDS_OUTLIERS, strict=True, raises=AssertionError,
                   reason="clamped sensor spikes (see the short run above)")
@pytest.mark.parametrize("name", ["ums2_approach", "panda_approach"])
def test_full_length_with_the_scenarios_sensor(name):
    """The scenario as it is: compliant contact, the realistic sensor with its spikes."""
    result, summary = _run(name)
    print(name, "as is", {k: summary.get(k) for k in REPORTED})
    assert summary["sensor_spikes"] > 0
    _accept(result, summary)
