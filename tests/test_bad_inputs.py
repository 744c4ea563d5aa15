"""A table of bad inputs: each ends in one line ``vsc-force: error: ...`` with exit 2.

Every row is a command line (``check`` or ``run`` on ``ums2_paper`` unless given) and a
piece of the message it must print: the key and what is wrong, never a traceback, a numpy
repr or "a integer". The API rows call the Python functions and expect a VscForceError.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsc_force import Scenario, VscForceError, build_experiment
from vsc_force.cli import main
from vsc_force.scenarios.schema import apply_override

FORCE = "controller.force="
DIRECTION = FORCE + '{kind="direction",direction='

# (overrides, needle): `vsc-force check ums2_paper --set ...` must fail with the needle.
OVERRIDES = [
    (["duration=-1"], "duration must be positive"),
    (["duration=true"], "duration: expected a number"),
    (["duration=1e9"], "exceeds 5e7 samples"),
    (["sample_time=0"], "sample_time must be positive"),
    (["sample_time=10"], "must not exceed duration"),
    (["substeps=0"], "substeps must be between 1 and 1000"),
    (["substeps=100000000"], "substeps must be between 1 and 1000"),
    (["substeps=1.5"], "substeps: expected an integer"),
    (["substeps=true"], "substeps: expected an integer"),
    (["analysis.time_samples=100000000"], "analysis.time_samples must be between 2 and"),
    (["analysis.time_samples=1"], "analysis.time_samples must be between 2 and"),
    (["analysis.max_world_samples=0"], "analysis.max_world_samples must be between"),
    (["analysis.max_world_samples=10000000"], "analysis.max_world_samples must be between"),
    (["analysis.warn_condition=0"], "analysis.warn_condition must be positive"),
    (['name="../../x"'], "name: '../../x' is not a plain name"),
    (['name="/tmp/x"'], "is not a plain name"),
    (['name=".hidden"'], "is not a plain name"),
    (['name=""'], "is not a plain name"),
    (["plant.surfaces.-1.normal=[1.0,0.0,0.0]"], "negative index '-1'"),
    (["controller.Kp.-1=3"], "negative index"),
    (["plant.surfaces.5.normal=[1.0,0.0,0.0]"], "index 5 is out of range"),
    (["plant.surfaces.x=1"], "is a list; use an index"),
    (["substeps.x=1"], "substeps: is an integer, it has no key 'x'"),
    (["nokey=1"], "unknown key 'nokey'"),
    (["plant.frictoin=0.1"], "did you mean 'friction'"),
    (["plant.friction=-0.1"], "plant.friction must be non-negative"),
    (["plant.friction=nan"], "plant.friction: expected a number (finite)"),
    (["plant.friction=inf"], "plant.friction: expected a number (finite)"),
    (["plant.friction=[0.1]"], "plant.friction: expected a number"),
    (["plant.unilateral=1"], "plant.unilateral: expected a boolean"),
    (["controller.Kp=0"], "controller.Kp must be positive"),
    (["controller.Kp=[1.0,2.0,3.0]"], "controller"),
    (["controller.Ks=-1"], "controller.Ks must be positive"),
    (["controller.Kf=[]"], "controller.Kf: expected a number or list of numbers"),
    (["controller.eps1=0"], "controller.eps1 must be positive"),
    (["controller.boundary_layer=0"], "controller.boundary_layer must be positive"),
    (["controller.boundary_layer=false"], "controller.boundary_layer: expected a number"),
    ([FORCE + "{direction=[1.0,0.0,0.0]}"], "'direction' is given without kind"),
    ([DIRECTION + "[0.0,1.0,0.0]}"], "from the estimated surface normal"),
    ([DIRECTION + "[0.0,0.0,1.0]}"], "cannot be measured along a tangent direction"),
    ([DIRECTION + "[nan,0.0,0.0]}"], "controller.force.direction must be finite"),
    ([DIRECTION + "[0.0,0.0,0.0]}"], "controller.force.direction: must be non-zero"),
    ([DIRECTION + "[1.0,0.0]}"], "controller.force.direction must have length 3"),
    ([DIRECTION + "[[1.0,0.0,0.0],[0.0,1.0,0.0]]}"], "expected 1 direction(s)"),
    ([FORCE + '{kind="foo"}'], "unknown force selection kind 'foo'"),
    ([FORCE + '{kind="normal",direction=[1.0,0.0,0.0]}'], "unknown key 'direction'"),
    ([FORCE + "3"], "controller.force: expected a force selection table"),
    (['robot.model="nope.urdf"'], "URDF file not found: 'nope.urdf'"),
    (['robot.model="no/such/arm.urdf"'], "URDF file not found"),
    (['robot.model="nope_robot"'], "unknown robot 'nope_robot'"),
    (["robot.model=3"], "robot.model: expected a string"),
    (['robot.contact_frame="nope"'], "unknown frame 'nope'"),
    (["robot.gravity=[0.0,0.0]"], "gravity must be 3 finite numbers"),
    (["robot.gravity=[0.0,true,0.0]"], "robot.gravity: expected a list of numbers"),
    (["robot.locked_values.lfit=0.1"], "robot.locked_values.lfit: not a locked joint"),
    (['robot.locked_joints=["nope"]'], "unknown"),
    (['trajectory.position.kind="foo"'], "unknown trajectory kind 'foo'"),
    (["trajectory.position.offset=[true]"], "trajectory.position.offset.0: expected a number"),
    (["trajectory.force.omega=true"], "trajectory.force.omega: expected a number"),
    (["trajectory.position.offset=[0.1,0.2]"], "trajectory.position"),
    (['trajectory.force.origin="start"'], "only 'absolute' is valid"),
    (['trajectory.position.origin="foo"'], "trajectory.position"),
    (["plant.disturbance.frequency=true"], "plant.disturbance.frequency: expected a number"),
    (["plant.disturbance.amplitude=[10.0,false]"], "plant.disturbance.amplitude.1"),
    (['plant.disturbance={kind="foo"}'], "unknown disturbance kind 'foo'"),
    (['controller.coordinates=[{kind="position",direction=[0.0,true,0.0]}]'],
     "controller.coordinates.0.direction.1: expected a number"),
    (['controller.coordinates=[{kind="joint",joint="lift",scale=true}]'],
     "controller.coordinates.0.scale: expected a number"),
    (['controller.coordinates="foo"'], "expected a list of coordinate tables or one of"),
    (['controller.coordinates=[{kind="joint",joint="nope"}]'], "unknown"),
    (['controller.coordinates=[{kind="foo"}]'], "controller.coordinates.0"),
    (['controller.redundant_joints=["lift"]'], "applies only to the default Psi"),
    (['controller.coordinate_scaling="foo"'], "controller"),
    (["plant.link_masses.nope=1.0"], "plant.link_masses"),
    (["plant.link_mass_scale.nope=1.0"], "plant.link_mass_scale"),
    (['plant.payload_frame="nope"'], "plant.payload_frame: unknown frame 'nope'"),
    (["plant.payload=-1"], "plant.payload must be non-negative"),
    (["plant.link_masses.arm=0"], "plant.link_masses.arm must be positive"),
    (["controller.link_masses.arm=true"], "controller.link_masses.arm: expected a number"),
    (["controller.bounds.delta_M=-1"], "controller.bounds.delta_M must be non-negative"),
    (["controller.bounds.gamma=1.5"], "gamma"),
    (["uncertainty.nope=[0.0,1.0]"], "uncertainty: 'nope' is not a parameter of [plant]"),
    (["uncertainty.friction=[1.0,0.0]"], "expected an interval [lo, hi] with lo <= hi"),
    (["uncertainty.friction=3"], "expected an interval"),
    (['uncertainty."surfaces.-1.tilt"=[0.0,1.0]'], "uncertainty"),
    (["initial.position_error=[1.0,2.0,3.0]"], "initial.position_error: expected length 1"),
    (["initial.position_error=[true]"], "initial.position_error: expected a list of numbers"),
    (['initial.q.nope=0.1'], "unknown joint 'nope'"),
    (["initial.force=[1.0,2.0]"], "initial.force: expected length 1"),
    (["plant.surfaces.0.normal=[0.0,0.0,0.0]"], "plant.surfaces.0"),
    (["plant.surfaces.0.normal=[1.0,true,0.0]"], "plant.surfaces.0.normal.1: expected a number"),
    (['plant.surfaces.0.kind="foo"'], "unknown surface kind 'foo'"),
    (["plant.surfaces=[]"], "plant.surfaces: at least one surface is needed"),
    (["plant.surfaces.0.normal=[1e300,0.0,0.0]"], "is too large (its norm overflows)"),
    (["controller.surfaces.0.normal=[1e300,1e300,0.0]"], "controller.surfaces.0.normal"),
    (["plant.surfaces=3"], "plant.surfaces: expected a list of surface tables"),
    (["plant.baumgarte_frequency=-1"], "plant"),
    (["foo"], "override must look like KEY=VALUE"),
    (["=1"], "override key must be a dotted path"),
    (["a..b=1"], "override key must be a dotted path"),
]


def _fails(capsys, argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    lines = [line for line in err.splitlines() if not line.startswith("vsc-force: compiling")]
    assert len(lines) == 1 and lines[0].startswith("vsc-force: error: "), err
    assert "Traceback" not in err and "np.float64" not in err and " a integer" not in err
    return lines[0]


@pytest.mark.parametrize("overrides, needle", OVERRIDES,
                         ids=[o[0][:40] for o, _ in OVERRIDES])
def test_bad_override_is_one_line(capsys, overrides, needle):
    argv = ["check", "ums2_paper"]
    for item in overrides:
        argv += ["--set", item]
    assert needle in _fails(capsys, argv)


def _files(tmp_path):
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    a_dir = tmp_path / "folder"
    a_dir.mkdir()
    return a_file, a_dir


# Output paths: refused before any simulation (so the commands are cheap).
PATH_CASES = [
    (lambda f, d: ["run", "ums2_paper", "--quiet", "--out", str(f)], "is an existing file"),
    (lambda f, d: ["run", "ums2_paper", "--quiet", "--out", str(f / "sub")], "is a file, so no"),
    (lambda f, d: ["run", "ums2_paper", "--quiet", "--out", "/proc/vsc-force-test"],
     "cannot write into"),
    (lambda f, d: ["check", "ums2_paper", "--json", str(d)], "is a folder"),
    (lambda f, d: ["check", "ums2_paper", "--json", str(f / "x.json")], "is a file, so no"),
    (lambda f, d: ["check", "ums2_paper", "--json", "/proc/vsc-force-test.json"],
     "cannot write into"),
    (lambda f, d: ["demo", "--quiet", "--out", str(f)], "is an existing file"),
    (lambda f, d: ["demo", "--quiet", "--out", str(f / "sub")], "is a file, so no"),
    (lambda f, d: ["view", "ums2_paper", "--html", str(d)], "--html"),
    (lambda f, d: ["view", "ums2_paper", "--html", str(f / "x.html")], "is a file, so no"),
    (lambda f, d: ["bench", "--json", str(d)], "is a folder"),
    (lambda f, d: ["bench", "--json", str(f / "b.json")], "is a file, so no"),
]


@pytest.mark.parametrize("make, needle", PATH_CASES, ids=[str(i) for i in range(len(PATH_CASES))])
def test_bad_output_path_is_one_line(tmp_path, capsys, make, needle):
    a_file, a_dir = _files(tmp_path)
    assert needle in _fails(capsys, make(a_file, a_dir))


def test_other_commands(tmp_path, capsys):
    assert "unknown scenario 'nope'" in _fails(capsys, ["check", "nope"])
    assert "unknown built-in scenario 'nope'" in _fails(capsys, ["show", "nope"])
    assert "unknown scenario" in _fails(capsys, ["view", "nope"])
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [")
    assert "not a valid TOML file" in _fails(capsys, ["check", str(bad)])
    assert "not a result directory" in _fails(capsys, ["view", str(tmp_path)])


# API rows: the same checks from Python.
API = [
    (lambda: Scenario.load("nope"), "unknown scenario"),
    (lambda: Scenario.from_dict({}), "missing required key"),
    (lambda: Scenario.load("ums2_paper", ["substeps=100000000"]), "substeps must be between"),
    (lambda: Scenario.load("ums2_paper", ["name=../x"]), "not a plain name"),
    (lambda: apply_override(Scenario.load("ums2_paper").data, "plant.surfaces.-1.kind",
                            "plane"), "negative index"),
    (lambda: Scenario.load("ums2_paper", ["plant.disturbance.frequency=true"]), "boolean"),
]


@pytest.mark.parametrize("call, needle", API, ids=[str(i) for i in range(len(API))])
def test_api_bad_input(call, needle):
    with pytest.raises(VscForceError, match=None) as info:
        call()
    message = str(info.value)
    assert needle in message and "\n" not in message, message


def test_table_size():
    assert len(OVERRIDES) + len(PATH_CASES) + len(API) + 5 >= 80


# ------------------------------------------------------------ random overrides
_KEYS = ["duration", "sample_time", "substeps", "name", "robot.model", "robot.gravity",
         "robot.locked_values.lift", "plant.friction", "plant.surfaces.0.normal",
         "plant.surfaces.-1.normal", "plant.surfaces.0.tilt", "plant.disturbance.amplitude",
         "plant.disturbance.frequency", "plant.link_masses.arm", "plant.link_mass_scale.arm",
         "plant.payload_frame", "plant.baumgarte_frequency", "controller.kind",
         "controller.Kp", "controller.Ks", "controller.force", "controller.force.direction",
         "controller.force.kind", "controller.coordinates", "controller.coordinates.0.scale",
         "controller.coordinate_scaling", "trajectory.position.offset",
         "trajectory.position.omega", "trajectory.force.offset", "initial.position_error",
         "initial.q.lift", "uncertainty.friction", "analysis.time_samples",
         "analysis.max_world_samples", "plant.unilateral", "controller.bounds.gamma"]
_VALUES = [
    "0", "-1", "1e9", "0.3", "nan", "inf", "true", "false", "[]", "[1.0]", "[true]",
    "[0.0, 0.0]", "[1.0, -0.2, 0.0]", "[0,0,0]", "[0.0, 1.0, 0.0]", "[nan, 0, 0]", "{}",
    '{ direction = [1.0, 0.0, 0.0] }', '{ kind = "direction", direction = [0.0, 1.0, 0.0] }',
    '{ kind = "normal" }', '"../../x"', '"nope"', '"none"', '"inertia"', '"tool"', "abc",
    '[{ kind = "rpy", angle = "yaw" }]', '[{ kind = "joint", joint = "lift" }]',
    '[{ kind = "position", direction = [0.0, true, 0.0] }]', "100000000", "2", "1.5",
    "[-30.0]", "1e7",
]


def _one_random_case(overrides) -> None:
    items = [f"{k}={v}" for k, v in overrides]
    try:
        experiment = build_experiment(Scenario.load("ums2_paper", items))
        experiment.check()
        experiment.controller.step(0.0, experiment.q0, experiment.v0, experiment.f0)
    except VscForceError as err:
        message = str(err)
        assert message and "np.float64" not in message and " a integer" not in message


_CASES = st.lists(st.tuples(st.sampled_from(_KEYS), st.sampled_from(_VALUES)), min_size=1,
                  max_size=3)


@pytest.mark.slow
@settings(max_examples=300, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(_CASES)
def test_300_random_overrides_never_traceback(overrides):
    _one_random_case(overrides)


@settings(max_examples=25, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(_CASES)
def test_random_overrides_short(overrides):
    _one_random_case(overrides)
