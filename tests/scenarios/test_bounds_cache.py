"""The bounds of a box are computed once and then read from the disk cache."""

from __future__ import annotations

import numpy as np

from vsc_force import cli
from vsc_force.scenarios import bounds_cache
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario

SETS = ["analysis.time_samples=3"]


def _bounds(monkeypatch, folder, *more):
    monkeypatch.setenv(bounds_cache.ENV, str(folder))
    ex = build_experiment(Scenario.load("ums2_paper", [*SETS, *more]))
    return ex, ex.bounds_report()


def test_second_build_reads_the_cache(monkeypatch, tmp_path):
    ex1, r1 = _bounds(monkeypatch, tmp_path)
    assert not ex1.bounds_cached and ex1.bounds_time > 0.0
    assert len(list(tmp_path.glob("*.pkl"))) == 1
    ex2, r2 = _bounds(monkeypatch, tmp_path)
    assert ex2.bounds_cached and ex2.bounds_time < ex1.bounds_time
    assert r2.bounds.as_dict() == r1.bounds.as_dict() and r2.k_r_min == r1.k_r_min


def test_any_scenario_change_misses(monkeypatch, tmp_path):
    _bounds(monkeypatch, tmp_path)
    ex, _ = _bounds(monkeypatch, tmp_path, "plant.friction=0.1")
    assert not ex.bounds_cached and len(list(tmp_path.glob("*.pkl"))) == 2


def test_a_corrupt_file_is_recomputed(monkeypatch, tmp_path):
    _, r = _bounds(monkeypatch, tmp_path)
    (path,) = tmp_path.glob("*.pkl")
    path.write_bytes(b"not a pickle")
    ex2, r2 = _bounds(monkeypatch, tmp_path)
    assert not ex2.bounds_cached and np.isclose(r2.bounds.gamma, r.bounds.gamma)


def test_off_never_writes(monkeypatch, tmp_path):
    monkeypatch.setenv(bounds_cache.ENV, "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    ex = build_experiment(Scenario.load("ums2_paper", SETS))
    ex.bounds_report()
    assert not ex.bounds_cached and not any(tmp_path.rglob("*.pkl"))


def test_check_then_run_computes_once(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv(bounds_cache.ENV, str(tmp_path / "cache"))
    args = ["--set", "analysis.time_samples=3", "--set", "duration=0.05"]
    assert cli.main(["check", "ums2_paper", *args]) == 0
    assert "bounds computed in" in capsys.readouterr().out
    assert cli.main(["run", "ums2_paper", *args, "--quiet", "--out",
                     str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "(+ bounds 0.0" in out and "from the cache" in out
