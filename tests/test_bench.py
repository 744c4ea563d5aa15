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
