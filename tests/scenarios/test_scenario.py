"""Scenario files: schema, defaults, overrides and their error messages."""

from __future__ import annotations

import pytest

from vsc_force.exceptions import ScenarioError
from vsc_force.scenarios.schema import Scenario, apply_override, builtin_names, parse_value


def test_builtins_load():
    names = builtin_names()
    assert {"ums2_paper", "ums2_paper_reaching"} <= set(names)
    for name in names:
        sc = Scenario.load(name)
        assert sc.name == name
        assert sc.sample_time > 0 and sc.duration > 0


def test_paper_scenario_values():
    sc = Scenario.load("ums2_paper")
    assert sc.get("plant.surfaces.0.normal") == [1.0, -0.3, 0.0]
    assert sc.get("controller.bounds.delta_M") == 5.49
    assert sc.get("controller.link_masses.arm") == 8.0
    assert sc.get("plant.disturbance.frequency") == 0.5
    assert sc.get("analysis.time_samples") == 41  # a default


def test_overrides():
    sc = Scenario.load("ums2_paper", ["plant.surfaces.0.normal=[1.0,-0.2,0.0]",
                                      "controller.boundary_layer=0.05",
                                      'controller.kind="nominal"', "controller.kind=nominal",
                                      "plant.link_masses.arm=9.5"])
    assert sc.get("plant.surfaces.0.normal") == [1.0, -0.2, 0.0]
    assert sc.get("controller.boundary_layer") == 0.05
    assert sc.get("controller.kind") == "nominal"
    assert sc.get("plant.link_masses.arm") == 9.5
    assert parse_value("[1, 2]") == [1, 2] and parse_value("abc") == "abc"


@pytest.mark.parametrize("override, message", [
    ("controller.boundry_layer=0.1", "did you mean 'boundary_layer'"),
    ("plant.frction=0.1", "valid keys in \\[plant\\]"),
    ("nonsense=1", "at the top level"),
    ("duration=abc", "duration: expected a number"),
    ("plant.surfaces.3.normal=[1,0,0]", "out of range"),
    ("plant.surfaces.x=1", "use an index"),
    ("controller.boundary_layer=0", "boundary_layer must be positive"),
    ("controller.Kp=[-1.0]", "controller.Kp must be positive"),
    ("controller.bounds.gamma=-1", "non-negative"),
    ("substeps=0", "substeps must be between 1 and 1000"),
    ("plant.unilateral=3", "expected a boolean"),
    ("controller.Ks=[1, \"a\"]", "controller.Ks: expected"),
    ("uncertainty.friction=[0.3, 0.1]", "lo <= hi"),
    ("missing-equals", "KEY=VALUE"),
])
def test_override_errors(override, message):
    with pytest.raises(ScenarioError, match=message):
        Scenario.load("ums2_paper", [override])


def test_unknown_scenario_lists_builtins():
    with pytest.raises(ScenarioError, match="ums2_paper"):
        Scenario.load("no_such_scenario")


def test_not_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("this is = = not toml [")
    with pytest.raises(ScenarioError, match="not a valid TOML"):
        Scenario.load(str(path))


def test_missing_required(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\n[robot]\nmodel = "ums2"\n')
    with pytest.raises(ScenarioError, match=r"missing required key 'plant\.surfaces'"):
        Scenario.load(str(path))


def test_apply_override_appends_to_list():
    data = {"plant": {"surfaces": [{"kind": "plane"}]}}
    apply_override(data, "plant.surfaces.1", {"kind": "sphere"})
    assert len(data["plant"]["surfaces"]) == 2
