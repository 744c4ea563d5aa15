"""vsc-force bench's loop_ratio: paired with its own round's step and plant timings."""

from __future__ import annotations

import pytest

from vsc_force.bench import _loop


def test_loop_ratio_pairs_each_run_with_its_round():
    """A machine twice as slow in round 1 slows the loop and its parts alike: the paired
    ratio stays 1.2, while the ratio of unpaired medians would not."""
    step, plant = [10.0, 20.0, 10.0], [90.0, 180.0, 90.0]
    runs = [(10.0, 120.0, 0), (5.0, 240.0, 1), (10.0, 120.0, 2)]
    out = _loop(runs, step, plant)
    assert out["loop_ratio"] == pytest.approx(1.2)
    assert out["loop_us"] == 120.0
    slow_rounds = [(10.0, 120.0, 0), (5.0, 240.0, 1), (5.0, 240.0, 2)]  # loop runs slowed
    assert _loop(slow_rounds, step, plant)["loop_ratio"] == pytest.approx(2.4)


def test_loop_ratio_is_none_without_the_parts():
    assert _loop([], [1.0], [1.0]) == {"loop_us": None, "loop_ratio": None}
    assert _loop([(1.0, 5.0, 0)], None, None)["loop_ratio"] is None
    assert _loop([(1.0, 5.0, 3)], [1.0], [1.0])["loop_ratio"] is None  # no such round
