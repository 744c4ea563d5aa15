"""The tuning rule of docs/figures/comparison/tune_baselines.py on hand-made cost tables.

A kept scale c needs a gain margin (2 c runs on the nominal world without diverging) and
must not diverge on the scenario's own world; the search asks for the runs that decide it.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "docs" / "figures" / "comparison"))
import tune_baselines as tb

INF = math.inf


def test_the_best_cost_without_margin_is_not_kept():
    """The sampling-limit case (osc_force on an arm): c = 32 is best but 64 diverges."""
    costs = {1.0: 1.3e-3, 4.0: 1.5e-4, 16.0: 2.6e-5, 32.0: 1.2e-5, 64.0: INF}
    assert tb.next_scales(costs) == []          # 16's margin (32) is known and finite
    assert tb.kept_scale(costs) == (16.0, True)
    assert 32.0 not in tb.admissible(costs)


def test_the_search_runs_the_margin_of_each_candidate():
    """Impedance on panda_tilted_plane before the margin: 16 has none (32 diverged), so
    4 is the best candidate and its margin 8 is asked for; then 8 is kept if it is best."""
    costs = {1.0: 1.03, 4.0: 0.361, 16.0: 0.323, 32.0: INF}
    assert tb.next_scales(costs) == [8.0]
    costs[8.0] = 0.30
    assert tb.next_scales(costs) == []
    assert tb.kept_scale(costs) == (8.0, True)


def test_a_scale_that_diverged_on_its_own_world_is_dropped():
    costs = {1.0: 1.03, 2.0: 0.5, 4.0: 0.361, 8.0: 0.30, 16.0: 0.323, 32.0: INF}
    assert tb.kept_scale(costs) == (8.0, True)
    fragile = frozenset({8.0, 4.0})
    assert tb.next_scales(costs, fragile) == []
    assert tb.kept_scale(costs, fragile)[0] == 2.0
    # 2 is inside the range: 1 costs more, the larger c are dropped.
    assert tb.kept_scale(costs, fragile)[1] is True


def test_within_ten_percent_the_scale_nearest_the_rule_is_kept():
    costs = {0.5: 4.25, 1.0: 4.26, 2.0: 4.30, 4.0: 4.0, 8.0: 9.0}
    assert tb.kept_scale(costs)[0] == 1.0


def test_the_range_grows_down_while_the_low_edge_is_best():
    costs = {1.0: 0.5, 2.0: 0.9, 4.0: 2.0, 8.0: INF}
    assert tb.next_scales(costs) == [0.5]
    assert tb.next_scales({1.0: INF, 4.0: INF}) == [0.5]


def test_no_admissible_scale_is_an_error():
    with pytest.raises(ValueError, match="gain margin"):
        tb.kept_scale({1.0: 0.5, 2.0: INF})


def test_a_margin_held_by_the_torque_limits_is_no_margin():
    """ums2_paper's osc_force: 64 finished with 65 % of its samples at a torque limit
    (ω T_s = 1.6 > 1: the linear loop is unstable, saturation bounds it)."""
    costs = {1.0: 5.8e-3, 8.0: 7.2e-4, 16.0: 3.6e-4, 32.0: 1.8e-4, 64.0: 1.6e-2}
    assert tb.kept_scale(costs) == (32.0, True)
    held = frozenset({64.0})
    assert tb.next_scales(costs, held=held) == []
    assert tb.kept_scale(costs, held=held) == (16.0, True)
    runs = {c: (v, {"torque_saturated_fraction": 0.65 if c == 64.0 else 0.0})
            for c, v in costs.items()}
    assert tb.held_scales(runs) == held
