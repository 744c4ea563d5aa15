"""Tune the baselines on each built-in scenario's nominal world: the bandwidth scale c.

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/comparison/tune_baselines.py [--duration 0.6] [--jobs 2]
        [--scenarios NAME ...]

The search, per scenario and per kind (``osc_force``, ``impedance``), on the nominal world
(``Scenario.nominal_world``: plant = the controller's estimate, no friction, no
disturbance; the scenario's sensor, contact and torque limits kept), over the first
``--duration`` seconds: the default rule's bandwidth (docs/comparison.md) times a scale c
(``controller.osc.scale`` / ``controller.impedance.scale``: osc_force's motion ω and force
k_I together, impedance's every axis). Cost = rms e_p / 1 mm + rms e_f / (2 % of the mean
f_d); a diverged run or a lost contact costs infinity. c starts on :data:`FIRST` and the
range grows by factors of 2 (down to :data:`LOWEST`, up to :data:`HIGHEST`) while the
best c is on its edge, so that the best c is bracketed: the cost rises (or the loop
diverges, the sampling limit) on both sides of it, or the table says it is not. Among the
costs within 10 % of the best the c nearest the rule c = 1 is kept (leaving the VSC's
bandwidth must buy more than 10 %). Each run is appended to ``tuning_runs.jsonl`` (a
rerun resumes); writes ``tuning.json`` next to this file and prints the Markdown table of
docs/comparison.md and the TOML lines the built-in scenarios carry
(``[controller.osc] scale = c``; ``--write`` puts them there). Arm scenarios start
moving at t = 0.5-1 s: search them with ``--duration 1.5`` (the UMS-2 ones move from
t = 0: ``--duration 0.6``).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import BASELINES, GAIN_TABLE, HERE, run

from vsc_force.exceptions import VscForceError
from vsc_force.scenarios.schema import builtin_dir

FIRST = (1.0, 4.0, 16.0, 32.0)
LOWEST, HIGHEST = 1.0 / 32, 256.0
KEEP_WITHIN = 1.10
RUNS = HERE / "tuning_runs.jsonl"
ORDER = ("ums2_paper", "ums2_paper_reaching", "ums2_realistic", "panda_tilted_plane",
         "ur5_sphere", "kinova_plane", "panda_groove", "ur5_ellipsoid", "panda_realistic")
"""The default scenarios, in the order searched (the planar robot first: it is cheap)."""


def evaluate(job):
    """One candidate on the nominal world: (job, cost, summary numbers)."""
    name, kind, c, duration = job
    try:
        s = run(name, kind, [f"controller.{GAIN_TABLE[kind]}.scale={c}"], nominal=True,
                duration=duration)
    except VscForceError as err:
        return job, math.inf, {"error": str(err).splitlines()[0]}
    cost = (s["rms_position_error"] / 1e-3
            + s["rms_force_error"] / (0.02 * s["mean_desired_force"]))
    if s["contact_lost"] or not math.isfinite(cost):
        cost = math.inf
    keep = {k: s[k] for k in ("max_abs_position_error", "rms_position_error", "rms_force_error",
                              "mean_desired_force", "contact_lost",
                              "torque_saturated_fraction", "max_torque_ratio")}
    return job, cost, keep


def kept_scale(costs: dict[float, float]) -> tuple[float, bool]:
    """(the kept c, whether the best c is inside the range).

    Kept: among the c whose cost is within KEEP_WITHIN of the best, the one nearest the
    rule c = 1 (in log c): leaving the VSC's bandwidth must buy more than 10 %.
    """
    best_c = min(costs, key=costs.get)
    best = costs[best_c]
    near = [c for c, v in costs.items() if v <= best * KEEP_WITHIN]
    kept = min(near, key=lambda c: (abs(math.log(c)), c))
    return kept, min(costs) < best_c < max(costs)


def next_scales(costs: dict[float, float]) -> list[float]:
    """The scales to add: one step past an edge that holds the best cost."""
    if not costs:
        return list(FIRST)
    best_c = min(costs, key=costs.get)
    if math.isinf(costs[best_c]):
        return [c for c in (min(costs) / 2,) if c >= LOWEST]
    if best_c == max(costs) and 2 * best_c <= HIGHEST:
        return [2 * best_c]
    if best_c == min(costs) and best_c / 2 >= LOWEST:
        return [best_c / 2]
    return []


def load_runs(duration: float) -> dict:
    """The finished runs of this duration: {(name, kind): {c: (cost, numbers)}}."""
    done: dict = {}
    if RUNS.is_file():
        for line in RUNS.read_text().splitlines():
            r = json.loads(line)
            if r["duration"] == duration:
                cost = math.inf if r["cost"] is None else r["cost"]
                done.setdefault((r["name"], r["kind"]), {})[r["scale"]] = (cost, r["run"])
    return done


def search(pool, name: str, duration: float, done: dict) -> None:
    """Grow the range of c for both kinds of one scenario until the best is bracketed."""
    while True:
        jobs = [(name, k, c, duration) for k in BASELINES
                for c in next_scales({c: v[0] for c, v in done.get((name, k), {}).items()})]
        if not jobs:
            return
        for (n, kind, c, d), cost, numbers in pool.imap_unordered(evaluate, jobs):
            done.setdefault((n, kind), {})[c] = (cost, numbers)
            with RUNS.open("a") as fh:
                fh.write(json.dumps({"name": n, "kind": kind, "scale": c, "duration": d,
                                     "cost": None if math.isinf(cost) else cost,
                                     "run": numbers}) + "\n")


def write_tomls(tuning: dict) -> None:
    """Put each scenario's kept scales at the end of its built-in TOML (replacing them)."""
    for name, t in tuning.items():
        path = builtin_dir() / f"{name}.toml"
        text = re.sub(r"\n# Baseline gains \(tuned.*\Z", "\n", path.read_text(), flags=re.S)
        path.write_text(
            text.rstrip("\n") + "\n\n# Baseline gains (tuned on the nominal world, "
            "docs/comparison.md; scale 1 = the default rule,\n# the VSC's bandwidth). Read "
            "only by controller.kind = osc_force / impedance.\n[controller.osc]\nscale = "
            f"{t['osc_force']['kept_scale']!r}\n\n[controller.impedance]\nscale = "
            f"{t['impedance']['kept_scale']!r}\n")


