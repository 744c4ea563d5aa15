"""The robustness frontier: the widest uncertainty box each controller survives.

Scale s grows every interval of the scenario's ``[uncertainty]`` box about its nominal
point (:func:`scaled_box`): the distance of each end from the nominal value is multiplied
by s, then clipped where the quantity must stay physical. At each scale the same seeded
Sobol worlds of the scaled box are run by every kind, with its tuned gains
(``controller.gains = "tuned"``) and with its own; for the VSC the robust bounds are
recomputed for the scaled box (Remark 1) and γ < 1 (Eq. 20) is checked, and the tuned
VSC's boundary layer follows the tuner's rule with them (:func:`tuned_vsc_table`). Where
γ ≥ 1 the bounds do not exist (ε of Eq. 25 divides by 1 − γ): the VSC runs there with the
bounds of the largest scale where they did, and the scale is marked beyond γ = 1. A kind's frontier
s* is the largest scale whose pass rate has a 95 % Clopper-Pearson lower end ≥ 90 %
(scales above a failing one do not count).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import CampaignError, VscForceError
from ..scenarios.experiment import build_experiment
from ..scenarios.gains import TUNABLE_KINDS
from ..scenarios.schema import Scenario
from ..scenarios.toml_writer import toml_value
from ..scenarios.uncertainty import get_path
from .executors import Executor, make_executor
from .frontier_report import (
    FRONTIER_LEVEL,
    frontier_scale,
    pass_rates,
    scale_summary,
    write_frontier,
)
from .runner import RunTask, ScenarioSource
from .sampling import Parameter, box_parameters, sample_worlds
from .store import CampaignStore
from .summary import Acceptance, clopper_pearson, passes
from .tuning_space import LAYER_MARGIN, BatchRunner, check_kinds, check_out_dir, min_layer

DEFAULT_SCALES = (1.0, 1.5, 2.0, 3.0, 4.0)
"""Scales run by default."""
GAIN_SETS = ("tuned", "own")
"""The gain sets run per kind: ``controller.gains = "tuned"`` and the scenario's own."""
_ZERO_NOMINAL = ("friction", "shift", "tilt", "amplitude")
"""Last path parts whose nominal value is 0 (the controller assumes none)."""
MAX_TILT = 80.0
"""Largest |tilt| a scaled box reaches [deg] (below 90°)."""
MIN_MASS_FRACTION = 0.01
"""Smallest mass, payload or mass scale of a scaled box, as a fraction of nominal [-]."""


@dataclass(frozen=True)
class ScaledParameter:
    """One axis of a scaled box.

    Attributes:
        path: The parameter's path relative to ``[plant]``.
        raw: Its key in ``[uncertainty]`` as the file writes it.
        nominal: The nominal value the interval grows about.
        lo: Lower end at this scale.
        hi: Upper end at this scale.
    """

    path: str
    raw: str
    nominal: float
    lo: float
    hi: float


def nominal_value(data: Mapping, path: str, lo: float, hi: float) -> float:
    """The nominal value of a box parameter: the controller's estimate of it.

    The controller's own value where ``[controller]`` has the same path (surfaces, link
    masses, payload), 0 for friction, disturbances, surface shifts and tilts, 1 for a link
    mass scale, else the interval's midpoint; clamped into [lo, hi].
    """
    ctrl = data["controller"]
    value = None
    try:
        got = get_path(ctrl, path)
        if isinstance(got, (int, float)) and not isinstance(got, bool):
            value = float(got)
        elif isinstance(got, list) and got and all(isinstance(x, (int, float)) for x in got):
            value = float(got[0])
    except (VscForceError, KeyError, IndexError, TypeError, ValueError):
        value = None
    last = path.split(".")[-1]
    parts = path.split(".")
    if value is None:
        if any(p in _ZERO_NOMINAL for p in parts) or (last.isdigit() and \
                parts[-2] in _ZERO_NOMINAL):
            value = 0.0
        elif parts[0] == "link_mass_scale":
            value = 1.0
        else:
            value = 0.5 * (lo + hi)
    return min(max(value, lo), hi)


