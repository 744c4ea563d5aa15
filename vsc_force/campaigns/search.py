"""The adversarial search for the worst world of the box (``--search``).

Two phases, each batch of runs on the campaign's executor. First the box's vertices,
nearest the worst sample first (a robust design's worst case often sits at a vertex: on
``ums2_paper`` the corner of steepest slope, lightest arm, most friction and largest
disturbance is worse than all 1024 Sobol' samples). Then scipy's differential evolution
maximizes the badness (:func:`~.summary.badness`, capped at :data:`CAP` for runs that do
not finish), its first population the worst of the samples and vertices. Every evaluation
is a stored run (tag ``search``); a world already run is not run again. Because the first
population holds the worst sample and the result is the worst world evaluated, the world
found is at least as bad as every sample.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import differential_evolution

from .executors import Executor
from .runner import RunTask
from .sampling import Parameter, unit_samples, world_overrides
from .store import CampaignStore
from .summary import Acceptance, badness

CAP = 1e3
"""Badness given to a run that diverged, timed out, failed or never reached [-]."""

MAX_VERTICES = 64
"""The vertex phase runs at most this many vertices (all of them up to 6 parameters)."""


@dataclass(frozen=True)
class SearchResult:
    """What the search found.

    Attributes:
        worst: The worst run evaluated (a row).
        evaluations: Runs the search made (worlds not run before).
        generations: Differential-evolution generations after the first population.
        start_badness: Badness of the worst sample the search started from [-].
        vertices: Box vertices run first.
    """

    worst: dict
    evaluations: int
    generations: int
    start_badness: float
    vertices: int = 0


def search_worst(executor: Executor, template: RunTask, params: Sequence[Parameter],
                 samples: Sequence[dict], acceptance: Acceptance, store: CampaignStore,
                 scenario, seed: int = 0, budget: int | None = None,
                 on_batch: Callable[[int], None] | None = None) -> SearchResult:
    """Differential evolution over the box, started from the worst samples.

    Args:
        executor: Where the runs execute.
        template: A task carrying the scenario, the campaign's overrides and timeout.
        params: The box.
        samples: The sampled rows (the first population is their worst).
        acceptance: The thresholds defining the badness.
        store: Where each evaluation is written.
        scenario: The campaign's scenario (for the worlds' overrides).
        seed: Seed of the evolution.
        budget: Runs the search may make (default: the vertices, up to
            :data:`MAX_VERTICES`, then 4 generations of the population); the vertex
            phase takes at most half of a given budget.
        on_batch: Called with the number of runs of each batch before it runs.
    """
    active = [i for i, p in enumerate(params) if p.hi > p.lo]
    if not active:
        raise ValueError("the box has no interval of positive width to search")
    known: dict[tuple[float, ...], dict] = {}
    for row in (*samples, *store.rows("search")):
        known.setdefault(tuple(float(x) for x in row["values"]), row)
    ranked = sorted((r for r in samples), key=lambda r: -badness(r, acceptance))
    pop = max(5, 2 * len(active))
    lo = np.array([params[i].lo for i in active])
    hi = np.array([params[i].hi for i in active])
    start = (np.array(ranked[0]["values"], dtype=float)[active] if ranked
             else (lo + hi) / 2)
    corners = vertices(lo, hi, start, MAX_VERTICES)
    if budget is None:
        budget = len(corners) + 4 * pop
    budget = int(budget)
    corners = corners[: max(0, min(len(corners), budget // 2))]
    generations = max(1, (budget - len(corners)) // pop)
    counter = {"next": len(store.finished("search")), "new": 0}
    base_values = [p.lo for p in params]

    def world(x: np.ndarray) -> tuple[float, ...]:
        values = list(base_values)
        for j, i in enumerate(active):
            values[i] = float(np.clip(x[j], params[i].lo, params[i].hi))
        return tuple(values)

    def objective(X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X.T if X.ndim == 2 else X[None, :])
        worlds = [world(x) for x in X]
        todo, seen = [], set()
        for w in worlds:
            if w not in known and w not in seen:
                seen.add(w)
                todo.append(replace(template, tag="search", index=counter["next"] + len(todo),
                                    values=w, overrides=world_overrides(scenario, params, w)))
        todo = todo[: max(0, budget - counter["new"])]  # the budget is a hard limit
        if todo:
            if on_batch is not None:
                on_batch(len(todo))
            for row in executor.run(todo):
                store.append(row)
                known[tuple(float(x) for x in row["values"])] = row
            counter["next"] += len(todo)
            counter["new"] += len(todo)
        out = []
        for w in worlds:
            b = badness(known[w], acceptance) if w in known else 0.0  # lost or over budget
            out.append(-min(b, CAP))
        return np.array(out)

    if len(corners):
        objective(corners.T)  # the vertex phase: one batch
    pool = [*samples, *(known[world(x)] for x in corners if world(x) in known)]
    ranked_all = sorted(pool, key=lambda r: -min(badness(r, acceptance), CAP))
    init = [np.array(r["values"], dtype=float)[active] for r in ranked_all[:pop]]
    if len(init) < pop:  # few samples: complete the population with Sobol' points
        extra = unit_samples("sobol", len(active), pop, seed + 1)
        init += [lo + u * (hi - lo) for u in extra[: pop - len(init)]]
    differential_evolution(objective, [(params[i].lo, params[i].hi) for i in active],
                           init=np.array(init), maxiter=generations, tol=0.0, atol=0.0,
                           polish=False, vectorized=True, updating="deferred",
                           rng=np.random.default_rng(seed))
    candidates = [*samples, *(r for r in known.values() if r["tag"] == "search")]
    worst = max(candidates, key=lambda r: (min(badness(r, acceptance), CAP),
                                           r["tag"] == "sample", -r["index"]))
    return SearchResult(worst=worst, evaluations=counter["new"], generations=generations,
                        start_badness=badness(ranked[0], acceptance) if ranked else math.nan,
                        vertices=len(corners))


def vertices(lo: np.ndarray, hi: np.ndarray, start: np.ndarray, limit: int) -> np.ndarray:
    """Vertices of the box [lo, hi], nearest ``start`` first, at most ``limit`` (k x d).

    Distances are measured in the unit cube; with more than log2(limit) parameters only
    the vertices nearest ``start`` (it snapped to its nearest vertex, then one, two, ...
    coordinates flipped) are listed.
    """
    d = len(lo)
    u = (np.asarray(start, dtype=float) - lo) / np.where(hi > lo, hi - lo, 1.0)
    near = u >= 0.5  # the nearest vertex: each coordinate snapped to its nearer end
    cost = np.abs(u - near)  # how far start sits from that end, per coordinate
    order = np.argsort(-cost)  # flip the coordinates start is least committed to first
    out = [near.copy()]
    for k in range(1, d + 1):
        if len(out) >= limit:
            break
        for flips in itertools.combinations(order, k):
            if len(out) >= limit:
                break
            v = near.copy()
            v[list(flips)] = ~v[list(flips)]
            out.append(v)
    bits = np.array(out, dtype=float)
    dist = np.abs(bits - u).sum(axis=1)
    bits = bits[np.argsort(dist, kind="stable")]
    return lo + bits * (hi - lo)
