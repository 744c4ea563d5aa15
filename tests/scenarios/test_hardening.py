"""Silent wrong results, hangs, misleading diagnoses and a newcomer's own robot.

The newcomer world is a planar 3-joint arm whose URDF is written here, pressing a wall
tilted 5 deg from the estimate, with friction and a link-mass error, and an explicit yaw
component of Ψ without a scale.
"""

from __future__ import annotations

import hashlib
import json
import os
import time

import numpy as np
import pytest

from vsc_force import Scenario, build_experiment, simulate
from vsc_force.cli import CHECK_FAILED, main
from vsc_force.exceptions import ScenarioError, SimulationDiverged
from vsc_force.scenarios.builders import load_base_robot, model_variant, surface_stack
from vsc_force.scenarios.outputs import output_dir, write_atomic


def _link(name: str, length: float, mass: float) -> str:
    izz = mass * length**2 / 12.0  # a rod about its centre
    return (f'  <link name="{name}"><inertial><origin xyz="{length / 2} 0 0"/>'
            f'<mass value="{mass}"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="{izz}" '
            f'iyz="0" izz="{izz}"/></inertial></link>\n')


def _joint(name: str, parent: str, child: str, x: float, revolute: bool = True) -> str:
    extra = ('<axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="200" '
             'velocity="5"/>') if revolute else ""
    return (f'  <joint name="{name}" type="{"revolute" if revolute else "fixed"}">'
            f'<parent link="{parent}"/><child link="{child}"/><origin xyz="{x} 0 0"/>'
            f'{extra}</joint>\n')


PLANAR3 = ('<?xml version="1.0"?>\n<robot name="planar3">\n  <link name="base"/>\n'
           + _link("link1", 0.4, 3.0) + _link("link2", 0.35, 2.0) + _link("link3", 0.15, 0.8)
           + '  <link name="tool"/>\n' + _joint("j1", "base", "link1", 0.0)
           + _joint("j2", "link1", "link2", 0.4) + _joint("j3", "link2", "link3", 0.35)
           + _joint("tool_joint", "link3", "tool", 0.15, revolute=False) + "</robot>\n")

WALL = """
name = "planar3_wall"
duration = {duration}
sample_time = 0.00125
substeps = 4

[robot]
model = "{model}"
contact_frame = "tool"
gravity = [0.0, -9.81, 0.0]

[plant]
friction = 0.2
link_masses = {{ link2 = 2.0 }}

[[plant.surfaces]]
kind = "plane"
point = [0.75, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
tilt = 5.0
tilt_axis = [0.0, 0.0, 1.0]

[controller]
link_masses = {{ link2 = 1.6 }}
surfaces = [ {{ kind = "plane", point = [0.75, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} ]
coordinates = [ {{ kind = "position", direction = [0.0, 1.0, 0.0] }},
                {{ kind = "rpy", angle = "yaw" }} ]
Kf = 0.2
Kp = 40.0
Ks = 10.0

[trajectory]
force = {{ kind = "constant", value = [10.0] }}

[trajectory.position]
kind = "cosine"
offset = [0.05, 0.0]
amplitude = [-0.05, 0.0]
omega = 3.14159
origin = "start"

[initial]
q = {{ j1 = 0.5, j2 = -1.0, j3 = 0.5 }}
"""


@pytest.fixture()
def newcomer(tmp_path):
    """The newcomer's folder: robots/planar3.urdf and wall.toml naming it relatively."""
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar3.urdf").write_text(PLANAR3)
    path = tmp_path / "wall.toml"
    path.write_text(WALL.format(duration=2.0, model="robots/planar3.urdf"))
    return path


def test_newcomer_explicit_yaw_is_scaled_and_check_names_it(newcomer, capsys, monkeypatch):
    monkeypatch.chdir(newcomer.parent.parent)  # the URDF path is relative to the scenario
    sc = Scenario.load(newcomer)
    exp = build_experiment(sc)
    yaw = exp.coordinates_hat.psi[1]
    assert 0.05 < yaw.scale < 0.3  # the default's inertia scaling, not 1
    assert exp.check().failures == []
    # Unscaled (as the newcomer wrote it), check names the component and its scale.
    raw = build_experiment(sc.with_overrides(["controller.coordinate_scaling=none"]))
    warning = raw.check().warnings
    assert any("Psi component 1 (yaw of contact frame)" in w
               and "controller.coordinates.1.scale" in w for w in warning), warning