def _clip(path: str, nominal: float, lo: float, hi: float) -> tuple[float, float]:
    parts = path.split(".")
    if parts[0] in ("link_masses", "link_mass_scale", "payload"):
        floor = MIN_MASS_FRACTION * max(abs(nominal), 1e-9)
        lo = max(lo, floor)
    if "friction" in parts or "amplitude" in parts:
        lo = max(lo, 0.0)
    if "tilt" in parts:
        lo, hi = max(lo, -MAX_TILT), min(hi, MAX_TILT)
    return lo, hi


def scaled_box(base: Scenario, scale: float) -> tuple[ScaledParameter, ...]:
    """The scenario's box grown by ``scale`` about its nominal point, clipped.

    Each end moves to nominal + s (end − nominal); masses stay above 1 % of nominal,
    friction and disturbance amplitudes ≥ 0, tilts within ±80°.

    Raises:
        CampaignError: ``scale`` is not a positive finite number.
    """
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise CampaignError(f"--scales: {scale!r} is not a positive number")
    raw_keys = list(base.data["uncertainty"])
    out = []
    for raw, p in zip(raw_keys, box_parameters(base), strict=True):
        nom = nominal_value(base.data, p.path, p.lo, p.hi)
        lo, hi = nom + scale * (p.lo - nom), nom + scale * (p.hi - nom)
        lo, hi = _clip(p.path, nom, lo, hi)
        out.append(ScaledParameter(p.path, raw, nom, lo, hi))
    return tuple(out)


def box_override(box: Sequence[ScaledParameter]) -> str:
    """The ``uncertainty={...}`` override that sets a scaled box."""
    return "uncertainty=" + toml_value({p.raw: [p.lo, p.hi] for p in box})


def tuned_vsc_table(base: Scenario, bounds: Mapping) -> dict | None:
    """The tuned VSC table for a scaled box: its bounds, and the tuner's layer rule.

    The bounds are the scaled box's (Remark 1); the boundary layer is the tuned one or,
    where the larger ε of the wider box needs more, twice the sampling limit Δ_min of
    :func:`~vsc_force.campaigns.tuning_space.min_layer` (the tuner's rule, Remark 6).
    None when the scenario has no tuned VSC table.
    """
    table = base.data["controller"].get("tuned", {}).get("vsc")
    if table is None:
        return None
    table = {**table, "bounds": dict(bounds)}
    floor = min_layer(base, [], table)
    if floor is not None and math.isfinite(floor):
        table["boundary_layer"] = max(float(table["boundary_layer"]), LAYER_MARGIN * floor)
    return table


@dataclass
class Frontier:
    """A finished frontier: its folder and ``frontier.json`` document."""

    out: Path
    document: dict


