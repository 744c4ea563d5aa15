"""vsc-force bench's loop_ratio: paired with its own round's step and plant timings."""

from __future__ import annotations

import statistics

import pytest

from vsc_force.bench.core import _loop


def test_loop_ratio_pairs_each_run_with_its_round():
    """The machine runs at half speed in rounds 0-2, where the three loop runs are made:
    the loop and its parts slow alike, so the paired ratio is the true 1.2, while the
    loop's median over the parts' medians (mostly fast rounds) would read 2.4."""
    step = [20.0, 20.0, 20.0, 10.0, 10.0, 10.0, 10.0]
    plant = [180.0, 180.0, 180.0, 90.0, 90.0, 90.0, 90.0]
    runs = [(5.0, 240.0, 0), (5.0, 240.0, 1), (5.0, 240.0, 2)]
    out = _loop(runs, step, plant)
    assert out["loop_ratio"] == pytest.approx(1.2)
    assert out["loop_us"] == 240.0
    unpaired = out["loop_us"] / (statistics.median(step) + statistics.median(plant))
    assert unpaired == pytest.approx(2.4)
    heavy = [(2.5, 480.0, 0), (2.5, 480.0, 1), (5.0, 240.0, 3)]  # a loop twice as costly
    assert _loop(heavy, step, plant)["loop_ratio"] == pytest.approx(2.4)


def test_loop_ratio_is_none_without_the_parts():
    assert _loop([], [1.0], [1.0]) == {"loop_us": None, "loop_ratio": None}
    assert _loop([(1.0, 5.0, 0)], None, None)["loop_ratio"] is None
    assert _loop([(1.0, 5.0, 3)], [1.0], [1.0])["loop_ratio"] is None  # no such round


def test_table_formats_text_and_markdown_alike():
    from vsc_force.bench.tables import Column, Table

    columns = (Column("robot", "robot", width=7, align="<"),
               Column("ratio", "ratio", ".2f", 12, spread="ratio"),
               Column("ok", "ok"), Column("twice", lambda r: 2 * r["n"], ".0f"))
    row = {"robot": "panda", "ratio": 1.234, "spread": {"ratio": 0.04}, "ok": True, "n": 3}
    text = Table(columns)
    assert text.header().splitlines()[0] == "robot         ratio  ok  twice"
    assert text.row(row) == "panda      1.23 ±4% yes      6"
    assert text.row({"robot": "x", "n": 1}).split() == ["x", "-", "-", "2"]
    md = Table(columns, style="markdown")
    assert md.header().splitlines() == ["| robot | ratio | ok | twice |", "|---|---|---|---|"]
    assert md.row(row) == "| panda | 1.23 ±4% | yes | 6 |"
    assert md.format([row, {**row, "note": "n"}], note_key="note").count("\n") == 4


def test_bench_table_has_the_mujoco_columns():
    from vsc_force.bench import format_table

    row = {"robot": "ums2", "nv": 2, "floor_us": 3.0, "step_us": 3.3, "ratio": 1.1,
           "spread": {}, "mujoco_us": 900.0, "mujoco_ratio": 40.0, "mujoco_raw_ratio": 20.0}
    head, _rule, line = format_table([row]).splitlines()
    assert head.split()[-3:] == ["mujoco_us", "mujoco_ratio", "raw_ratio"]
    assert line.split()[-3:] == ["900", "40.0", "20.0"]


def test_latency_summary():
    import numpy as np

    from vsc_force.bench.latency import summarize

    ns = np.full(10_000, 10_000, dtype=np.int64)
    ns[-5:] = 2_000_000
    s = summarize(ns)
    assert s["p50_us"] == 10.0 and s["p99_us"] == 10.0 and s["max_us"] == 2000.0
    assert s["over_1ms"] == 5 and s["steps"] == 10_000
    assert s["p99_9_over_p50"] == s["p99_9_us"] / 10.0


@pytest.mark.slow
def test_bench_latency_cli_writes_the_histogram(tmp_path):
    import json

    from vsc_force.cli import main

    png, doc = tmp_path / "latency.png", tmp_path / "latency.json"
    assert main(["bench", "--latency", "--robots", "ums2", "--steps", "2000",
                 "--repeats", "1", "--png", str(png), "--json", str(doc)]) == 0
    assert png.stat().st_size > 0
    (result,) = json.loads(doc.read_text())
    assert set(result["modes"]) == {"gc", "gc_frozen", "gc_frozen_cpu"}
    assert result["modes"]["gc_frozen"]["steps"] == 2000
