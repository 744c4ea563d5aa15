"""The box, its samples, the worlds' overrides, the store and the verdict (no simulation)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binom

from vsc_force.campaigns.sampling import (
    box_parameters,
    sample_worlds,
    toml_value,
    unit_samples,
)
from vsc_force.campaigns.store import CampaignError, CampaignStore
from vsc_force.campaigns.summary import (
    Acceptance,
    badness,
    clopper_pearson,
    passes,
    replay_command,
)
from vsc_force.exceptions import ScenarioError, VscForceError
from vsc_force.scenarios.schema import Scenario, parse_value
from vsc_force.scenarios.uncertainty import plant_variant


@pytest.fixture(scope="module")
def ums2():
    return Scenario.load("ums2_paper")


def test_box_is_the_uncertainty_section(ums2):
    params = box_parameters(ums2)
    assert [(p.path, p.lo, p.hi) for p in params] == [
        ("surfaces.0.normal.1", -0.3, 0.3), ("link_masses.arm", 6.0, 10.0),
        ("friction", 0.0, 0.2), ("disturbance.amplitude", 0.0, 10.0)]
    assert params[1].key == "plant.link_masses.arm"


def test_a_new_numeric_key_is_sampled_with_no_change():
    sc = Scenario.load("ums2_paper", ["uncertainty.surfaces.0.point.0=[-0.01, 0.01]"])
    params = box_parameters(sc)
    assert params[-1].path == "surfaces.0.point.0"
    world = sample_worlds(sc, 3, seed=1)[2]
    run = sc.with_overrides(list(world.overrides))
    assert run.data["plant"]["surfaces"][0]["point"][0] == world.values[-1]
    assert -0.01 <= world.values[-1] <= 0.01


def test_sobol_world_i_does_not_depend_on_n(ums2):
    a = sample_worlds(ums2, 5, seed=7)
    b = sample_worlds(ums2, 16, seed=7)
    assert [w.values for w in a] == [w.values for w in b[:5]]
    assert sample_worlds(ums2, 5, seed=8)[0].values != a[0].values


def test_samples_fill_the_box_evenly(ums2):
    u = unit_samples("sobol", 4, 256, seed=3)
    assert u.shape == (256, 4) and np.all((u >= 0) & (u < 1))
    # A (0, m, s)-net in base 2: each half of each axis holds exactly half the points.
    assert np.all(np.sum(u < 0.5, axis=0) == 128)
    lhs = unit_samples("lhs", 4, 50, seed=3)
    for j in range(4):  # one point per stratum of width 1/50 on every axis
        assert sorted(np.floor(lhs[:, j] * 50).astype(int)) == list(range(50))
    with pytest.raises(ScenarioError, match="valid methods are"):
        unit_samples("grid", 4, 8, 0)


def test_world_overrides_give_the_bound_computations_plant(ums2):
    params = box_parameters(ums2)
    for world in sample_worlds(ums2, 6, seed=2):
        run = ums2.with_overrides(list(world.overrides))
        expected = plant_variant(ums2.data["plant"], dict(zip(
            [p.path for p in params], world.values, strict=True)))
        assert run.data["plant"] == expected
        assert run.data["plant"]["disturbance"]["amplitude"] == [world.values[3]] * 2
        for p, x in zip(params, world.values, strict=True):
            assert p.lo <= x <= p.hi


def test_empty_box_is_a_clear_error():
    sc = Scenario.load("ums2_paper")
    sc.data["uncertainty"] = {}
    with pytest.raises(ScenarioError, match=r"empty \[uncertainty\]"):
        box_parameters(sc)


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_toml_values_read_back_exactly(x):
    assert parse_value(toml_value(x)) == x
    assert parse_value(toml_value([x, x])) == [x, x]


def test_acceptance_section_defaults_and_checks():
    sc = Scenario.load("ums2_paper")
    assert Acceptance.of(sc.data) == Acceptance(2e-3, 0.05, True)
    sc = Scenario.load("ums2_paper", ["acceptance.max_position_error=0.001",
                                      "acceptance.contact_kept=false"])
    assert Acceptance.of(sc.data) == Acceptance(1e-3, 0.05, False)
    with pytest.raises(ScenarioError, match=r"acceptance\.max_position_error must be positive"):
        Scenario.load("ums2_paper", ["acceptance.max_position_error=-1.0"])
    with pytest.raises(ScenarioError, match=r"unknown key 'acceptance\.max_error'"):
        Scenario.load("ums2_paper", ["acceptance.max_error=1.0"])


def test_clopper_pearson_against_the_binomial_tails():
    assert clopper_pearson(0, 10)[1] == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-12)
    assert clopper_pearson(10, 10)[0] == pytest.approx(0.025 ** (1 / 10), rel=1e-12)
    for k, n in [(3, 10), (50, 100), (997, 1000)]:
        lo, hi = clopper_pearson(k, n)
        # The ends are where the observed count becomes a 2.5 % tail event.
        assert binom.sf(k - 1, n, lo) == pytest.approx(0.025, rel=1e-8)
        assert binom.cdf(k, n, hi) == pytest.approx(0.025, rel=1e-8)
        assert lo < k / n < hi


def test_badness_and_pass():
    acc = Acceptance(2e-3, 0.05, True)
    row = {"status": "ok", "max_position_error": 1e-3, "rms_force_error_ratio": 0.04,
           "contact_lost": False}
    assert badness(row, acc) == pytest.approx(0.8) and passes(row, acc)
    assert not passes({**row, "contact_lost": True}, acc)
    assert passes({**row, "contact_lost": True}, Acceptance(2e-3, 0.05, False))
    assert not passes({**row, "max_position_error": 2.1e-3}, acc)
    assert badness({**row, "status": "diverged"}, acc) == math.inf
    assert badness({**row, "max_position_error": math.nan}, acc) == math.inf  # never reached


def test_replay_command_quotes_lists():
    cmd = replay_command("ums2_paper", ["plant.disturbance.amplitude=[1.0, 1.0]"])
    assert cmd == "vsc-force run ums2_paper --set 'plant.disturbance.amplitude=[1.0, 1.0]'"


def test_store_parts_resume_and_table(tmp_path, ums2):
    params = box_parameters(ums2)
    store = CampaignStore(tmp_path / "c", params)
    manifest = {"scenario": "ums2_paper", "overrides": [], "seed": 0, "method": "sobol",
                "samples": 4, "parameters": [[p.path, p.lo, p.hi] for p in params]}
    store.open(manifest, resume=False)
    row = {"tag": "sample", "index": 3, "status": "ok", "message": "", "values": [0.0, 8.0,
           0.1, 5.0], "overrides": [], "max_position_error": 1e-3, "wall_time": 0.5}
    store.append(row)
    assert store.finished() == {3}
    assert json.loads((tmp_path / "c/parts/sample-0000003.json").read_text()) == row
    assert not list((tmp_path / "c/parts").glob("*.tmp"))
    with pytest.raises(CampaignError, match="pass --resume"):
        CampaignStore(tmp_path / "c", params).open(manifest, resume=False)
    with pytest.raises(CampaignError, match="another seed"):
        CampaignStore(tmp_path / "c", params).open({**manifest, "seed": 1}, resume=True)
    CampaignStore(tmp_path / "c", params).open({**manifest, "samples": 8}, resume=True)
    import pyarrow.parquet as pq

    table = pq.read_table(store.compact()).to_pylist()
    assert table[0]["index"] == 3 and table[0]["link_masses.arm"] == 8.0
    assert math.isnan(table[0]["min_force"])
    assert issubclass(CampaignError, VscForceError)


def test_sweep_is_a_top_level_name_and_bad_arguments_are_one_line(capsys):
    import vsc_force as vf
    from vsc_force.campaigns import sweep
    from vsc_force.cli import main

    assert vf.sweep is sweep and "sweep" in vf.__all__
    assert main(["sweep", "ums2_paper", "--samples", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "vsc-force: error: --samples must be a whole number >= 1, got 0"
    assert main(["sweep", "ums2_paper", "--samples", "2", "--set", "plant.frction=0.1"]) == 2
    assert "did you mean 'friction'" in capsys.readouterr().err
