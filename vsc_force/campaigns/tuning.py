"""One tuner for every controller kind: a bandwidth search on the same worlds of the box.

Each kind's gains are a function of one number, the bandwidth scale c (ω = c ω₀, with ω₀
the scenario's smallest K_p), so that the four kinds are searched the same way
(:func:`gain_table`, docs/tuning.md):

- ``vsc``: K_p = c K_p⁰, K_s = c K_s⁰, K_f = K_f⁰, ε₁ = ε₁⁰ and the boundary layer
  Δ = max(Δ⁰ / c, 2 Δ_min(c)) (with a noisy, spiky or quantized force reading
  Δ = max(Δ⁰, 2 Δ_min(c)): a thinner layer passes the reading's noise into the torque
  through ε, Eq. 25), where Δ_min(c) is the smallest Δ whose per-sample loop gains
  (Remark 6 and 8 with the sample time, the sensor's delay and filter lags:
  :func:`~vsc_force.control.sampling_checks.sampling_check`) are at their stability limit,
  so that Δ keeps a factor 2 (6 dB) from it; the bounds are recomputed for the box
  (Remark 1) and pinned.
- ``nominal``: the same K_p, K_s and K_f with ε = 0.
- ``osc_force`` and ``impedance``: the scale of their default gain rule (docs/comparison.md).

The search (:func:`tune`): c on the grid 2^(k/2), k = 0 .. 16 (1 to 256) on the nominal world;
c is admissible when the constraints hold there at c and at 2 c (a 6 dB gain margin); the
admissible c with the lowest nominal cost (and c = 1, the reference) are run on every
world (the box's vertices and a seeded Sobol sample), in rounds, until an admissible c
above 1 meets the constraints on every world or none is left; the tuned c is the one that
meets them on every world with the lowest worst-world cost. The cost of a world is
max |e_p| / 1 mm + rms(f_true − f_d) / (1 % of mean |f_d|) after reaching; its constraints:
no divergence, contact kept, torque above its limit in at most 5 % of the samples.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control.sampling_checks import sampling_check
from ..exceptions import CampaignError
from ..plant.sensor import sensor_from_spec
from ..scenarios.experiment import build_experiment
from ..scenarios.gains import TUNABLE_KINDS
from ..scenarios.schema import Scenario
from ..scenarios.toml_writer import toml_value
from .executors import Executor, make_executor
from .runner import RunTask, ScenarioSource
from .sampling import Parameter, World, box_parameters, sample_worlds, world_overrides

GRID = tuple(2.0 ** (k / 2.0) for k in range(17))
"""The bandwidth scales c searched: 2^(k/2), k = 0 .. 16 (1 to 256)."""
MARGIN_STEPS = 2
"""Grid steps between c and the scale that must also meet the constraints (2 c: 6 dB)."""
MAX_SATURATION = 0.05
"""Largest admissible fraction of samples with a torque above its limit [-]."""
POSITION_UNIT = 1e-3
"""Position error that costs 1 [m]."""
FORCE_UNIT = 0.01
"""Force error, as a fraction of mean |f_d|, that costs 1 [-]."""
MAX_VERTICES = 16
"""Vertices of the box used at most (a seeded subset of a larger box's)."""
LAYER_MARGIN = 2.0
"""Factor between the VSC's boundary layer and its sampling limit Δ_min."""


@dataclass(frozen=True)
class Evaluation:
    """The runs of one kind at one scale.

    Attributes:
        kind: Controller kind.
        step: Grid index k (c = 2^(k/2)).
        scale: c.
        table: The ``[controller.tuned.KIND]`` table run.
        rows: The runs' rows (the nominal world's, or every world's).
    """

    kind: str
    step: int
    scale: float
    table: dict
    rows: tuple[dict, ...]

    @property
    def feasible(self) -> bool:
        """Every run meets the constraints."""
        return bool(self.rows) and all(feasible(r) for r in self.rows)

    @property
    def worst_cost(self) -> float:
        """The largest cost over the runs (inf if a run fails a constraint)."""
        if not self.feasible:
            return math.inf
        return max(cost(r) for r in self.rows)


@dataclass
class KindResult:
    """What the tuner found for one kind.

    Attributes:
        kind: Controller kind.
        nominal: The nominal world's evaluation at every grid scale.
        worlds: Every world's evaluation at the candidate scales.
        best: The tuned scale's evaluation over every world (None: none met the constraints).
        certificates: For the VSC, ``vsc-force check``'s verdicts at the tuned gains.
    """

    kind: str
    nominal: list[Evaluation] = field(default_factory=list)
    worlds: list[Evaluation] = field(default_factory=list)
    best: Evaluation | None = None
    certificates: dict | None = None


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


def feasible(row: Mapping) -> bool:
    """A run meets the constraints: finished, contact kept, torque saturation ≤ 5 %."""
    if row.get("status") != "ok" or row.get("contact_lost"):
        return False
    sat = row.get("torque_saturation")
    if sat is not None and not (isinstance(sat, float) and math.isnan(sat)) \
            and sat > MAX_SATURATION:
        return False
    return math.isfinite(cost(row))


def cost(row: Mapping) -> float:
    """Max |e_p| / 1 mm + rms(f_true − f_d) / (1 % of mean |f_d|), after reaching [-].

    Where the run never reached the boundary layer the whole run is used for e_p; a run
    without a true-force error costs inf.
    """
    e_p = row.get("max_position_error")
    if e_p is None or not math.isfinite(e_p):
        e_p = row.get("max_position_error_whole_run")
    e_f = row.get("rms_true_force_error")
    mean_fd = row.get("mean_desired_force")
    values = (e_p, e_f, mean_fd)
    if any(v is None or not math.isfinite(v) for v in values) or mean_fd <= 0:
        return math.inf
    return float(e_p / POSITION_UNIT + e_f / (FORCE_UNIT * mean_fd))


def nominal_overrides(base: Scenario) -> tuple[str, ...]:
    """Overrides that make the plant the controller's model: the nominal world.

    The true surfaces, masses and payload are the controller's estimate, without friction
    or disturbance; sensor, contact and torque limits stay the scenario's. The box is
    emptied (the bounds are pinned before).
    """
    ctrl = base.data["controller"]
    out = [f"plant.{key}={toml_value(ctrl[key])}"
           for key in ("surfaces", "link_masses", "link_mass_scale", "payload")]
    if ctrl.get("payload_frame"):
        out.append(f"plant.payload_frame={toml_value(ctrl['payload_frame'])}")
    out += ["plant.friction=0.0", 'plant.disturbance={kind = "none"}', "uncertainty={}"]
    return tuple(out)


def box_worlds(base: Scenario, params: Sequence[Parameter], samples: int,
               seed: int) -> list[World]:
    """The box's worlds: its vertices, then ``samples`` seeded Sobol worlds, in that order.

    At most :data:`MAX_VERTICES` vertices are used (a seeded subset of a larger box's).
    """
    corners = list(itertools.product(*[(p.lo, p.hi) for p in params]))
    if len(corners) > MAX_VERTICES:
        pick = np.random.default_rng(seed).choice(len(corners), MAX_VERTICES, replace=False)
        corners = [corners[i] for i in sorted(pick)]
    worlds = [World(index=i, values=tuple(map(float, c)),
                    overrides=world_overrides(base, params, c)) for i, c in enumerate(corners)]
    if samples:
        for w in sample_worlds(base, samples, seed, "sobol", params):
            worlds.append(World(index=len(corners) + w.index, values=w.values,
                                overrides=w.overrides))
    return worlds


def _as_list(value) -> list[float]:
    return [float(x) for x in (value if isinstance(value, list) else [value])]


def noisy_reading(base: Scenario) -> bool:
    """Whether the scenario's force sensor adds noise, spikes or quantization."""
    spec = sensor_from_spec(base.data["plant"].get("sensor"))
    return spec.noise_std > 0 or spec.spike_rate_hz > 0 or spec.resolution > 0


def gain_table(base: Scenario, kind: str, scale: float, bounds: Mapping | None,
               min_layer: float | None = None) -> dict:
    """The ``[controller.tuned.KIND]`` table of a kind at bandwidth scale c.

    Args:
        base: The scenario (its own gains are c = 1).
        kind: One of :data:`~vsc_force.scenarios.gains.TUNABLE_KINDS`.
        scale: c.
        bounds: The robust bounds pinned into a ``vsc`` table.
        min_layer: The VSC's Δ_min at these gains (None: not limited).
    """
    ctrl = base.data["controller"]
    if kind in ("vsc", "nominal"):
        table = {"scale": float(scale),
                 "Kp": [scale * x for x in _as_list(ctrl["Kp"])],
                 "Ks": [scale * x for x in _as_list(ctrl["Ks"])],
                 "Kf": _as_list(ctrl["Kf"]),
                 "eps1": float(ctrl["eps1"])}
        layer = float(ctrl["boundary_layer"])
        if not noisy_reading(base):  # a noisy reading keeps the scenario's layer
            layer /= scale
        if kind == "vsc":
            if min_layer is not None and math.isfinite(min_layer):
                layer = max(layer, LAYER_MARGIN * min_layer)
            if bounds is not None:
                table["bounds"] = dict(bounds)
        table["boundary_layer"] = layer
        return table
    own = ctrl.get("osc" if kind == "osc_force" else "impedance", {})
    return {**copy.deepcopy(own), "scale": float(scale)}


def _min_layer(base: Scenario, overrides: Sequence[str], table: Mapping) -> float | None:
    """Δ_min of the VSC at a table's K_p, K_s, K_f on the nominal world."""
    trial = base.with_overrides([*overrides, f"controller.tuned.vsc={toml_value(table)}",
                                 "controller.gains=tuned", "controller.kind=vsc"])
    check = sampling_check(build_experiment(trial))
    return None if check is None else float(check.min_boundary_layer)


def _tag(kind: str, step: int, nominal: bool, table: Mapping) -> str:
    """A run's tag: kind, grid step, world set and a digest of the gains.

    With the digest ``--resume`` reuses a run only when its gains are the same.
    """
    digest = hashlib.sha1(toml_value(table).encode()).hexdigest()[:8]
    return f"{kind}_{'n' if nominal else 'w'}{step:02d}_{digest}"


def check_kinds(kinds: Sequence[str]) -> tuple[str, ...]:
    """The kinds asked for (``all``: every tunable kind).

    Raises:
        CampaignError: An unknown kind, named with the valid ones.
    """
    out = []
    for k in kinds:
        if k == "all":
            out.extend(TUNABLE_KINDS)
        elif k in TUNABLE_KINDS:
            out.append(k)
        else:
            raise CampaignError(f"--kind {k!r} is unknown; valid kinds are "
                                f"{[*TUNABLE_KINDS, 'all']}")
    return tuple(dict.fromkeys(out))


class _Runner:
    """Runs batches of tasks on an executor, resuming from and appending to a store."""

    def __init__(self, executor: Executor, store, progress: bool, label: str):
        self.executor, self.store, self.progress, self.label = executor, store, progress, label

    def run(self, tasks: Sequence[RunTask], what: str) -> dict[tuple[str, int], dict]:
        from .campaign import _bar

        done = {}
        todo = []
        for task in tasks:
            if task.index in self.store.finished(task.tag):
                row = next((r for r in self.store.rows(task.tag) if r["index"] == task.index),
                           None)
                if row is not None:
                    done[(task.tag, task.index)] = row
                    continue
            todo.append(task)
        with _bar(len(todo), f"{self.label} {what}", self.progress) as bar:
            for row in self.executor.run(todo):
                self.store.append(row)
                done[(row["tag"], row["index"])] = row
                bar.update()
        return done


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
    from .store import CampaignStore
    from .tuning_report import write_outputs

    kinds = check_kinds(kinds)
    if not isinstance(worlds, int) or isinstance(worlds, bool) or worlds < 0:
        raise CampaignError(f"--worlds must be a whole number >= 0, got {worlds!r}")
    if not isinstance(candidates, int) or candidates < 1:
        raise CampaignError(f"candidates must be a whole number >= 1, got {candidates!r}")
    source = ScenarioSource.of(scenario)
    base = source.load(list(overrides))
    params = box_parameters(base)
    root = Path(out) if out is not None else Path("tuning") / base.name
    _check_out(root)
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
            return RunTask(source, base_ov, 0, _tag(kind, step, True, table), nan, nominal,
                           timeout)
        return RunTask(source, base_ov, world.index, _tag(kind, step, False, table),
                       world.values, world.overrides, timeout)

    tables: dict[tuple[str, int], dict] = {}
    for kind in kinds:
        for step, c in enumerate(GRID):
            table = gain_table(base, kind, c, bounds)
            if kind == "vsc":
                layer = _min_layer(base, (*pinned, *nominal), table)
                table = gain_table(base, kind, c, bounds, layer)
            tables[(kind, step)] = table
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    runner = _Runner(executor, store, progress, base.name)
    results = {kind: KindResult(kind) for kind in kinds}
    try:
        grid_tasks = [task(k, s, tables[(k, s)], None) for (k, s) in tables]
        rows = runner.run(grid_tasks, "nominal-world grid")
        for (kind, step), table in tables.items():
            row = rows.get((_tag(kind, step, True, table), 0))
            results[kind].nominal.append(Evaluation(kind, step, GRID[step], table,
                                                    (row,) if row else ()))
        admissible: dict[str, list[int]] = {}
        for kind, res in results.items():
            ok = [e.feasible for e in res.nominal]
            steps = [e for e in res.nominal[: len(GRID) - MARGIN_STEPS]
                     if ok[e.step] and ok[e.step + MARGIN_STEPS]]
            admissible[kind] = [e.step for e in sorted(steps, key=lambda e: e.worst_cost)]
        tried: dict[str, list[int]] = {kind: [] for kind in kinds}
        while True:
            batch = []
            for kind, res in results.items():
                if res.best is not None and res.best.step != 0:
                    continue  # an admissible scale above 1 met every world
                fresh = [s for s in admissible[kind] if s not in tried[kind]][:candidates]
                if not tried[kind] and 0 not in fresh:
                    fresh.append(0)  # c = 1, the reference
                batch += [(kind, s) for s in fresh]
            if not batch:
                break
            tasks = [task(k, s, tables[(k, s)], w) for k, s in batch for w in box]
            rows = runner.run(tasks, f"{len(box)} worlds x {len(batch)} gain sets")
            for kind, step in batch:
                tried[kind].append(step)
                tag = _tag(kind, step, False, tables[(kind, step)])
                got = tuple(rows[(tag, w.index)] for w in box if (tag, w.index) in rows)
                results[kind].worlds.append(Evaluation(kind, step, GRID[step],
                                                       tables[(kind, step)], got))
            for kind, res in results.items():
                fit = [e for e in res.worlds if e.step in admissible[kind] and e.feasible]
                res.best = min(fit, key=lambda e: e.worst_cost) if fit else None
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


def _check_out(root: Path) -> None:
    """Fail before any work when the output folder cannot be written."""
    if root.exists() and not root.is_dir():
        raise CampaignError(f"--out {root}: exists and is not a folder")
    parent = root if root.exists() else next((p for p in root.parents if p.exists()), Path("."))
    import os

    if not os.access(parent, os.W_OK):
        raise CampaignError(f"--out {root}: {parent} is not writable")

