"""The frontier's scaled boxes, its interval and rule (no simulation), and one tiny
closed-loop frontier (slow)."""

from __future__ import annotations

import json

import pytest
from scipy.stats import binomtest

from vsc_force.campaigns.executors import InProcess
from vsc_force.campaigns.frontier import (
    MAX_TILT,
    box_override,
    frontier,
    frontier_scale,
    nominal_value,
    scaled_box,
)
from vsc_force.campaigns.summary import clopper_pearson
from vsc_force.exceptions import CampaignError
from vsc_force.scenarios.schema import Scenario


def _tiny(extra: str = "") -> Scenario:
    box = ('uncertainty={"link_masses.arm" = [6.0, 10.0], friction = [0.0, 0.2], '
           '"surfaces.0.normal.1" = [-0.1, 0.3]' + extra + "}")
    return Scenario.load("ums2_paper", [box])


def test_scaled_box_grows_each_end_about_the_nominal_point():
    base = _tiny()
    one = {p.path: p for p in scaled_box(base, 1.0)}
    assert (one["link_masses.arm"].lo, one["link_masses.arm"].hi) == (6.0, 10.0)
    box = {p.path: p for p in scaled_box(base, 2.5)}
    m = box["link_masses.arm"]  # nominal: the controller's 8 kg, half-widths 2 kg
    assert m.nominal == 8.0 and (m.lo, m.hi) == pytest.approx((8 - 5.0, 8 + 5.0))
    f = box["friction"]  # nominal 0 (the controller assumes none): [0, 0.2 s]
    assert f.nominal == 0.0 and (f.lo, f.hi) == pytest.approx((0.0, 0.5))
    n = box["surfaces.0.normal.1"]  # the estimate's normal has 0 there
    assert n.nominal == 0.0 and (n.lo, n.hi) == pytest.approx((-0.25, 0.75))


def test_scaled_box_is_clipped_where_a_quantity_must_stay_physical():
    box = {p.path: p for p in scaled_box(_tiny(), 10.0)}
    assert box["link_masses.arm"].lo == pytest.approx(0.08)  # 1 % of nominal, > 0
    assert box["friction"].lo == 0.0
    tilted = Scenario.load("kinova_plane")
    tilt = next(p for p in scaled_box(tilted, 100.0) if p.path.endswith("tilt"))
    assert (tilt.lo, tilt.hi) == (-MAX_TILT, MAX_TILT)


def test_scaled_box_override_reads_back_and_bad_scales_fail():
    base = _tiny()
    box = scaled_box(base, 3.0)
    again = base.with_overrides([box_override(box)])
    assert again.data["uncertainty"]["link_masses.arm"] == [box[0].lo, box[0].hi]
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(CampaignError, match="not a positive number"):
            scaled_box(base, bad)


def test_nominal_value_falls_back_to_the_midpoint_and_is_clamped():
    data = Scenario.load("ums2_paper").data
    assert nominal_value(data, "link_masses.arm", 6.0, 10.0) == 8.0
    assert nominal_value(data, "link_masses.arm", 9.0, 10.0) == 9.0  # clamped
    assert nominal_value(data, "sensor.noise_std", 0.1, 0.5) == pytest.approx(0.3)


