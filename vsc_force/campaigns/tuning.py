"""``vsc-force tune``: the search over the bandwidth scale of :mod:`.tuning_space`.

The parameterization, cost and constraints are in :mod:`vsc_force.campaigns.tuning_space`
(and docs/tuning.md); this module runs the search on an executor and writes the files
(:mod:`vsc_force.campaigns.tuning_report`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..control.sampling_checks import sampling_check
from ..exceptions import CampaignError
from ..scenarios.experiment import build_experiment
from ..scenarios.schema import Scenario
from ..scenarios.toml_writer import toml_value
from .executors import Executor, make_executor
from .runner import RunTask, ScenarioSource
from .sampling import World, box_parameters
from .store import CampaignStore
from .tuning_report import write_outputs
from .tuning_space import (
    GRID,
    LAYER_MARGIN,
    MARGIN_STEPS,
    MAX_ROUNDS,
    MAX_SATURATION,
    MAX_VERTICES,
    BatchRunner,
    Evaluation,
    KindResult,
    box_worlds,
    check_kinds,
    check_out_dir,
    cost,
    feasible,
    gain_table,
    min_layer,
    noisy_reading,
    nominal_overrides,
    run_tag,
)


@dataclass
class Tuning:
    """A finished tuning.

    Attributes:
        out: Its folder.
        scenario: The scenario as given.
        results: Per kind.
        document: The ``tuning.json`` document.
    """

    out: Path
    scenario: str
    results: dict[str, KindResult]
    document: dict


def tune(scenario: str | Path, kinds: Sequence[str] = ("vsc",), *, worlds: int = 16,
         seed: int = 0, workers: int | None = None, scheduler=None,
         out: str | Path | None = None, resume: bool = False,
         overrides: Sequence[str] = (), candidates: int = 3, timeout: float | None = 600.0,
         figures: bool = True, progress: bool = True,
         executor: Executor | None = None) -> Tuning:
    """Tune the gains of controller kinds on a scenario (module docstring, docs/tuning.md).

    Args:
        scenario: A built-in scenario name or a scenario file.
        kinds: Kinds to tune (``"all"``: every kind).
        worlds: Seeded Sobol worlds added to the box's vertices.
        seed: Seed of the Sobol sample (and of a vertex subset).
        workers: Local worker processes (default: the machine's cores).
        scheduler: A Dask scheduler address or ``distributed.Client``.
        out: The output folder (default ``tuning/NAME``).
        resume: Continue a tuning in ``out``, skipping its finished runs.
        overrides: ``KEY=VALUE`` overrides of the scenario.
        candidates: Admissible scales run on every world per round.
        timeout: Wall-time limit per run [s] (None: none).
        figures: Write ``tuning.png`` (needs matplotlib).
        progress: Show progress bars on stderr.
        executor: An executor to use instead of making one (it is not closed).

    Returns:
        The tuning; ``out`` holds ``tuned.toml``, ``tuning.json``, ``runs.parquet`` and
        ``tuning.png``.

    Raises:
        ScenarioError: The scenario, an override or the box is invalid.
        CampaignError: A bad argument, or ``out`` holds another tuning.
    """
    kinds = check_kinds(kinds)
    if not isinstance(worlds, int) or isinstance(worlds, bool) or worlds < 0:
        raise CampaignError(f"--worlds must be a whole number >= 0, got {worlds!r}")
    if not isinstance(candidates, int) or candidates < 1:
        raise CampaignError(f"candidates must be a whole number >= 1, got {candidates!r}")
    source = ScenarioSource.of(scenario)
    base = source.load(list(overrides))
    params = box_parameters(base)
    root = Path(out) if out is not None else Path("tuning") / base.name
    check_out_dir(root)
    started = time.perf_counter()
    # Remark 1: the bounds of the box, computed once and pinned for every run.
    computed = build_experiment(base.with_overrides(["controller.bounds={}"]))
    bounds = computed.controller.bounds.as_dict()
    pinned = (*overrides, f"controller.bounds={toml_value(bounds)}")
    nominal = nominal_overrides(base)
    box = box_worlds(base, params, worlds, seed)
    store = CampaignStore(root, params)
    store.open({"scenario": source.spec, "overrides": list(overrides), "seed": int(seed),
                "method": "tune", "samples": worlds, "kinds": list(kinds),
                "parameters": [[p.path, p.lo, p.hi] for p in params]}, resume=resume)
    nan = tuple(math.nan for _ in params)

    def task(kind: str, step: int, table: Mapping, world: World | None) -> RunTask:
        base_ov = (*pinned, f"controller.kind={kind}",
                   f"controller.tuned.{kind}={toml_value(table)}", "controller.gains=tuned")
        if world is None:
            return RunTask(source, base_ov, 0, run_tag(kind, step, True, table), nan, nominal,
                           timeout)
        return RunTask(source, base_ov, world.index, run_tag(kind, step, False, table),
                       world.values, world.overrides, timeout)

    tables: dict[tuple[str, int], dict] = {}
    for kind in kinds:
        for step, c in enumerate(GRID):
            table = gain_table(base, kind, c, bounds)
            if kind == "vsc":
                layer = min_layer(base, (*pinned, *nominal), table)
                table = gain_table(base, kind, c, bounds, layer)
            tables[(kind, step)] = table
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    runner = BatchRunner(executor, store, progress, base.name)
    results = {kind: KindResult(kind) for kind in kinds}
    try:
        grid_tasks = [task(k, s, tables[(k, s)], None) for (k, s) in tables]
        rows = runner.run(grid_tasks, "nominal-world grid")
        for (kind, step), table in tables.items():
            row = rows.get((run_tag(kind, step, True, table), 0))
            results[kind].nominal.append(Evaluation(kind, step, GRID[step], table,
                                                    (row,) if row else ()))
        admissible: dict[str, list[int]] = {}
        for kind, res in results.items():
            ok = [e.feasible for e in res.nominal]
            steps = [e for e in res.nominal[: len(GRID) - MARGIN_STEPS]
                     if ok[e.step] and ok[e.step + MARGIN_STEPS]]
            admissible[kind] = [e.step for e in sorted(steps, key=lambda e: e.worst_cost)]
        tried: dict[str, list[int]] = {kind: [] for kind in kinds}

        def evaluate(batch: list[tuple[str, int]], what: str) -> None:
            tasks = [task(k, s, tables[(k, s)], w) for k, s in batch for w in box]
            rows = runner.run(tasks, what)
            for kind, step in batch:
                tried[kind].append(step)
                tag = run_tag(kind, step, False, tables[(kind, step)])
                got = tuple(rows[(tag, w.index)] for w in box if (tag, w.index) in rows)
                results[kind].worlds.append(Evaluation(kind, step, GRID[step],
                                                       tables[(kind, step)], got))

        def choose() -> None:  # the admissible scale of lowest worst-world cost so far
            for kind, res in results.items():
                fit = [e for e in res.worlds if e.step in admissible[kind] and e.feasible]
                res.best = min(fit, key=lambda e: e.worst_cost) if fit else None

        # c = 1, the reference, on every world; its worst world ranks the candidates.
        evaluate([(kind, 0) for kind in kinds], f"{len(box)} worlds x c = 1")
        probes = {kind: worst_world(results[kind].worlds[0], box) for kind in kinds}
        probe_tasks = [task(k, s, tables[(k, s)], probes[k]) for k in kinds
                       for s in admissible[k] if s != 0 and probes[k] is not None]
        rows = runner.run(probe_tasks, "candidates on c = 1's worst world")
        for kind in kinds:
            res, world = results[kind], probes[kind]
            if world is None:
                continue
            res.probe = world.index
            for s in admissible[kind]:
                row = rows.get((run_tag(kind, s, False, tables[(kind, s)]), world.index))
                if row is not None:
                    res.probe_costs[s] = cost(row) if feasible(row) else math.inf
            # stable: the nominal-world order breaks ties; unranked scales go last
            admissible[kind].sort(key=lambda s: res.probe_costs.get(s, math.inf))
        choose()
        for _ in range(MAX_ROUNDS):
            batch = []
            for kind, res in results.items():
                if res.best is not None and res.best.step != 0:
                    continue  # an admissible scale above 1 met every world
                fresh = [s for s in admissible[kind] if s not in tried[kind]][:candidates]
                batch += [(kind, s) for s in fresh]
            if not batch:
                break
            evaluate(batch, f"{len(box)} worlds x {len(batch)} gain sets")
            choose()
    finally:
        if own:
            executor.close()
        store.compact()
    for kind, res in results.items():
        if kind == "vsc" and res.best is not None:
            res.certificates = vsc_certificates(base, pinned, res.best.table)
    document = write_outputs(root, source, base, results, bounds, box, params, pinned,
                             nominal, seed=seed, worlds=worlds, figures=figures,
                             elapsed=time.perf_counter() - started, executor=executor)
    return Tuning(out=root, scenario=source.spec, results=results, document=document)


def worst_world(reference: Evaluation, box: Sequence[World]) -> World | None:
    """The world of the reference's largest cost (a failed run counts as infinite)."""
    costs = {r["index"]: cost(r) if feasible(r) else math.inf for r in reference.rows}
    if not costs:
        return None
    index = max(costs, key=lambda i: costs[i])
    return next((w for w in box if w.index == index), None)


def vsc_certificates(base: Scenario, pinned: Sequence[str], table: Mapping) -> dict:
    """``vsc-force check``'s verdicts at a VSC table.

    γ < 1 (Eq. 20), the reaching time (Eq. 26), Theorem 2 and the sampling limits
    (Remarks 6, 8), with the pinned bounds of the box.
    """
    trial = base.with_overrides([*pinned, f"controller.tuned.vsc={toml_value(table)}",
                                 "controller.gains=tuned", "controller.kind=vsc"])
    experiment = build_experiment(trial)
    report = experiment.check()
    contact = report.contact.as_dict()
    check = sampling_check(experiment)
    return {"gamma": float(experiment.controller.bounds.gamma),
            "gamma_ok": bool(report.gamma_ok),
            "reaching_time_bound": report.reaching.t_r,
            "theorem2_holds": bool(contact["holds"]),
            "sampling": None if check is None else {
                "rho_motion": check.rho_motion, "rho_force": check.rho_force,
                "rho_force_critical": check.rho_force_critical,
                "min_boundary_layer": check.min_boundary_layer}}


__all__ = [
    "GRID",
    "LAYER_MARGIN",
    "MARGIN_STEPS",
    "MAX_SATURATION",
    "MAX_VERTICES",
    "Evaluation",
    "KindResult",
    "Tuning",
    "box_worlds",
    "check_kinds",
    "cost",
    "feasible",
    "gain_table",
    "noisy_reading",
    "nominal_overrides",
    "tune",
    "vsc_certificates",
    "worst_world",
]
