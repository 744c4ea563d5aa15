"""The adversarial search for the worst world of the box (``--search``).

scipy's differential evolution maximizes the badness (:func:`~.summary.badness`, capped at
:data:`CAP` for runs that do not finish) over the box, its first population the worst
sampled worlds, each generation evaluated as one batch of runs on the campaign's executor.
Every evaluation is a stored run (tag ``search``); a world already run is not run again.
Because the first population holds the worst sample and the result is the worst world
evaluated, the world found is at least as bad as every sample.
"""

from __future__ import annotations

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


@dataclass(frozen=True)
class SearchResult:
    """What the search found.

    Attributes:
        worst: The worst run evaluated (a row).
        evaluations: Runs the search made (worlds not run before).
        generations: Differential-evolution generations after the first population.
        start_badness: Badness of the worst sample the search started from [-].
    """

    worst: dict
    evaluations: int
    generations: int
    start_badness: float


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
        budget: Runs the search may make (default 4 generations of the population).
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
    init = [np.array(r["values"], dtype=float)[active] for r in ranked[:pop]]
    if len(init) < pop:  # few samples: complete the population with Sobol' points
        extra = unit_samples("sobol", len(active), pop, seed + 1)
        lo = np.array([params[i].lo for i in active])
        hi = np.array([params[i].hi for i in active])
        init += [lo + u * (hi - lo) for u in extra[: pop - len(init)]]
    budget = 4 * pop if budget is None else int(budget)
    generations = max(1, budget // pop)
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
            b = badness(known[w], acceptance) if w in known else 0.0  # lost: unknown
            out.append(-min(b, CAP))
        return np.array(out)

    differential_evolution(objective, [(params[i].lo, params[i].hi) for i in active],
                           init=np.array(init), maxiter=generations, tol=0.0, atol=0.0,
                           polish=False, vectorized=True, updating="deferred",
                           rng=np.random.default_rng(seed))
    candidates = [*samples, *(r for r in known.values() if r["tag"] == "search")]
    worst = max(candidates, key=lambda r: (min(badness(r, acceptance), CAP),
                                           r["tag"] == "sample", -r["index"]))
    return SearchResult(worst=worst, evaluations=counter["new"], generations=generations,
                        start_badness=badness(ranked[0], acceptance) if ranked else math.nan)
