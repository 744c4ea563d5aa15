"""A robustness campaign: sample the uncertainty box, run every world, judge, search.

The controller is designed once, from the box: when the scenario does not configure
``controller.bounds``, the bounds computed for the scenario as given (Remark 1) are pinned
as an override of every run, so that no run's design sees its own world. A world's replay
command carries that override too.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..scenarios.experiment import build_experiment
from ..scenarios.results import json_safe
from .executors import Executor, make_executor
from .progress import progress_bar
from .runner import RunTask, ScenarioSource
from .sampling import METHODS, Parameter, box_parameters, sample_worlds, toml_value
from .search import SearchResult, search_worst
from .store import CampaignError, CampaignStore
from .summary import Acceptance, describe_run, passes, summarize

DEFAULT_TIMEOUT = 600.0
"""Default wall-time limit of one run [s]."""


@dataclass(frozen=True)
class Campaign:
    """A finished (or resumed) campaign.

    Attributes:
        out: Its folder (``campaign.json``, ``parts/``, ``runs.parquet``, ``summary.json``).
        parameters: The box's parameters.
        rows: The sampled runs, by index.
        summary: The ``summary.json`` document.
        search: What ``--search`` found (None without it).
    """

    out: Path
    parameters: tuple[Parameter, ...]
    rows: list[dict]
    summary: dict
    search: SearchResult | None = None


def _certificate(experiment) -> dict:
    """The a-priori verdicts the campaign is set beside (``vsc-force check``)."""
    report = experiment.check()
    c = report.contact.as_dict()
    return {"theorem2_holds": bool(c["holds"]), "c6": c["c6"], "reason": c["reason"],
            "gamma_ok": bool(report.gamma_ok), "reaching_time_bound": report.reaching.t_r}


def sweep(scenario: str | Path, samples: int, *, workers: int | None = None,
          scheduler=None, seed: int = 0, out: str | Path | None = None,
          overrides: Sequence[str] = (), search: bool = False, resume: bool = False,
          method: str = "sobol", timeout: float | None = DEFAULT_TIMEOUT,
          search_budget: int | None = None, figures: bool = True,
          progress: bool = True, executor: Executor | None = None) -> Campaign:
    """Run a robustness campaign over a scenario's ``[uncertainty]`` box.

    Args:
        scenario: A built-in scenario name or a scenario file.
        samples: Number of sampled worlds N (indices 0 .. N-1).
        workers: Local worker processes (default: the machine's cores).
        scheduler: A Dask scheduler address (``tcp://host:8786``) or ``distributed.Client``.
        seed: Seed of the sampling (and of the search).
        out: The campaign folder (default ``campaigns/NAME``).
        overrides: ``KEY=VALUE`` overrides of the scenario (e.g. ``duration=1.0``).
        search: Also search the box for the worst world (differential evolution).
        resume: Continue the campaign in ``out``, skipping its finished runs.
        method: ``"sobol"`` or ``"lhs"``.
        timeout: Wall-time limit per run [s] (None: none).
        search_budget: Runs the search may make.
        figures: Write the PNG figures (needs matplotlib, the extra ``plot``).
        progress: Show a progress bar on stderr.
        executor: An executor to use instead of making one (it is not closed).

    Returns:
        The campaign, its table and its summary.

    Raises:
        ScenarioError: The scenario, an override or the box is invalid.
        CampaignError: The folder holds another campaign, or the executor failed.
    """
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise CampaignError(f"--samples must be a whole number >= 1, got {samples!r}")
    if method not in METHODS:
        raise CampaignError(f"--method {method!r} is unknown; valid methods are "
                            f"{list(METHODS)}")
    if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0):
        raise CampaignError(f"--timeout must be a positive number of seconds, got {timeout!r}")
    source = ScenarioSource.of(scenario)
    base = source.load(list(overrides))
    params = box_parameters(base)
    acceptance = Acceptance.of(base.data)
    experiment = build_experiment(base)
    base_overrides = list(overrides)
    if not base.data["controller"].get("bounds"):
        pinned = experiment.controller.bounds.as_dict()
        base_overrides.append(f"controller.bounds={toml_value(pinned)}")
    certificate = _certificate(experiment)
    worlds = sample_worlds(base, samples, seed, method, params)
    root = Path(out) if out is not None else Path("campaigns") / base.name
    store = CampaignStore(root, params)
    store.open({"scenario": source.spec, "overrides": list(overrides), "seed": int(seed),
                "method": method, "samples": samples,
                "parameters": [[p.path, p.lo, p.hi] for p in params],
                "base_overrides": base_overrides}, resume=resume)
    done = store.finished("sample") if resume else set()
    template = RunTask(source=source, base_overrides=tuple(base_overrides), index=0,
                       tag="sample", values=(), overrides=(), timeout=timeout)
    tasks = [RunTask(source, template.base_overrides, w.index, "sample", w.values,
                     w.overrides, timeout) for w in worlds if w.index not in done]
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    started = time.perf_counter()
    search_result = None
    try:
        prior = [r for r in store.rows("sample") if r["index"] < samples]
        passed = sum(passes(r, acceptance) for r in prior)
        count = len(prior)
        with progress_bar(len(tasks), f"{base.name} on {executor.name}", progress) as bar:
            for row in executor.run(tasks):
                store.append(row)
                count += 1
                passed += passes(row, acceptance)
                bar.set_postfix_str(f"pass {passed}/{count} = {passed / count:.1%}",
                                    refresh=False)
                bar.update()
        rows = sorted((r for r in store.rows("sample") if r["index"] < samples),
                      key=lambda r: r["index"])
        if search:
            with progress_bar(0, f"{base.name} search", progress) as bar:
                def grow(k: int) -> None:
                    bar.total += k
                    bar.refresh()

                search_result = search_worst(executor, template, params, rows, acceptance,
                                             store, base, seed=seed, budget=search_budget,
                                             on_batch=grow)
                bar.update(search_result.evaluations)
    finally:
        if own:
            executor.close()
        store.compact()
    elapsed = time.perf_counter() - started
    summary = summarize(rows, params, source.spec, base_overrides, acceptance)
    summary.update({
        "scenario": source.spec, "seed": seed, "method": method, "samples": samples,
        "missing": samples - len(rows), "lost_runs": executor.lost,
        "executor": executor.name, "workers": executor.workers,
        "wall_time": elapsed, "runs_this_session": len(tasks),
        "run_wall_time_sum": math.fsum(r["wall_time"] for r in rows),
        "parameters": [{"path": p.path, "key": p.key, "lo": p.lo, "hi": p.hi}
                       for p in params],
        "base_overrides": base_overrides, "certificate": certificate,
    })
    if search_result is not None:
        summary["search"] = {
            "worst": describe_run(search_result.worst, params, source.spec, base_overrides,
                                  acceptance),
            "evaluations": search_result.evaluations,
            "generations": search_result.generations,
            "vertices": search_result.vertices,
            "start_badness": search_result.start_badness,
            "certificate": certificate,
        }
    if figures:
        from .figures import write_figures

        summary["figures"] = write_figures(root, rows, params, acceptance)
    (root / "summary.json").write_text(json.dumps(json_safe(summary), indent=2) + "\n")
    return Campaign(out=root, parameters=params, rows=rows, summary=summary,
                    search=search_result)
