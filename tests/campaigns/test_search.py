"""The worst-world search on a synthetic box (no simulation): vertices, then evolution."""

from __future__ import annotations

import itertools

import numpy as np

from vsc_force.campaigns.executors import Executor
from vsc_force.campaigns.runner import RunTask, ScenarioSource
from vsc_force.campaigns.sampling import box_parameters, unit_samples
from vsc_force.campaigns.search import search_worst, vertices
from vsc_force.campaigns.store import CampaignStore
from vsc_force.campaigns.summary import Acceptance, badness
from vsc_force.scenarios.schema import Scenario

ACC = Acceptance()
UMS2 = Scenario.load("ums2_paper")
PARAMS = box_parameters(UMS2)  # slope [-0.3, 0.3], m2 [6, 10], friction, disturbance


def _error(values) -> float:
    """max |e_p| [m] of a synthetic world: worst at the vertex (0.3, 6, 0.2, 10), with a
    peak so narrow that a sampled design rarely lands near it."""
    u = np.array([(x - p.lo) / (p.hi - p.lo) for x, p in zip(values, PARAMS, strict=True)])
    corner = np.array([1.0, 0.0, 1.0, 1.0])
    return 1e-3 * (1.0 + 0.5 * np.prod(1.0 - np.abs(u - corner)) ** 4)


class _Synthetic(Executor):
    name = "synthetic"

    def __init__(self):
        self.runs = 0

    def run(self, tasks):
        for t in tasks:
            self.runs += 1
            yield {"tag": t.tag, "index": t.index, "status": "ok", "values": list(t.values),
                   "overrides": list(t.overrides), "max_position_error": _error(t.values),
                   "rms_force_error_ratio": 0.0, "contact_lost": False}


def _samples(n: int) -> list[dict]:
    lo = np.array([p.lo for p in PARAMS])
    hi = np.array([p.hi for p in PARAMS])
    rows = []
    for i, u in enumerate(unit_samples("sobol", len(PARAMS), n, 0)):
        values = lo + u * (hi - lo)
        rows.append({"tag": "sample", "index": i, "status": "ok", "values": values.tolist(),
                     "overrides": [], "max_position_error": _error(values),
                     "rms_force_error_ratio": 0.0, "contact_lost": False})
    return rows


def test_vertices_nearest_first_and_all_of_a_small_box():
    lo, hi = np.array([0.0, -2.0, 5.0]), np.array([1.0, 2.0, 6.0])
    v = vertices(lo, hi, np.array([0.9, 1.0, 5.4]), 64)
    assert len(v) == 8 and len({tuple(x) for x in v}) == 8
    assert v[0].tolist() == [1.0, 2.0, 5.0]  # the nearest vertex first
    every = {tuple(x) for x in itertools.product(*zip(lo, hi, strict=True))}
    assert {tuple(x) for x in v} == every
    big = vertices(np.zeros(10), np.ones(10), np.full(10, 0.7), 12)
    assert len(big) == 12 and big[0].tolist() == [1.0] * 10
    assert all(np.sum(x == 0.0) <= 1 for x in big[:11])  # then one coordinate flipped


def test_search_finds_the_vertex_the_samples_miss(tmp_path):
    samples = _samples(64)
    worst_sample = max(badness(r, ACC) for r in samples)
    executor = _Synthetic()
    template = RunTask(ScenarioSource.of("ums2_paper"), (), 0, "search", (), ())
    result = search_worst(executor, template, PARAMS, samples, ACC,
                          CampaignStore(tmp_path, PARAMS), UMS2,
                          seed=0, budget=40)
    assert result.vertices == 16 and executor.runs <= 40
    assert result.worst["values"] == [0.3, 6.0, 0.2, 10.0]
    assert badness(result.worst, ACC) == 0.75 > worst_sample
