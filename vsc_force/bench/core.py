"""The benchmark core: the controller step against the Pinocchio floor, the plant, the loop.

``vsc-force bench`` (and the scripts in ``benchmarks/``) answer one question first: does
the controller fit a 1 kHz loop with room to spare? Every number is measured in one
process on the thread's CPU time (:data:`CLOCK`; ``rtf`` on the wall clock), the robots
interleaved round by round after a warm-up round, and reported as the median over the
rounds with its spread (half the interquartile range, relative); a ratio is the median of
the per-round ratios of two quantities timed in the same round:

- ``floor_us``: the Pinocchio calls one controller step needs, as the performance target
  defines them (``computeAllTerms``, ``computeCoriolisMatrix``,
  ``computeJointJacobiansTimeVariation``, ``updateFramePlacement``, ``getFrameJacobian``,
  ``getFrameJacobianTimeVariation``);
- ``floor_min_us``: the three calls the compiled step makes (``crba``,
  ``computeGeneralizedGravity``, ``computeCoriolisMatrix``): they leave M, g, C and the
  world joint Jacobians with their time variation, from which the kernel forms the frame
  Jacobian and its time variation (see :mod:`vsc_force.control.compiled`);
- ``step_us``: one full :meth:`VscController.step`, ``ratio`` = step / floor and
  ``ratio_min`` = step / floor_min; ``step_numpy_us``: the numpy path of the same step;
- ``plant_us``: one plant sample (``Plant.advance`` over one sample period, all its RK4
  substeps), ``plant_ratio`` = plant / (4 x substeps ``pin.aba`` calls, in the WORLD
  convention the plant uses, on the same states);
- ``rtf``: simulated seconds per wall second of the robot's scenario run (``simulate``
  without the viewer and without the a-priori analysis), over its whole duration or its
  first ``rtf_duration`` seconds; ``loop_ratio`` = CPU time per simulated sample of
  that run ÷ (step_us + plant_us), the closed loop's cost beyond its two parts. Each of
  the ``rtf_repeats`` runs is made in a timing round, right after that round's timers,
  and ``loop_ratio`` is the median of the rounds' own ratios (like ``ratio``: a drift of
  the machine's speed between rounds cancels);
- ``mujoco_us``, ``mujoco_ratio``, ``raw_ratio`` (the arms, with MuJoCo installed): the
  MuJoCo engine per sample and its ratio to a plain ``mj_step`` loop of the same model
  (:mod:`vsc_force.bench.mujoco_cost`).

Robots: the arms run their built-in scenarios (``ums2_paper``, ``ur5_sphere``,
``panda_tilted_plane``, ``kinova_plane``); ``chainN`` is a generated serial chain of N
revolute joints (:func:`chain_urdf`) pressing 10 N on a plane under its tip
(:func:`chain_scenario`).
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput, ScenarioError, VscForceError
from ..model.chains import chain_scenario
from ..model.robot import LWA as _LWA
from .tables import Column, Table

ARM_SCENARIOS = {"ums2": "ums2_paper", "ur5": "ur5_sphere", "panda": "panda_tilted_plane",
                 "kinova": "kinova_plane"}
"""The arms and their built-in scenarios."""

CHAIN_SIZES = (2, 4, 8, 16, 32)
"""Joint counts of the generated chains (``chain2`` ... ``chain32``)."""

DEFAULT_ROBOTS = (*ARM_SCENARIOS, *(f"chain{n}" for n in CHAIN_SIZES))


# ---------------------------------------------------------------------- cases
@dataclass
class Case:
    """One robot of the benchmark: its experiment and a few states of its closed loop.

    Attributes:
        robot: Name (``"panda"``, ``"chain8"``, ...).
        scenario: The scenario's name.
        experiment: The built experiment, or None when it could not be built.
        note: Why the robot is skipped, or remarks.
        states: (t, q, v, f, τ) of the first samples of its closed loop.
    """

    robot: str
    scenario: str
    experiment: object | None = None
    note: str = ""
    states: list[tuple] = field(default_factory=list)

    @property
    def nv(self) -> int | None:
        """Degrees of freedom."""
        return None if self.experiment is None else self.experiment.robot.nv


def load_case(robot: str, folder: Path | str, n_states: int = 32) -> Case:
    """Build the robot's experiment and record the first ``n_states`` closed-loop samples.

    Raises:
        InvalidInput: An unknown robot name (the message lists the names).
    """
    from ..scenarios.experiment import build_experiment
    from ..scenarios.schema import Scenario, builtin_names
    from ..scenarios.simulation import simulate

    if robot in ARM_SCENARIOS:
        name = ARM_SCENARIOS[robot]
        try:
            scenario = Scenario.load(name)
        except ScenarioError as err:
            return Case(robot, name, note=f"skipped: scenario {name!r} is missing ({err})")
    elif robot.startswith("chain") and robot[5:].isdigit():
        nv = int(robot[5:])
        name = robot
        scenario = Scenario.from_dict(chain_scenario(nv, folder))
    elif robot.endswith(".toml") or robot in builtin_names():  # a scenario of one's own
        scenario = Scenario.load(robot)
        name = scenario.name
    else:
        raise InvalidInput(f"unknown benchmark robot {robot!r}; valid names are "
                           f"{list(ARM_SCENARIOS)}, chainN (N = 2, 4 or >= 6), e.g. "
                           f"{[f'chain{n}' for n in CHAIN_SIZES]}, a built-in scenario or a "
                           "scenario file (.toml)")
    experiment = build_experiment(scenario)
    ts = scenario.sample_time
    result = simulate(experiment, duration=(n_states - 1) * ts, analyse=False)
    a = result.arrays
    states = [(float(a["t"][k]), a["q"][k].copy(), a["v"][k].copy(), a["f"][k].copy(),
               a["tau"][k].copy()) for k in range(len(a["t"]))]
    note = "" if experiment.controller.path == "compiled" else \
        f"numpy step: {experiment.controller.jit_reason}"
    return Case(robot, name, experiment=experiment, note=note, states=states)


# ---------------------------------------------------------------------- timers
def floor_calls(model: pin.Model, frame_id: int) -> Callable:
    """f(q, v): the Pinocchio calls of one step as the target defines them (``floor_us``)."""
    data = model.createData()

    def floor(q, v):
        pin.computeAllTerms(model, data, q, v)
        pin.computeCoriolisMatrix(model, data, q, v)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacement(model, data, frame_id)
        pin.getFrameJacobian(model, data, frame_id, _LWA)
        pin.getFrameJacobianTimeVariation(model, data, frame_id, _LWA)

    return floor


def minimal_calls(model: pin.Model) -> Callable:
    """f(q, v): the three Pinocchio calls the compiled step makes (``floor_min_us``)."""
    data = model.createData()

    def minimal(q, v):
        pin.crba(model, data, q)
        pin.computeGeneralizedGravity(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, v)

    return minimal


CLOCK = time.thread_time
"""The timers' clock: this thread's CPU time, which leaves out the time the thread waited
for a core while other processes ran (on a shared machine most of a wall-clock block's
spread); ``rtf`` alone is on the wall clock (``simulate``'s ``wall_time``)."""


def _block_timer(fn: Callable, args: list[tuple], before: Callable | None = None
                 ) -> Callable[[int], float]:
    """run(n): seconds for n calls fn(*args[k % len(args)]) (the argument list is built once)."""
    cache: dict[int, list[tuple]] = {}

    def run(n: int) -> float:
        calls = cache.get(n)
        if calls is None:
            calls = cache[n] = [args[k % len(args)] for k in range(n)]
        if before is not None:
            before()
        start = CLOCK()
        for a in calls:
            fn(*a)
        return CLOCK() - start

    return run


def case_timers(case: Case) -> dict[str, tuple[Callable[[int], float], int]]:
    """The timed operations of a case: name -> (run(n) -> seconds for n calls, 1).

    The states cycle through the case's recorded closed-loop samples; the controller is
    reset and the plant's contacts re-activated before each block (outside the timing).
    ``aba`` is one ``pin.aba`` call; rows report plant / (4 x substeps x aba).
    """
    from ..control.controller import VscController

    ex = case.experiment
    ctrl = ex.law or ex.controller  # the bare law (the stage is timed as the loop)
    model_hat = ctrl.coordinates.robot.model
    fid = ctrl.coordinates.frame_id
    sc = ex.scenario
    ts, substeps = sc.sample_time, sc.substeps
    qv = [(s[1], s[2]) for s in case.states]
    numpy_ctrl = VscController(ctrl.coordinates, ctrl.force_selection, ctrl.gains,
                               ctrl.bounds, ctrl.position_trajectory, ctrl.force_trajectory,
                               ctrl.kind, jit=False)
    states = case.states
    plant = ex.plant
    plant_args = [(s[0], s[1], s[2], s[4], ts, substeps) for s in case.states]
    true_model = plant.robot.model
    aba_data = true_model.createData()
    aba_args = [(true_model, aba_data, s[1], s[2], s[4], pin.Convention.WORLD)
                for s in case.states]

    def stepper(controller):
        cache: dict[int, list[tuple]] = {}

        def run(n: int) -> float:
            calls = cache.get(n)
            if calls is None:
                # Monotonic sample times: the force integral sees a regular clock.
                calls = cache[n] = [(k * ts, *states[k % len(states)][1:4])
                                    for k in range(n)]
            controller.reset()
            start = CLOCK()
            for a in calls:
                controller.step(*a)
            return CLOCK() - start

        return run

    return {
        "floor": (_block_timer(floor_calls(model_hat, fid), qv), 1),
        "floor_min": (_block_timer(minimal_calls(model_hat), qv), 1),
        "step": (stepper(ctrl), 1),
        "step_numpy": (stepper(numpy_ctrl), 1),
        "plant": (_block_timer(plant.advance, plant_args, before=plant.reset), 1),
        "aba": (_block_timer(pin.aba, aba_args), 1),
    }


def _calibrate(run: Callable[[int], float], target: float) -> int:
    """Calls per block so that one block takes about ``target`` seconds."""
    n = 1
    while True:
        elapsed = run(n)
        if elapsed >= target / 4 or n >= 1 << 20:
            return max(1, int(n * target / max(elapsed, 1e-9)))
        n *= 4


def _spread(values: Sequence[float]) -> float:
    """Half the interquartile range relative to the median [-]."""
    if len(values) < 2:
        return 0.0
    q = statistics.quantiles(values, n=4, method="inclusive")
    med = statistics.median(values)
    return 0.5 * (q[2] - q[0]) / med if med else 0.0


# ---------------------------------------------------------------------- the run
@dataclass
class BenchResult:
    """Medians over the rounds, per robot (the JSON document of ``vsc-force bench``).

    Attributes:
        rows: One dictionary per robot (keys of :data:`ROW_KEYS`, then extras).
        machine: Where it ran.
        command: How it was started.
        fit: Fitted exponents p of cost ∝ nv^p over the generated chains.
    """

    rows: list[dict]
    machine: dict
    command: str
    fit: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready document."""
        return {"command": self.command, "machine": self.machine, "fit": self.fit,
                "robots": self.rows}


ROW_KEYS = ("robot", "nv", "floor_us", "step_us", "ratio", "plant_us", "plant_ratio", "rtf",
            "loop_ratio")
"""The keys every robot's row has (``--json``); extras follow."""


def machine_info() -> dict:
    """CPU, Python and library versions."""
    import numpy
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import numba

        numba_version = numba.__version__
    except ImportError:
        numba_version = None
    return {"cpu": cpu, "cpus": os.cpu_count(), "system": platform.platform(),
            "python": platform.python_version(), "pinocchio": pin.__version__,
            "numpy": numpy.__version__, "scipy": scipy.__version__, "numba": numba_version}


def fit_exponent(nv: Sequence[float], cost: Sequence[float]) -> float:
    """Least-squares p of log(cost) = p log(nv) + c."""
    x, y = np.log(np.asarray(nv, float)), np.log(np.asarray(cost, float))
    return float(np.polyfit(x, y, 1)[0])


TIMER_NAMES = ("floor", "floor_min", "step", "step_numpy", "plant", "aba")
"""The timed operations of :func:`case_timers`."""


def measure(cases: Sequence[Case], repeats: int = 7, block: float = 0.02,
            rtf_duration: float | None = None, rtf_repeats: int = 3,
            timers: Sequence[str] = TIMER_NAMES,
            progress: Callable[[str], None] | None = None) -> list[dict]:
    """Time every case, interleaved round by round after one warm-up round.

    Args:
        cases: The robots (those without an experiment get a row of Nones and the note).
        repeats: Rounds whose medians are reported.
        block: Seconds per timed block (the call count is calibrated in the warm-up).
        rtf_duration: Simulated seconds of each real-time-factor run [s] (default the
            scenario's duration).
        rtf_repeats: Rounds of the real-time-factor runs (0: no real-time factor).
        timers: Which of :data:`TIMER_NAMES` to time.
        progress: Called with a line of text as rounds finish.

    Returns:
        One row per case (None where a quantity was not measured).
    """
    from ..exceptions import VscForceError
    from ..scenarios.simulation import simulate

    unknown = [t for t in timers if t not in TIMER_NAMES]
    if unknown:
        raise InvalidInput(f"unknown timer {unknown[0]!r}; valid timers are "
                           f"{list(TIMER_NAMES)}")
    live = [c for c in cases if c.experiment is not None]
    runs = {c.robot: {k: v for k, v in case_timers(c).items() if k in timers} for c in live}
    counts: dict[tuple[str, str], int] = {}
    samples: dict[tuple[str, str], list[float]] = {}
    for c in live:  # warm-up round, which also calibrates the block sizes
        for name, (run, _) in runs[c.robot].items():
            counts[c.robot, name] = _calibrate(run, block)
            run(counts[c.robot, name])
    rtf: dict[str, list[tuple[float, float, int]]] = {c.robot: [] for c in live}
    rtf_note: dict[str, str] = {}

    def real_time(c: Case, r: int) -> None:
        """One real-time-factor run of case c in round r: (rtf, µs per sample, r)."""
        if c.robot in rtf_note:
            return
        ex = c.experiment
        duration = _rtf_duration(ex, rtf_duration)
        start = CLOCK()
        try:
            result = simulate(ex, duration=duration, analyse=False)
        except VscForceError as err:
            rtf_note[c.robot] = f"rtf run failed: {' '.join(str(err).split())[:120]}"
            return
        cpu = CLOCK() - start  # the run's own time, on the clock of the other timers
        wall = result.info["wall_time"]
        rtf[c.robot].append((duration / wall, 1e6 * cpu / len(result.arrays["t"]), r))

    rounds = repeats if timers else 0
    for r in range(max(rounds, rtf_repeats)):
        for c in live:
            if r < rounds:
                for name, (run, _) in runs[c.robot].items():
                    n = counts[c.robot, name]
                    samples.setdefault((c.robot, name), []).append(run(n) / n * 1e6)
            if r < rtf_repeats:
                real_time(c, r)
        if progress is not None:
            progress(f"round {r + 1}/{max(rounds, rtf_repeats)}")
    return [_row(c, samples, rtf, rtf_note, repeats, rtf_duration) for c in cases]


def _rtf_duration(experiment, duration: float | None) -> float:
    total = experiment.scenario.duration
    return total if duration is None else min(float(duration), total)


def _row(c: Case, samples, rtf, rtf_note, repeats: int, rtf_duration: float) -> dict:
    """One robot's row of medians and ratios (None where not measured)."""
    if c.experiment is None:
        return {**dict.fromkeys(ROW_KEYS), "robot": c.robot, "note": c.note}
    ex = c.experiment
    med = {name: (statistics.median(samples[c.robot, name])
                  if (c.robot, name) in samples else None) for name in TIMER_NAMES}
    spread = {name: round(_spread(samples[c.robot, name]), 4) for name in TIMER_NAMES
              if (c.robot, name) in samples}

    def paired(a, b, times=1):
        """Per-round ratios a / (times b): the rounds are interleaved, so drift cancels."""
        if (c.robot, a) not in samples or (c.robot, b) not in samples:
            return None
        return [x / (times * y) for x, y in zip(samples[c.robot, a], samples[c.robot, b],
                                                strict=True)]

    def ratio(a, b, times=1, key=None):
        values = paired(a, b, times)
        if values is None:
            return None
        spread[key or f"{a}/{b}"] = round(_spread(values), 4)
        return statistics.median(values)

    aba_calls = 4 * ex.scenario.substeps
    notes = [x for x in (c.note, rtf_note.get(c.robot, "")) if x]
    return {
        "robot": c.robot, "nv": ex.robot.nv,
        "floor_us": med["floor"], "step_us": med["step"],
        "ratio": ratio("step", "floor", key="ratio"),
        "plant_us": med["plant"],
        "plant_ratio": ratio("plant", "aba", aba_calls, key="plant_ratio"),
        "rtf": statistics.median(x for x, _, _ in rtf[c.robot]) if rtf.get(c.robot) else None,
        **_loop(rtf.get(c.robot), samples.get((c.robot, "step")),
                samples.get((c.robot, "plant"))),
        "floor_min_us": med["floor_min"],
        "ratio_min": ratio("step", "floor_min", key="ratio_min"),
        "step_numpy_us": med["step_numpy"], "aba_us": med["aba"],
        "aba_calls_per_sample": aba_calls, "scenario": c.scenario,
        "path": ex.controller.path, "plant_path": getattr(ex.plant, "path", "numpy"),
        "nq": ex.robot.nq, "m": ex.m,
        "spread": spread, "rounds": repeats,
        "rtf_duration": _rtf_duration(ex, rtf_duration),
        "note": "; ".join(notes),
    }


def _loop(runs, step: Sequence[float] | None, plant: Sequence[float] | None) -> dict:
    """The closed loop's cost beyond the controller step and the plant sample.

    ``loop_us``: CPU time per simulated sample [µs] (median of the runs); ``loop_ratio``
    = loop_us / (step_us + plant_us) [-] (1: nothing beyond them), the median of each
    run's ratio to its own round's step and plant medians (``runs``: (rtf, µs, round)).
    """
    if not runs:
        return {"loop_us": None, "loop_ratio": None}
    loop_us = statistics.median(x for _, x, _ in runs)
    paired = [x / (step[r] + plant[r]) for _, x, r in runs
              if step is not None and plant is not None and r < min(len(step), len(plant))]
    return {"loop_us": loop_us, "loop_ratio": statistics.median(paired) if paired else None}


def chain_fit(rows: Sequence[dict]) -> dict:
    """Exponents p of cost ∝ nv^p over the generated chains (step, floor, plant)."""
    chains = [r for r in rows if str(r["robot"]).startswith("chain") and r["nv"]]
    if len(chains) < 2:
        return {}
    nv = [r["nv"] for r in chains]
    return {"chains": [r["robot"] for r in chains],
            **{f"{key}_exponent": round(fit_exponent(nv, [r[key] for r in chains]), 3)
               for key in ("step_us", "floor_us", "floor_min_us", "step_numpy_us",
                           "plant_us")
               if all(r[key] is not None for r in chains)}}


BENCH_COLUMNS = (
    Column("robot", "robot", width=9, align="<"), Column("nv", "nv", width=4),
    Column("floor_us", "floor_us", ".2f", 10),
    Column("step_us", "step_us", ".2f", 14, spread="step"),
    Column("ratio", "ratio", ".2f", 12, spread="ratio"),
    Column("min_us", "floor_min_us", ".2f", 8), Column("ratio_min", "ratio_min", ".2f", 10),
    Column("numpy_us", "step_numpy_us", ".1f", 10), Column("plant_us", "plant_us", ".1f", 10),
    Column("plant_ratio", "plant_ratio", ".1f", 16, spread="plant_ratio"),
    Column("rtf", "rtf", ".2f", 7), Column("loop_ratio", "loop_ratio", ".2f", 11),
    Column("mujoco_us", "mujoco_us", ".0f", 11),
    Column("mujoco_ratio", "mujoco_ratio", ".1f", 14),
    Column("raw_ratio", "mujoco_raw_ratio", ".1f", 11),
)
"""The columns of ``vsc-force bench``'s table (the keys of its rows)."""


def format_table(rows: Sequence[dict]) -> str:
    """The table of ``vsc-force bench`` (medians; ± is half the interquartile range)."""
    table = Table(BENCH_COLUMNS)
    lines = [table.header()]
    for r in rows:
        if r["nv"] is None:
            lines.append(f"{r['robot']:<9}  {r.get('note', '')}")
            continue
        lines.append(table.row(r))
        if r.get("note"):
            lines.append(table.note(f"note: {r['note']}"))
    return "\n".join(lines)


def fit_line(fit: dict) -> str:
    """One line with the fitted exponents."""
    parts = [f"{key[:-9].replace('_us', '')} p = {value}" for key, value in fit.items()
             if key.endswith("_exponent")]
    return f"cost ∝ nv^p over {', '.join(fit['chains'])}: " + ", ".join(parts)


def add_mujoco_costs(cases: Sequence[Case], rows: Sequence[dict],
                     progress: Callable[[str], None] | None = None) -> None:
    """Fill the rows' MuJoCo columns (:mod:`.mujoco_cost`) for the arms, when MuJoCo is there."""
    from .mujoco_cost import mujoco_costs

    try:
        from ..plant.mujoco_model import import_mujoco

        import_mujoco()
    except (ImportError, VscForceError):
        return
    for c, row in zip(cases, rows, strict=True):
        if c.experiment is None or c.robot.startswith("chain"):
            continue
        costs = mujoco_costs(c)
        note = " ".join(v for k, v in costs.items() if k.endswith("_note"))
        row.update({k: v for k, v in costs.items() if not k.endswith("_note")})
        if note:
            row["note"] = "; ".join(x for x in (row.get("note"), note) if x)
        if progress is not None:
            progress(f"{c.robot}: MuJoCo engine timed")


def run_bench(robots: Sequence[str] | None = None, json_path: str | Path | None = None,
              repeats: int = 7, *, block: float = 0.02, rtf_duration: float | None = None,
              rtf_repeats: int = 3, timers: Sequence[str] = TIMER_NAMES,
              mujoco: bool = True, out=None) -> BenchResult:
    """``vsc-force bench``: build the robots, measure, print the table, write the JSON.

    Args:
        robots: Names (default :data:`DEFAULT_ROBOTS`).
        json_path: Also write the results there.
        repeats: Timed rounds (after one warm-up round).
        block: Seconds per timed block.
        rtf_duration: Simulated seconds per real-time-factor run [s] (default the
            scenario's duration).
        rtf_repeats: Real-time-factor rounds (0: none).
        timers: Which of :data:`TIMER_NAMES` to time.
        mujoco: Also time the MuJoCo engine of the arms (``mujoco_ratio``), when MuJoCo
            is installed.
        out: Text stream for the table (default stdout); progress goes to stderr.

    Returns:
        The results.

    Raises:
        InvalidInput: An unknown robot name or repeats < 1.
    """
    import sys

    out = sys.stdout if out is None else out
    if repeats < 1:
        raise InvalidInput(f"repeats must be at least 1, got {repeats}")
    names = list(robots or DEFAULT_ROBOTS)

    def say(text: str) -> None:
        print(f"bench: {text}", file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory(prefix="vsc-force-bench-") as folder:
        cases = []
        for name in names:
            start = time.perf_counter()
            case = load_case(name, folder)
            say(f"{name}: built in {time.perf_counter() - start:.1f} s"
                + (f" ({case.note})" if case.note else ""))
            cases.append(case)
        rows = measure(cases, repeats=repeats, block=block, rtf_duration=rtf_duration,
                       rtf_repeats=rtf_repeats, timers=timers, progress=say)
        if mujoco:
            add_mujoco_costs(cases, rows, progress=say)
    command = "vsc-force bench " + " ".join(
        (["--robots", *names] if robots else []) + ["--repeats", str(repeats)]
        + (["--json", str(json_path)] if json_path else []))
    result = BenchResult(rows=rows, machine=machine_info(), command=command,
                         fit=chain_fit(rows))
    print(format_table(rows), file=out)
    if result.fit:
        print(fit_line(result.fit), file=out)
    m = result.machine
    print(f"machine: {m['cpu']} ({m['cpus']} CPUs), Python {m['python']}, Pinocchio "
          f"{m['pinocchio']}, numpy {m['numpy']}, numba {m['numba']}", file=out)
    if json_path:
        Path(json_path).write_text(json.dumps(result.as_dict(), indent=2) + "\n")
        print(f"wrote {json_path}", file=out)
    return result
