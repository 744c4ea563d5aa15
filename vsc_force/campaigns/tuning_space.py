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
world (the box's vertices and a seeded Sobol sample), in rounds (at most three), until an
admissible c above 1 meets the constraints on every world or none is left; the tuned c is
the one that meets them on every world with the lowest worst-world cost. The cost of a world is
max |e_p| / 1 mm + rms(f_true − f_d) / (1 % of mean |f_d|) after reaching; its constraints:
no divergence, contact kept, torque above its limit in at most 5 % of the samples.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
import os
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
from .executors import Executor
from .progress import progress_bar
from .runner import RunTask
from .sampling import Parameter, World, sample_worlds, world_overrides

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
MAX_ROUNDS = 3
"""Rounds of candidates run on every world at most (each ``candidates`` scales)."""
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
        probe: Index of c = 1's worst world, on which the admissible scales are ranked.
        probe_costs: Each admissible grid step's cost on that world (inf: a constraint failed).
    """

    kind: str
    nominal: list[Evaluation] = field(default_factory=list)
    worlds: list[Evaluation] = field(default_factory=list)
    best: Evaluation | None = None
    certificates: dict | None = None
    probe: int | None = None
    probe_costs: dict[int, float] = field(default_factory=dict)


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


def _scaled(value, scale: float):
    """A gain (a number, or one per row) times ``scale``, in the same form."""
    if isinstance(value, list):
        return [scale * float(x) for x in value]
    return scale * float(value)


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
                 "Kp": _scaled(ctrl["Kp"], scale),
                 "Ks": _scaled(ctrl["Ks"], scale),
                 "Kf": _scaled(ctrl["Kf"], 1.0),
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


def min_layer(base: Scenario, overrides: Sequence[str], table: Mapping) -> float | None:
    """Δ_min of the VSC at a table's K_p, K_s, K_f on the nominal world."""
    trial = base.with_overrides([*overrides, f"controller.tuned.vsc={toml_value(table)}",
                                 "controller.gains=tuned", "controller.kind=vsc"])
    check = sampling_check(build_experiment(trial))
    return None if check is None else float(check.min_boundary_layer)


def run_tag(kind: str, step: int, nominal: bool, table: Mapping) -> str:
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


class BatchRunner:
    """Runs batches of tasks on an executor, resuming from and appending to a store."""

    def __init__(self, executor: Executor, store, progress: bool, label: str) -> None:
        self.executor, self.store, self.progress, self.label = executor, store, progress, label

    def run(self, tasks: Sequence[RunTask], what: str) -> dict[tuple[str, int], dict]:
        """Run the tasks not already in the store; every row by (tag, index)."""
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
        with progress_bar(len(todo), f"{self.label} {what}", self.progress) as bar:
            for row in self.executor.run(todo):
                self.store.append(row)
                done[(row["tag"], row["index"])] = row
                bar.update()
        return done


def check_out_dir(root: Path) -> None:
    """Fail before any work when the output folder cannot be written."""
    if root.exists() and not root.is_dir():
        raise CampaignError(f"--out {root}: exists and is not a folder")
    parent = root if root.exists() else next((p for p in root.parents if p.exists()), Path("."))
    if not os.access(parent, os.W_OK):
        raise CampaignError(f"--out {root}: {parent} is not writable")