def frontier(scenario: str | Path, kinds: Sequence[str] = ("vsc", "osc_force", "impedance",
                                                            "nominal"),
             scales: Sequence[float] = DEFAULT_SCALES, *, samples: int = 64, seed: int = 0,
             workers: int | None = None, scheduler=None, out: str | Path | None = None,
             resume: bool = False, overrides: Sequence[str] = (),
             gain_sets: Sequence[str] = GAIN_SETS, bisect: int = 0,
             all_scales: bool = False,
             timeout: float | None = 600.0, figures: bool = True, progress: bool = True,
             executor: Executor | None = None) -> Frontier:
    """Run the frontier of a scenario (module docstring, docs/frontier.md).

    Args:
        scenario: A built-in scenario name or a scenario file.
        kinds: Controller kinds.
        scales: Box scales s.
        samples: Sobol worlds per scale (the same for every kind).
        seed: Seed of the worlds.
        workers: Local worker processes (default: the machine's cores).
        scheduler: A Dask scheduler address or ``distributed.Client``.
        out: The output folder (default ``frontier/NAME``).
        resume: Continue in ``out``, skipping its finished runs.
        overrides: ``KEY=VALUE`` overrides of the scenario.
        gain_sets: ``"tuned"`` and/or ``"own"``.
        bisect: Bisection steps between a kind's s* and the next scale (first gain set).
        all_scales: Run every kind at every scale; by default a kind and gain set is not
            run above the first scale it does not survive (s* does not depend on them).
        timeout: Wall-time limit per run [s].
        figures: Write ``frontier.png``.
        progress: Show progress bars.
        executor: An executor to use instead of making one.

    Returns:
        The frontier; ``out`` holds ``frontier.json``, ``frontier.parquet``, ``frontier.png``.

    Raises:
        ScenarioError: The scenario or an override is invalid.
        CampaignError: A bad argument, or ``out`` holds another frontier.
    """
    kinds = check_kinds(kinds)
    bad = [g for g in gain_sets if g not in GAIN_SETS]
    if bad or not gain_sets:
        raise CampaignError(f"gain sets {bad or list(gain_sets)} are not valid; valid sets "
                            f"are {list(GAIN_SETS)}")
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise CampaignError(f"--samples must be a whole number >= 1, got {samples!r}")
    source = ScenarioSource.of(scenario)
    base = source.load(list(overrides))
    if not scales:
        raise CampaignError("--scales: give at least one scale")
    for s in scales:
        scaled_box(base, s)  # a bad scale fails here, before any run
    scales = sorted({float(s) for s in scales})
    tuned_kinds = set(base.data["controller"].get("tuned", {}))
    not_tuned: list[str] = []
    if "tuned" in gain_sets:
        not_tuned = [k for k in kinds if k not in tuned_kinds]
        if len(not_tuned) == len(kinds) and list(gain_sets) == ["tuned"]:
            raise CampaignError(
                f"{base.name} has no tuned gains for {not_tuned} ([controller.tuned.KIND]); "
                "run `vsc-force tune` and pass its tuned.toml, or use --gains own")
    params = box_parameters(base)
    acceptance = Acceptance.of(base.data)
    root = Path(out) if out is not None else Path("frontier") / base.name
    check_out_dir(root)
    store = CampaignStore(root, params)
    store.open({"scenario": source.spec, "overrides": list(overrides), "seed": int(seed),
                "method": "frontier", "samples": samples, "kinds": list(kinds),
                "parameters": [[p.path, p.lo, p.hi] for p in params]}, resume=resume)
    started = time.perf_counter()
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    runner = BatchRunner(executor, store, progress, base.name)
    levels: dict[float, dict] = {}
    try:
        stopped: set[tuple[str, str]] = set()

        def run_scale(s: float, sets: Sequence[tuple[str, str]]) -> None:
            level = levels.get(s) or _scale_level(base, s, overrides)
            level.setdefault("rows", {})
            tasks = [t for kind, gains in sets
                     for t in _scale_tasks(source, base, level, kind, gains, samples, seed,
                                           timeout, overrides)]
            rows = runner.run(tasks, f"scale {s:g}: {len(tasks)} runs")
            for t in tasks:
                row = rows.get((t.tag, t.index))
                if row is not None:
                    level["rows"].setdefault(_set_key(t.tag), []).append(
                        {**row, "replay_overrides": list(t.base_overrides)})
            levels[s] = level

        every = [(kind, gains) for kind in kinds for gains in gain_sets
                 if not (gains == "tuned" and kind in not_tuned)]
        for s in scales:
            valid = [x for x in scales if x < s and levels.get(x, {}).get("bounds")]
            levels[s] = _scale_level(base, s, overrides)
            if levels[s]["bounds"] is None and valid:  # γ ≥ 1: Eq. 25 has no bounds here
                levels[s]["fallback_bounds"] = levels[valid[-1]]["bounds"]
                levels[s]["fallback_scale"] = valid[-1]
            run_scale(s, [x for x in every if x not in stopped])
            if not all_scales:  # a kind that failed here is not run at larger scales
                for kind, gains in every:
                    rows = levels[s]["rows"].get(f"{kind}.{gains}")
                    if rows is not None and failed_scale(rows, acceptance):
                        stopped.add((kind, gains))
        for _ in range(max(0, int(bisect))):  # between s* and the next scale run
            added = False
            for kind in kinds:
                key = (kind, gain_sets[0])
                rates = [(x, lo) for x, lo in pass_rates(levels, kind, gain_sets[0], acceptance)
                         if f"{kind}.{gain_sets[0]}" in levels[x]["rows"]]
                star = frontier_scale(rates)
                above = [x for x, _ in rates if star is not None and x > star]
                if star is None or not above:
                    continue
                mid = 0.5 * (star + above[0])
                if f"{kind}.{gain_sets[0]}" not in levels.get(mid, {}).get("rows", {}):
                    run_scale(mid, [key])
                    added = True
            if not added:
                break
    finally:
        if own:
            executor.close()
        store.compact()
    document = write_frontier(root, source, base, levels, kinds, gain_sets, params,
                              acceptance, samples=samples, seed=seed,
                              elapsed=time.perf_counter() - started, executor=executor,
                              figures=figures, not_tuned=not_tuned)
    return Frontier(out=root, document=document)