def test_newcomer_run_tracks_within_2_mm(newcomer, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(newcomer), "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["max_abs_position_error"] < 2e-3
    assert not summary["contact_lost"]
    urdf = newcomer.parent / "robots" / "planar3.urdf"
    assert summary["urdf"]["path"] == str(urdf.resolve())
    assert summary["urdf"]["sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    scenario = json.loads((out / "scenario.json").read_text())
    assert scenario["robot"]["model"] == str(urdf.resolve())


def test_newcomer_unscaled_diverges_with_the_scaling_hint(newcomer):
    # Unlimited torque (as the newcomer first ran it): the run blows up at t = 0.006 s and
    # the message names the scale to set.
    sc = Scenario.load(newcomer, ["controller.coordinate_scaling=none", "duration=0.1",
                                  'plant.torque_limits="none"'])
    with pytest.raises(SimulationDiverged) as info:
        simulate(build_experiment(sc), analyse=False)
    assert "controller.coordinates.1.scale" in str(info.value)
    assert info.value.time < 0.1


def test_newcomer_unscaled_with_torque_limits_saturates_and_loses_contact(newcomer):
    # With the URDF's effort limits (the default) it does not blow up, but the torque
    # saturates in almost every sample (0.99 measured over 0.3 s) and contact is lost.
    sc = Scenario.load(newcomer, ["controller.coordinate_scaling=none", "duration=0.3"])
    summary = simulate(build_experiment(sc), analyse=False).summary()
    assert summary["torque_saturated_fraction"] > 0.5
    assert summary["contact_lost"]


def test_relative_urdf_is_read_next_to_the_scenario(newcomer, tmp_path, monkeypatch):
    elsewhere = tmp_path / "elsewhere" / "robots"
    elsewhere.mkdir(parents=True)
    (elsewhere / "planar3.urdf").write_text(PLANAR3.replace('value="3.0"', 'value="9.0"'))
    monkeypatch.chdir(elsewhere.parent)  # a different robots/planar3.urdf in the cwd
    sc = Scenario.load(newcomer)
    robot = load_base_robot(sc.data, sc.base_dir)
    assert robot.model.inertias[1].mass == pytest.approx(3.0)


def test_missing_urdf_says_file_not_found_and_where(newcomer):
    sc = Scenario.load(newcomer, ['robot.model="robots/nope.urdf"'])
    with pytest.raises(ScenarioError, match="URDF file not found") as info:
        build_experiment(sc)
    assert str(newcomer.parent / "robots" / "nope.urdf") in str(info.value)


def test_singular_start_says_the_robot_is_singular(newcomer):
    # The stretched arm: j2 = j3 = 0 puts the tool at 0.9 m, on a wall moved there.
    sc = Scenario.load(newcomer, [
        "initial.q.j1=0.0", "initial.q.j2=0.0", "initial.q.j3=0.0",
        "plant.surfaces.0.point=[0.9,0.0,0.0]", "plant.surfaces.0.tilt=0.0",
        "controller.surfaces.0.point=[0.9,0.0,0.0]", 'trajectory.position.amplitude=[0.0,0.0]',
        'trajectory.position.offset=[0.0,0.0]'])
    with pytest.raises(ScenarioError, match="robot's configuration is singular"):
        build_experiment(sc)


def test_massless_link_names_the_joint(newcomer):
    urdf = newcomer.parent / "robots" / "zero.urdf"
    start = PLANAR3.index('<link name="link3">')
    end = PLANAR3.index("</link>", start)
    link3 = _link("link3", 0.15, 0.0).replace('iyy="0.0"', 'iyy="0"').replace(
        'izz="0.0"', 'izz="0"').replace('ixx="1e-4"', 'ixx="0"').strip()
    urdf.write_text(PLANAR3[:start] + link3[: -len("</link>")] + PLANAR3[end:])
    sc = Scenario.load(newcomer, ['robot.model="robots/zero.urdf"'])
    with pytest.raises(ScenarioError, match=r"M\(q\) is singular \(joint\(s\) \['j3'\]"):
        build_experiment(sc)


def test_singular_psi_choice_says_psi(newcomer):
    # Ψ = position along the normal duplicates Φ: the robot is regular, Ψ is not.
    sc = Scenario.load(newcomer, [
        'controller.coordinates=[{kind="position",direction=[1.0,0.0,0.0]},'
        '{kind="rpy",angle="yaw"}]'])
    with pytest.raises(ScenarioError, match="choice of Psi is singular") as info:
        build_experiment(sc)
    assert str(info.value).startswith("controller.coordinates")


@pytest.mark.parametrize("override, needle", [
    ("plant.baumgarte_frequency=1e7", "plant.baumgarte_frequency = 1e+07"),
    ("robot.gravity=[0.0,-1e6,0.0]", "robot.gravity"),
    ("plant.disturbance.amplitude=[1e5,1e5]", "plant.disturbance peaks"),
])
def test_blow_ups_stop_as_diverged(override, needle):
    sc = Scenario.load("ums2_paper", [override, "duration=0.5"])
    with pytest.raises(SimulationDiverged, match="diverged at t = ") as info:
        simulate(build_experiment(sc), analyse=False)
    assert needle in str(info.value) and 0.0 <= info.value.time < 0.5


def test_negative_desired_force_fails_check_and_warns_on_run(tmp_path, capsys):
    bad = ["--set", "trajectory.force.offset=[-30.0]"]
    assert main(["check", "ums2_paper", *bad]) == CHECK_FAILED
    err = capsys.readouterr().err
    assert "f_d < 0 cannot be held on a unilateral contact" in err
    code = main(["run", "ums2_paper", "--quiet", "--out", str(tmp_path / "r"), *bad,
                 "--set", "duration=0.1"])
    err = capsys.readouterr().err
    assert code == 0 and "vsc-force: warning: f_d < 0 cannot be held" in err
    # Bilateral contact can pull: no failure.
    assert main(["check", "ums2_paper", *bad, "--set", "plant.unilateral=false"]) == 0


def test_reversed_force_direction_is_a_pull():
    sc = Scenario.load("ums2_paper", [
        'controller.force={kind="direction",direction=[-1.0,0.0,0.0]}'])
    message = build_experiment(sc).pull_warning()
    assert message and "points away from the surface" in message


def test_check_exit_status_and_stderr(capsys):
    assert main(["check", "ums2_paper"]) == 0
    captured = capsys.readouterr()
    assert "start: q0 = " in captured.out and "contact point" in captured.out
    assert main(["check", "ums2_paper", "--set", "controller.bounds.delta_M=1.0"]) == 3
    captured = capsys.readouterr()
    assert "assumption fails: configured delta_M = 1 is below the computed" in captured.err


def test_explicit_force_direction_without_kind_is_refused():
    sc = Scenario.load("ums2_paper", ["controller.force={direction=[1.0,0.0,0.0]}"])
    with pytest.raises(ScenarioError, match="without kind"):
        build_experiment(sc)


def test_show_prints_the_builtin_toml(capsys):
    assert main(["show", "ums2_paper"]) == 0
    text = capsys.readouterr().out
    assert 'name = "ums2_paper"' in text and Scenario.from_dict(
        __import__("tomllib").loads(text)).name == "ums2_paper"


def test_output_checked_before_the_simulation(tmp_path, capsys, monkeypatch):
    import vsc_force.scenarios.simulation as simulation

    def never(*args, **kwargs):  # pragma: no cover - must not be reached
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr(simulation, "simulate", never)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", "ums2_paper", "--quiet", "--out", str(blocker / "run")]) == 2
    assert "is a file" in capsys.readouterr().err


def test_missing_output_folder_is_created_and_writes_are_atomic(tmp_path):
    folder = output_dir(tmp_path / "a" / "b")
    assert folder.is_dir()
    target = folder / "x.json"
    write_atomic(target, "1\n")
    write_atomic(target, "2\n")
    assert target.read_text() == "2\n"
    assert [p.name for p in folder.iterdir()] == ["x.json"]  # no temp file left


def test_view_builders_are_public(newcomer):
    sc = Scenario.load(newcomer)
    robot = model_variant(load_base_robot(sc.data, sc.base_dir), sc.data["plant"], "tool",
                          "plant")
    assert robot.nv == 3 and surface_stack(sc.data["plant"]["surfaces"], "plant").m == 1


def test_compile_notice_when_the_cache_is_empty(monkeypatch, capsys, tmp_path):
    import vsc_force.cli as cli

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    monkeypatch.delenv("VSC_FORCE_NO_JIT", raising=False)
    monkeypatch.setattr(cli, "_NOTICE_DELAY", 0.0)
    cli._announce_compile()
    timers = list(cli._notices)
    assert timers
    for timer in timers:
        timer.join(5)
    assert "compiling the numba kernels once" in capsys.readouterr().err
    cli._cancel_notices()
    monkeypatch.setenv("VSC_FORCE_NO_JIT", "1")
    cli._announce_compile()
    assert not cli._notices and capsys.readouterr().err == ""


def test_a_refusal_with_an_empty_kernel_cache_is_one_line(monkeypatch, capsys, tmp_path):
    import vsc_force.cli as cli

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    monkeypatch.delenv("VSC_FORCE_NO_JIT", raising=False)
    monkeypatch.setattr(cli, "_NOTICE_DELAY", 0.5, raising=False)
    bad = tmp_path / "bad.urdf"  # refused while the experiment is built
    bad.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                   '<parent link="a"/><child link="b"/></joint></robot>')
    assert cli.main(["check", "ums2_paper", "--set", f'robot.model="{bad}"']) == 2
    time.sleep(0.7)  # a notice not cancelled would have been printed by now
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vsc-force: error:"), err


def test_progress_shows_after_a_few_seconds(capsys, monkeypatch):
    import vsc_force.cli as cli

    report = cli._progress_printer("x", after=0.0)
    report(0.5, 1.0)
    report(1.0, 1.0)
    assert "x:" in capsys.readouterr().err
    quiet = cli._progress_printer("y", after=1e9)
    quiet(0.5, 1.0)
    assert capsys.readouterr().err == "" or os.isatty(2)


def test_substeps_limit_is_checked_before_any_work():
    with pytest.raises(ScenarioError, match="substeps must be between 1 and 1000"):
        Scenario.load("ums2_paper", ["substeps=100000000"])
    with pytest.raises(ScenarioError, match="time_samples must be between 2 and 10001"):
        Scenario.load("ums2_paper", ["analysis.time_samples=100000000"])


def test_messages_show_plain_numbers():
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({**Scenario.load("ums2_paper").data, "duration": np.float64(0.0)})
    assert "np.float64" not in str(info.value)
