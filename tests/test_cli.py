"""The vsc-force command line: outputs, and one-line errors with a non-zero exit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsc_force import Scenario, VscForceError, build_experiment
from vsc_force.cli import main
from vsc_force.scenarios.results import ARRAY_KEYS, SUMMARY_KEYS


def fails(capsys, *argv):
    code = main(list(argv))
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("vsc-force: error: ") and "\n" not in err, err
    return err


def test_run_writes_summary_and_arrays(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "ums2_paper", "--quiet", "--out", str(out), "--set", "duration=0.25"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(summary)
    assert summary["scenario"] == "ums2_paper" and summary["duration"] == pytest.approx(0.25)
    with np.load(out / "result.npz") as npz:
        assert set(ARRAY_KEYS) <= set(npz.files)
        n = len(npz["t"])
        assert n == 201
        for key in ARRAY_KEYS:
            assert npz[key].shape[0] == n
            assert np.all(np.isfinite(npz[key]))
    assert "position error" in capsys.readouterr().out


def test_check_json(tmp_path, capsys):
    path = tmp_path / "check.json"
    assert main(["check", "ums2_paper", "--json", str(path)]) == 0
    d = json.loads(path.read_text())
    for key in ("bounds_configured", "bounds_computed", "gamma_ok", "reaching_time_bound",
                "contact_certificate"):
        assert key in d
    assert set(d["contact_certificate"]) >= {"c5_max", "c6", "holds"}
    assert d["bounds_computed"]["delta_M"] == pytest.approx(5.49, abs=0.01)
    out = capsys.readouterr().out
    assert "Eq. (20)" in out and "Theorem 2" in out and "Eq. (26)" in out


def test_list(capsys):
    assert main(["list"]) == 0
    assert "ums2_paper" in capsys.readouterr().out


@pytest.mark.parametrize("args, needle", [
    (["check", "nope"], "built-in scenarios are"),
    (["check", "ums2_paper", "--set", "controller.boundry_layer=0.1"], "boundary_layer"),
    (["check", "ums2_paper", "--set", "duration=[1,2]"], "duration: expected a number"),
    (["check", "ums2_paper", "--set", "controller.Kp=[20.0,1.0]"], "length 1"),
    (["check", "ums2_paper", "--set", "controller.Ks=[10.0]"], "length 2"),
    (["check", "ums2_paper", "--set", "initial.position_error=[0,0]"], "expected length 1"),
    (["check", "ums2_paper", "--set", "controller.boundary_layer=-0.1"], "boundary_layer"),
    (["check", "ums2_paper", "--set", "controller.bounds.gamma=1.2"], "Eq. (20)"),
    (["check", "ums2_paper", "--set", "controller.Kf=[0.0]"], "positive"),
    (["check", "ums2_paper", "--set", "controller.eps1=0"], "positive"),
    (["check", "ums2_paper", "--set", "robot.contact_frame=tip"], "frames are"),
    (["check", "ums2_paper", "--set", "robot.model=ums3"], "ums2"),
    (["check", "ums2_paper", "--set", "plant.surfaces.0.kind=torus"], "valid kinds"),
    (["check", "ums2_paper", "--set", "plant.surfaces.0.normal=[0,0,0]"], "non-zero"),
    (["check", "ums2_paper", "--set", "controller.kind=pid"], "kind"),
    (["check", "ums2_paper", "--set", "plant.disturbance.kind=noise"], "noise"),
    (["check", "ums2_paper", "--set", "plant.link_masses.elbow=3"], "arm"),
    (["check", "ums2_paper", "--set", "plant.friction=-0.1"], "non-negative"),
])
def test_one_line_errors(capsys, args, needle):
    err = fails(capsys, *args)
    assert needle in err


def test_not_toml(tmp_path, capsys):
    path = tmp_path / "broken.toml"
    path.write_text("[robot\nmodel = ")
    assert "not a valid TOML" in fails(capsys, "run", str(path))


def test_gamma_computed_above_one_is_refused(capsys):
    # Without configured bounds, gamma is computed; a far-off estimate violates Eq. 20.
    err = fails(capsys, "check", "ums2_paper", "--set", 'controller.bounds={}',
                "--set", "controller.surfaces.0.normal=[1.0,3.0,0.0]")
    assert "Eq. (20)" in err


KEYS = ["duration", "sample_time", "substeps", "name", "robot.model", "robot.contact_frame",
        "robot.gravity", "plant.friction", "plant.surfaces.0.normal", "plant.surfaces.0.kind",
        "plant.surfaces.0.point", "plant.disturbance.amplitude", "plant.disturbance.kind",
        "plant.link_masses.arm", "controller.kind", "controller.Kf", "controller.Kp",
        "controller.Ks", "controller.eps1", "controller.boundary_layer",
        "controller.bounds.gamma", "controller.coordinates.0.direction",
        "controller.coordinates.0.kind", "controller.force.direction",
        "trajectory.position.offset", "trajectory.force.kind", "initial.position_error",
        "initial.force", "uncertainty.friction", "plant.unilateral", "bogus.key",
        "controller.surfaces.0.radius", "plant.surfaces.1"]
VALUES = st.one_of(
    st.sampled_from(["0", "-1", "1e9", "0.3", "nan", "inf", '"nominal"', '"none"', "true",
                     "[]", "[1.0]", "[0.0, 0.0]", "[1.0, -0.2, 0.0]", "[0,0,0]", '"sphere"',
                     "{}", "{ kind = \"plane\" }", "abc", "[1, \"a\"]", "[-1.0]", "1.5",
                     '"panda"', '"tool"', "[0.5, 0.1]"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=3))
def test_random_overrides_never_traceback(overrides):
    items = [f"{k}={v}" for k, v in overrides]
    try:
        scenario = Scenario.load("ums2_paper", items)
        experiment = build_experiment(scenario)
        experiment.controller.step(0.0, experiment.q0, experiment.v0, experiment.f0)
    except VscForceError:
        pass