@pytest.mark.parametrize("k, n", [(0, 16), (3, 16), (16, 16), (60, 64), (64, 64), (1, 1)])
def test_interval_is_scipys_exact_binomial_interval(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert clopper_pearson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_frontier_is_the_last_survived_scale_of_the_first_run():
    assert frontier_scale([(1, 0.95), (2, 0.92), (3, 0.5), (4, 0.95)]) == 2
    assert frontier_scale([(1, 0.5), (2, 0.95)]) is None
    assert frontier_scale([(2, 0.91), (1, 0.99)]) == 2
    # 16 passes of 16 cannot show 90 % at 95 % confidence; 64 of 64 can
    assert frontier_scale([(1, clopper_pearson(16, 16)[0])]) is None
    assert frontier_scale([(1, clopper_pearson(64, 64)[0])]) == 1


def test_frontier_without_tuned_gains_is_a_clear_error(tmp_path):
    with pytest.raises(CampaignError, match="no tuned gains"):
        frontier("ums2_paper", ["impedance"], [1.0], samples=2, out=tmp_path / "f",
                 overrides=["controller.tuned={}"], gain_sets=["tuned"])


@pytest.mark.slow
def test_tiny_frontier_end_to_end(tmp_path):
    out = tmp_path / "f"
    result = frontier("ums2_paper", ["vsc", "osc_force"], [1.0, 4.0], samples=2,
                      out=out, overrides=["duration=0.5",
                                          "uncertainty={friction = [0.0, 0.2]}"],
                      gain_sets=["own"], executor=InProcess(), progress=False,
                      all_scales=True)
    doc = json.loads((out / "frontier.json").read_text())
    assert doc == json.loads(json.dumps(result.document))
    assert (out / "frontier.parquet").is_file() and (out / "frontier.png").is_file()
    b1, b4 = (s["bounds"] for s in doc["scales"])
    assert b1 != b4  # the bounds are recomputed for each scaled box
    for entry in doc["table"].values():
        assert [p["runs"] for p in entry["scales"]] == [2, 2]
        assert entry["scales"][0]["worst"]["replay"].startswith("vsc-force run ums2_paper")


def _comparable(doc: dict) -> dict:
    out = {}
    for key, entry in doc["table"].items():
        out[key] = [(p["scale"], p["passed"], p["runs"], p["statuses"], p["interval_95"],
                     p["worst"]["index"], p["worst"]["max_position_error"])
                    for p in entry["scales"]]
    return out


@pytest.mark.slow
def test_frontier_on_a_dask_cluster_gives_the_same_table(tmp_path, dask_cluster):
    args = dict(kinds=["vsc"], scales=[1.0, 2.0], samples=2,
                overrides=["duration=0.3", "uncertainty={friction = [0.0, 0.2]}"],
                gain_sets=["own"], progress=False, figures=False)
    local = frontier("ums2_paper", out=tmp_path / "local", executor=InProcess(), **args)
    remote = frontier("ums2_paper", out=tmp_path / "dask", scheduler=dask_cluster, **args)
    assert "Dask" in remote.document["executor"] or "dask" in remote.document["executor"]
    assert _comparable(local.document) == _comparable(remote.document)


def test_every_run_carries_the_users_overrides():
    import math

    from vsc_force.campaigns.frontier import _scale_level, _scale_tasks
    from vsc_force.campaigns.runner import ScenarioSource, run_task

    over = ["duration=0.05", "acceptance.force_settle_time=0.02"]
    base = Scenario.load("ums2_paper", over)
    level = _scale_level(base, 1.0, over)
    tasks = _scale_tasks(ScenarioSource.of("ums2_paper"), base, level, "vsc", "own", 2, 0,
                         None, over)
    assert len(tasks) == 2 and all(t.base_overrides[:2] == tuple(over) for t in tasks)
    row = run_task(tasks[0])
    assert row["status"] == "ok", row["message"]
    assert math.isfinite(row["rms_true_force_error_settled"])  # the --set reached the run


def test_a_kind_stops_where_its_pass_rate_falls_below_the_level():
    from vsc_force.campaigns.frontier import failed_scale, min_certifying_samples
    from vsc_force.campaigns.summary import Acceptance

    ok = {"status": "ok", "contact_lost": False, "max_position_error": 1e-4,
          "rms_force_error_ratio": 0.01}
    bad = {**ok, "contact_lost": True}
    acc = Acceptance()
    # 16 of 16: the interval's lower end is 79 % (< 90 %), but the kind goes on
    assert not failed_scale([ok] * 16, acc)
    assert not failed_scale([ok] * 9 + [bad], acc)  # 90 %
    assert failed_scale([ok] * 8 + [bad] * 2, acc)
    n = min_certifying_samples()
    assert n == 36 and 0.025 ** (1 / n) >= 0.9 > 0.025 ** (1 / (n - 1))
    assert clopper_pearson(n, n)[0] >= 0.9 > clopper_pearson(n - 1, n - 1)[0]
