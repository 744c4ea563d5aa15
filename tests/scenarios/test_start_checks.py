"""``vsc-force check`` refuses a scenario that cannot be right (exit 3) or warns."""

from __future__ import annotations

import pytest

from vsc_force import cli


def _check(capsys, *sets: str) -> tuple[int, str]:
    args = ["check", "ums2_paper", "--set", "analysis.time_samples=3"]
    for s in sets:
        args += ["--set", s]
    code = cli.main(args)
    return code, capsys.readouterr().err


def test_the_paper_scenario_passes(capsys):
    code, err = _check(capsys)
    assert code == 0 and "assumption fails" not in err and "warning" not in err


def test_an_estimated_plane_34_cm_off_fails(capsys):
    code, err = _check(capsys, "controller.surfaces.0.point=[0.34,0,0]")
    assert code == cli.CHECK_FAILED
    line = next(x for x in err.splitlines() if "controller.surfaces.0 is" in x)
    assert "34 cm from plant.surfaces.0" in line and "[uncertainty]" in line


def test_an_estimate_inside_the_box_spread_passes(capsys):
    # The box tilts the true wall about the origin, where the run starts: there its worlds
    # do not move the wall, so a 3 mm offset is inside the 5 mm tolerance and 2 cm is not.
    assert _check(capsys, "controller.surfaces.0.point=[0.003,0,0]")[0] == 0
    assert _check(capsys, "controller.surfaces.0.point=[0.02,0,0]")[0] == cli.CHECK_FAILED


@pytest.mark.parametrize("override, words", [
    ("plant.friction=0.9", ["plant.friction = 0.9", "uncertainty.friction = [0, 0.2]"]),
    ("plant.link_masses.arm=12.0", ["plant.link_masses.arm = 12.0", "[6, 10]"]),
])
def test_a_true_world_outside_its_own_box_fails(capsys, override, words):
    code, err = _check(capsys, override)
    assert code == cli.CHECK_FAILED
    line = next(x for x in err.splitlines() if "outside its own uncertainty box" in x)
    assert all(w in line for w in words), line


def test_a_start_outside_the_joint_limits_fails(capsys):
    code, err = _check(capsys, "initial.position_error=[1.5]")
    assert code == cli.CHECK_FAILED
    assert "joint 'lift' at 1.5, outside its URDF range [-1, 1]" in err


def test_a_force_selection_of_the_wrong_sign_fails(capsys):
    code, err = _check(capsys, "controller.force.direction=[-1,0,0]")
    assert code == cli.CHECK_FAILED and "points away from the surface" in err


@pytest.mark.parametrize("override, words", [
    ("controller.Kp=1e6", ["controller.Kp = 1e+06", "K_p T_s = 1.25e+03", "Kp <= 800"]),
    ("controller.boundary_layer=1e9", ["boundary_layer = 1e+09", "Delta / K_p"]),
    ("controller.boundary_layer=1e-12", ["boundary_layer = 1e-12", "too thin"]),
    ("initial.force=[-5]", ["initial.force = [-5.0] N reads a pull"]),
])
def test_gains_and_signs_a_sampled_loop_cannot_follow_warn(capsys, override, words):
    _, err = _check(capsys, override)
    line = next((x for x in err.splitlines() if words[0] in x), "")
    assert line.startswith("vsc-force: warning:") and all(w in line for w in words), err
