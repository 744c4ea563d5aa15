"""``vsc-force bench`` on a scenario file of one's own, and with no arguments."""

from __future__ import annotations

import functools

import pytest

from vsc_force import bench, cli
from vsc_force.scenarios.schema import builtin_dir

SHORT = {"block": 0.002, "rtf_repeats": 0}


def test_bench_accepts_a_scenario_file(tmp_path, capsys):
    mine = tmp_path / "mine.toml"
    text = (builtin_dir() / "ums2_paper.toml").read_text(encoding="utf-8")
    mine.write_text(text.replace('name = "ums2_paper"', 'name = "mine"', 1), encoding="utf-8")
    result = bench.run_bench(robots=[str(mine)], repeats=1, **SHORT)
    (row,) = result.rows
    assert row["robot"] == str(mine) and row["scenario"] == "mine"
    assert row["step_us"] > 0.0
    assert str(mine) in capsys.readouterr().out


def test_bench_refuses_an_unknown_robot_in_one_line(capsys):
    assert cli.main(["bench", "--robots", "nonesuch"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "a scenario file (.toml)" in err


@pytest.mark.slow
def test_bench_with_no_arguments_exits_0(monkeypatch, capsys):
    monkeypatch.setattr(bench, "run_bench", functools.partial(bench.run_bench, **SHORT))
    assert cli.main(["bench", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in bench.DEFAULT_ROBOTS)