def _set_key(tag: str) -> str:
    """``KIND.GAINS`` of a frontier run tag ``KIND_GAINS_sNNNNNN_DIGEST``."""
    kind, gains, _, _ = tag.rsplit("_", 3)
    return f"{kind}.{gains}"


def _tag(kind: str, gains: str, scale: float, overrides: Sequence[str]) -> str:
    """A run's tag: kind, gain set, scale and a digest of the overrides it runs with.

    With the digest ``--resume`` reuses a run only when its overrides are the same.
    """
    digest = hashlib.sha1("\n".join(overrides).encode()).hexdigest()[:8]
    return f"{kind}_{gains}_s{round(scale * 1000):06d}_{digest}"


def _scale_level(base: Scenario, s: float, overrides: Sequence[str]) -> dict:
    """The scaled box of scale s, its recomputed bounds and ``vsc-force check``'s γ."""
    box = scaled_box(base, s)
    box_ov = box_override(box)
    level = {"scale": s, "box": box, "box_override": box_ov}
    try:
        experiment = build_experiment(base.with_overrides([box_ov, "controller.bounds={}",
                                                           "controller.gains=own",
                                                           "controller.kind=vsc"]))
        bounds = experiment.controller.bounds.as_dict()
        report = experiment.check()
        level.update(bounds=bounds, gamma=float(bounds["gamma"]),
                     gamma_ok=bool(report.gamma_ok), bounds_error=None)
    except VscForceError as err:
        level.update(bounds=None, gamma=math.inf, gamma_ok=False, bounds_error=str(err))
    return level


def failed_scale(rows: Sequence[Mapping], acceptance: Acceptance) -> bool:
    """A kind failed a scale: its pass rate there is below the frontier level.

    The point estimate, not the interval's lower end, so that a run of fewer worlds than
    the level can certify (:func:`min_certifying_samples`) still follows the pass rate up
    the scales instead of stopping at the first one.
    """
    return sum(passes(r, acceptance) for r in rows) < FRONTIER_LEVEL * len(rows)


def min_certifying_samples(level: float = FRONTIER_LEVEL) -> int:
    """The fewest worlds whose 95 % interval can reach ``level`` (all passing): 36 for 90 %."""
    n = 1
    while clopper_pearson(n, n)[0] < level:
        n += 1
    return n


def _scale_tasks(source, base: Scenario, level: Mapping, kind: str, gains: str,
                 samples: int, seed: int, timeout,
                 overrides: Sequence[str] = ()) -> list[RunTask]:
    """The runs of one kind and gain set at one scale: the same worlds for every kind.

    Every run carries the user's ``overrides`` first (``--set``), then the scale's box,
    the kind, the gain set and the pinned bounds.
    """
    box = level["box"]
    params = [Parameter(p.path, p.lo, p.hi) for p in box]
    worlds = sample_worlds(base.with_overrides([level["box_override"]]), samples, seed,
                           "sobol", params)
    ov = [*overrides, level["box_override"], f"controller.kind={kind}",
          f"controller.gains={gains}"]
    bounds = level["bounds"] or level.get("fallback_bounds")
    if bounds is not None:
        ov.append(f"controller.bounds={toml_value(bounds)}")
        if kind == "vsc" and gains == "tuned":
            ov.append(f"controller.tuned.vsc={toml_value(tuned_vsc_table(base, bounds))}")
    tag = _tag(kind, gains, level["scale"], ov)
    return [RunTask(source, tuple(ov), w.index, tag, w.values, w.overrides, timeout)
            for w in worlds]


__all__ = [
    "DEFAULT_SCALES",
    "FRONTIER_LEVEL",
    "TUNABLE_KINDS",
    "Frontier",
    "ScaledParameter",
    "box_override",
    "failed_scale",
    "frontier",
    "frontier_scale",
    "min_certifying_samples",
    "nominal_value",
    "scale_summary",
    "scaled_box",
]
