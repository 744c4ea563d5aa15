"""The tuner's parameterization, cost and constraints, the tuned-gain tables and the
TOML writer; one short closed-loop tuning (slow) and the stored gains (slow)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from vsc_force.campaigns.executors import InProcess
from vsc_force.campaigns.sampling import World
from vsc_force.campaigns.tuning import (
    GRID,
    LAYER_MARGIN,
    MAX_VERTICES,
    box_worlds,
    check_kinds,
    cost,
    feasible,
    gain_table,
    nominal_overrides,
    tune,
    worst_world,
)
from vsc_force.campaigns.tuning_report import tuned_document
from vsc_force.campaigns.tuning_space import Evaluation
from vsc_force.exceptions import CampaignError, ScenarioError, VscForceError
from vsc_force.scenarios.schema import Scenario, tomllib
from vsc_force.scenarios.toml_writer import dumps, replace_tables

ROOT = Path(__file__).resolve().parents[2]


def _row(**kw):
    row = {"status": "ok", "contact_lost": False, "torque_saturation": 0.0,
           "max_position_error": 1e-4, "rms_true_force_error": 0.3,
           "mean_desired_force": 30.0, "max_position_error_whole_run": 2e-4}
    row.update(kw)
    return row


def test_cost_is_position_in_mm_plus_force_in_percent_of_fd():
    assert cost(_row()) == pytest.approx(0.1 + 0.3 / 0.3)
    # never reached: the whole run's error counts
    assert cost(_row(max_position_error=math.nan)) == pytest.approx(0.2 + 1.0)
    assert cost(_row(rms_true_force_error=None)) == math.inf


def test_the_ranking_world_is_the_references_worst_and_a_failure_is_worst():
    box = [World(i, (float(i),), ()) for i in range(4)]
    rows = tuple(_row(index=i, max_position_error=e) for i, e in
                 enumerate((1e-4, 5e-4, 2e-4, 3e-4)))
    assert worst_world(Evaluation("vsc", 0, 1.0, {}, rows), box).index == 1
    rows = (*rows[:2], _row(index=2, contact_lost=True), rows[3])
    assert worst_world(Evaluation("vsc", 0, 1.0, {}, rows), box).index == 2
    assert worst_world(Evaluation("vsc", 0, 1.0, {}, ()), box) is None


@pytest.mark.parametrize("change, ok", [
    ({}, True), ({"status": "diverged"}, False), ({"contact_lost": True}, False),
    ({"torque_saturation": 0.05}, True), ({"torque_saturation": 0.0501}, False),
    ({"torque_saturation": math.nan}, True), ({"status": "timeout"}, False)])
def test_constraints(change, ok):
    assert feasible(_row(**change)) is ok


def test_vsc_parameterization_scales_kp_ks_and_the_layer_with_its_sampling_floor():
    base = Scenario.load("ums2_paper")
    t = gain_table(base, "vsc", 4.0, {"gamma": 0.3}, min_layer=0.001)
    assert t["Kp"] == [80.0] and t["Ks"] == [40.0, 40.0] and t["Kf"] == [0.1]
    assert t["boundary_layer"] == pytest.approx(0.1 / 4)
    assert t["bounds"] == {"gamma": 0.3} and t["scale"] == 4.0
    floor = gain_table(base, "vsc", 4.0, None, min_layer=0.02)
    assert floor["boundary_layer"] == pytest.approx(LAYER_MARGIN * 0.02)
    nominal = gain_table(base, "nominal", 2.0, {"gamma": 0.3})
    assert "bounds" not in nominal and nominal["Kp"] == [40.0]
    assert gain_table(base, "osc_force", 8.0, None) == {"scale": 8.0}
    arm = gain_table(Scenario.load("panda_tilted_plane"), "vsc", 2.0, None)
    assert arm["Kp"] == 40.0 and arm["Ks"] == 20.0 and arm["Kf"] == 0.2  # numbers stay numbers
    assert GRID[0] == 1.0 and GRID[2] == pytest.approx(2.0)


def test_kinds_are_checked():
    assert check_kinds(["all"]) == ("vsc", "nominal", "osc_force", "impedance")
    with pytest.raises(CampaignError, match="valid kinds"):
        check_kinds(["pid"])


def test_nominal_overrides_give_the_nominal_world():
    base = Scenario.load("panda_tilted_plane")
    world = base.with_overrides(list(nominal_overrides(base)))
    expected = base.nominal_world()
    for key in ("surfaces", "link_masses", "link_mass_scale", "payload", "friction",
                "disturbance"):
        assert world.data["plant"][key] == expected.data["plant"][key], key
    assert world.data["plant"].get("sensor") == base.data["plant"].get("sensor")


def test_box_worlds_are_the_vertices_then_sobol():
    from vsc_force.campaigns.sampling import box_parameters

    base = Scenario.load("ums2_paper")
    params = box_parameters(base)
    worlds = box_worlds(base, params, 3, seed=1)
    assert len(worlds) == 2 ** len(params) + 3
    corners = {w.values for w in worlds[:16]}
    assert len(corners) == 16
    for w in worlds[:16]:
        assert all(v in (p.lo, p.hi) for v, p in zip(w.values, params, strict=True))
    assert [w.index for w in worlds] == list(range(19))
    big = Scenario.load("ur5_sphere")  # 6 parameters: 64 vertices, a seeded subset
    assert len(box_worlds(big, box_parameters(big), 0, seed=0)) == MAX_VERTICES


def test_tuned_gain_set_selects_the_kinds_table():
    base = ["controller.tuned.vsc={Kp = [40.0], Ks = [20.0, 20.0], boundary_layer = 0.05}",
            "controller.tuned.osc_force={scale = 8.0}"]
    sc = Scenario.load("ums2_paper", [*base, "controller.gains=tuned"])
    c = sc.data["controller"]
    assert c["Kp"] == [40.0] and c["Ks"] == [20.0, 20.0] and c["boundary_layer"] == 0.05
    own = Scenario.load("ums2_paper", base)
    assert own.data["controller"]["Kp"] == [20.0]
    osc = Scenario.load("ums2_paper", [*base, "controller.gains=tuned",
                                       "controller.kind=osc_force"])
    assert osc.data["controller"]["osc"] == {"scale": 8.0}


@pytest.mark.parametrize("overrides, match", [
    (["controller.gains=best"], r"valid values are \['own', 'tuned'\]"),
    (["controller.gains=tuned", "controller.kind=impedance"],
     r"no \[controller.tuned.impedance\] table"),
    (["controller.tuned.vsc={Kq = 1.0}"], r"unknown key\(s\) \['Kq'\]"),
])
def test_gain_set_errors_name_the_value(overrides, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario.load("kinova_plane", overrides)


def test_dumps_reads_back_the_scenario():
    sc = Scenario.load("panda_realistic")
    text = dumps(sc.data, header="a header\nover two lines")
    assert text.startswith("# a header\n# over two lines\n")
    assert tomllib.loads(text) == sc.data
    again = Scenario.from_dict(tomllib.loads(text))
    assert again.data == sc.data


def test_replace_tables_keeps_the_rest_and_replaces_old_tables():
    text = (ROOT / "vsc_force/scenarios/ums2_paper.toml").read_text()
    once = replace_tables(text, {"controller.tuned.vsc": {"Kp": [1.0]}}, "tuned here")
    twice = replace_tables(once, {"controller.tuned.vsc": {"Kp": [2.0]}}, "tuned here")
    data = tomllib.loads(twice)
    assert data["controller"]["tuned"]["vsc"] == {"Kp": [2.0]}
    assert twice.count("[controller.tuned.vsc]") == 1 and twice.count("# tuned here") == 1
    orig = tomllib.loads(text)
    data["controller"].pop("tuned")
    orig["controller"].pop("tuned", None)
    assert data == orig


def test_tuned_document_runs_the_tuned_kind_with_an_absolute_model(tmp_path):
    import shutil

    own = tmp_path / "mine"
    own.mkdir()
    shutil.copy(ROOT / "robots/ums2.urdf", own / "ums2.urdf")
    text = (ROOT / "vsc_force/scenarios/ums2_paper.toml").read_text()
    (own / "s.toml").write_text(text.replace('model = "ums2"', 'model = "ums2.urdf"'))
    base = Scenario.load(own / "s.toml")
    doc = tuned_document(base, {"osc_force": {"scale": 4.0}})
    assert doc["controller"]["kind"] == "osc_force" and doc["controller"]["gains"] == "tuned"
    path = tmp_path / "t.toml"
    path.write_text(dumps(doc))
    again = Scenario.load(path)
    assert again.data["controller"]["osc"] == {"scale": 4.0}
    assert Path(again.data["robot"]["model"]).is_absolute()


def test_bad_arguments_fail_before_any_run(tmp_path):
    with pytest.raises(CampaignError, match="--worlds"):
        tune("ums2_paper", worlds=-1, out=tmp_path / "t")
    with pytest.raises(VscForceError, match="unknown scenario"):
        tune("no_such_scenario", out=tmp_path / "t")
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(CampaignError, match="not a folder"):
        tune("ums2_paper", out=blocker)


TINY = ["duration=0.5", "uncertainty={friction = [0.0, 0.2]}"]


@pytest.mark.slow
def test_tuner_end_to_end_writes_a_runnable_tuned_toml_and_resumes(tmp_path):
    import vsc_force as vf

    out = tmp_path / "tune"
    result = tune("ums2_paper", ["vsc", "osc_force"], worlds=1, overrides=TINY, out=out,
                  executor=InProcess(), progress=False, candidates=1)
    doc = json.loads((out / "tuning.json").read_text())
    assert (out / "tuning.png").stat().st_size > 10_000
    assert set(doc["kinds"]) == {"vsc", "osc_force"} and len(doc["worlds"]) == 3
    for kind, k in doc["kinds"].items():
        assert len(k["grid"]) == len(GRID)
        assert k["tuned"] is not None, kind
        t = k["tuned"]
        # the margin: the nominal world at twice the tuned scale met the constraints
        assert t["margin"]["nominal_world_feasible"] and t["margin"]["gain_margin_db"] == \
            pytest.approx(20 * math.log10(2))
        ref = k["reference"]
        assert t["worst_cost"] <= ref["worst_cost"] + 1e-12
    cert = doc["kinds"]["vsc"]["certificates"]
    assert cert["gamma_ok"] and cert["reaching_time_bound"] is not None
    sc = Scenario.load(out / "tuned.toml")
    assert sc.data["controller"]["gains"] == "tuned"
    run = vf.simulate(vf.build_experiment(sc), analyse=False).summary()
    assert not run["contact_lost"]
    assert run["max_abs_position_error"] < 1e-3
    # resume: nothing is run again, the same gains come out
    again = tune("ums2_paper", ["vsc", "osc_force"], worlds=1, overrides=TINY, out=out,
                 executor=InProcess(), progress=False, resume=True, candidates=1)
    for kind in ("vsc", "osc_force"):
        assert again.results[kind].best.table == result.results[kind].best.table


@pytest.mark.slow
def test_stored_tuned_vsc_gains_of_ums2_paper_are_what_the_tuner_finds(tmp_path):
    sys.path.insert(0, str(ROOT / "docs/figures/tuning"))
    from tune_builtins import SETTINGS

    stored = Scenario.load("ums2_paper").data["controller"]["tuned"]["vsc"]
    result = tune("ums2_paper", ["vsc"], out=tmp_path / "t", workers=2, progress=False,
                  **SETTINGS)
    found = result.results["vsc"].best.table
    assert found["scale"] == stored["scale"]
    for key in ("Kp", "Ks", "Kf", "eps1", "boundary_layer"):
        assert found[key] == pytest.approx(stored[key], rel=1e-12), key
    for key, value in stored["bounds"].items():
        assert found["bounds"][key] == pytest.approx(value, rel=1e-9), key