def main(argv=None) -> int:
    """Run the search, write tuning.json, print the table and the TOML lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.6)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--scenarios", nargs="*", default=None)
    parser.add_argument("--write", action="store_true",
                        help="write the kept scales into the built-in scenario TOMLs")
    args = parser.parse_args(argv)
    names = args.scenarios or ORDER
    done = load_runs(args.duration)
    with Pool(args.jobs) as pool:
        for name in names:  # one scenario at a time: a stopped search leaves whole ones
            search(pool, name, args.duration, done)
    scales = sorted({c for n in names for k in BASELINES for c in done[(n, k)]})
    tuning: dict = {}
    print("| scenario | kind | " + " | ".join(f"c = {c:g}" for c in scales)
          + " | kept c | best inside the range |")
    print("|---|---|" + "---|" * (len(scales) + 2))
    for name in names:
        for kind in BASELINES:
            runs = done[(name, kind)]
            costs = {c: v[0] for c, v in runs.items()}
            kept, inside = kept_scale(costs)
            tuning.setdefault(name, {})[kind] = {
                "kept_scale": kept, "best_inside": inside, "duration": args.duration,
                "costs": {f"{c:g}": (None if math.isinf(v) else v)
                          for c, v in sorted(costs.items())},
                "runs": {f"{c:g}": runs[c][1] for c in sorted(runs)}}
            cells = " | ".join("-" if c not in costs else
                               "diverged" if math.isinf(costs[c]) else f"{costs[c]:.3g}"
                               for c in scales)
            print(f"| {name} | {kind} | {cells} | {kept:g} | {'yes' if inside else 'no'} |")
    print()
    for name in names:
        print(f"# {name}.toml")
        for kind in BASELINES:
            print(f"[controller.{GAIN_TABLE[kind]}]\nscale = {tuning[name][kind]['kept_scale']:g}")
    path = HERE / "tuning.json"
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged.update(tuning)   # a run over some scenarios keeps the others' entries
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    if args.write:
        write_tomls(tuning)
    return 0


if __name__ == "__main__":
    sys.exit(main())
