"""The four controllers side by side on every built-in scenario and engine (docs/comparison.md).

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/comparison/compare.py [--jobs 2] [--duration SECONDS]

Runs ``vsc``, ``nominal`` (the VSC law with ε = 0), ``osc_force`` and ``impedance`` (with
the tuned scale c their scenario's TOML carries) and the two baselines on the default rule
(c = 1, the VSC's bandwidth: rows ``osc_force c=1``, ``impedance c=1``) on each built-in
scenario's own, uncertain world for its full duration, on the rigid plant and on MuJoCo
(``plant.mujoco.friction = "explicit"``; the four tuned kinds), writes ``comparison.json``
next to this file and prints the Markdown tables of docs/comparison.md and, for the arm
scenarios, the rows of docs/arms.md's first table. Each run is appended to
``comparison_runs.jsonl`` with the tuned scale it ran with (a rerun resumes and reruns a
tuned row whose TOML scale has changed; ``--rows`` runs a part of the table).
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import BASELINES, GAIN_TABLE, HERE, KEYS, KINDS, rule_overrides, run

sys.path.insert(0, str(HERE.parent / "arms"))
from make_arms import SCENARIOS as ARMS
from make_arms import natural_errors

from vsc_force.exceptions import VscForceError
from vsc_force.scenarios.schema import Scenario, builtin_names

ROWS = {**{k: (k, ()) for k in KINDS},
        **{f"{k} c=1": (k, tuple(rule_overrides(k))) for k in BASELINES}}
ENGINE_ROWS = {"rigid": tuple(ROWS), "mujoco": KINDS}
RUNS = HERE / "comparison_runs.jsonl"


def tuned_scale(name: str, row: str) -> float | None:
    """The scale c a tuned baseline row runs with (its scenario's TOML); None otherwise."""
    kind, overrides = ROWS[row]
    if kind not in GAIN_TABLE or overrides:
        return None
    return Scenario.load(name).data["controller"].get(GAIN_TABLE[kind], {}).get("scale", 1.0)


def evaluate(job):
    """One run on the scenario's own world: (job, summary numbers or the error)."""
    name, row, engine, duration = job
    kind, overrides = ROWS[row]
    hook = natural_errors if name in ARMS else None
    try:
        s = run(name, kind, overrides, duration=duration, engine=engine, natural=hook)
    except VscForceError as err:
        return job, {"error": str(err).splitlines()[0]}
    return job, {k: s.get(k) for k in (*KEYS, "max_abs_force_error", "min_force",
                                       "tool_max", "angle_max")}


def arms_row(name: str, row: str, s: dict) -> str:
    """One row of docs/arms.md's first table."""
    return (f"| {name} | {row} | {1e3 * s['max_abs_position_error']:.3f} | "
            f"{1e3 * s['rms_position_error']:.3f} | {1e3 * s['tool_max']:.3f} | "
            f"{1e3 * s['angle_max']:.2f} | {s['max_abs_force_error']:.3f} | "
            f"{s['rms_force_error']:.3f} | {s['min_force']:.2f} | {s['contact_lost']} |")


def table_row(name: str, row: str, s: dict) -> str:
    """One Markdown row."""
    if "error" in s:
        return f"| {name} | {row} | diverged: {s['error']} | | | | | | |"
    return (f"| {name} | {row} | {1e3 * s['max_abs_position_error']:.3f} | "
            f"{1e3 * s['rms_position_error']:.3f} | {s['rms_force_error']:.3f} | "
            f"{100 * s['rms_force_error'] / s['mean_desired_force']:.1f} % | "
            f"{'yes' if s['contact_lost'] else 'no'} | "
            f"{100 * s['torque_saturated_fraction']:.1f} % | {s['max_torque_ratio']:.2f} |")


HEAD = ("| scenario | controller | max abs e_p [mm] | rms e_p [mm] | rms e_f [N] | "
        "rms e_f / mean f_d | contact lost | samples at a torque limit | max abs τ / limit |\n"
        "|---|---|---|---|---|---|---|---|---|")


def main(argv=None) -> int:
    """Run every scenario with every kind on both engines, write comparison.json, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--engines", nargs="*", default=list(ENGINE_ROWS))
    parser.add_argument("--scenarios", nargs="*", default=None)
    parser.add_argument("--rows", nargs="*", default=list(ROWS))
    parser.add_argument("--table-only", action="store_true",
                        help="run nothing: print the finished runs")
    args = parser.parse_args(argv)
    # The [approach] scenarios start in free space: only vsc and nominal have a law there.
    names = args.scenarios or [n for n in builtin_names() if not n.endswith("_approach")]
    done = {}
    if RUNS.is_file():
        for line in RUNS.read_text().splitlines():
            r = json.loads(line)
            job = tuple(r["job"])
            if r.get("scale") == tuned_scale(job[0], job[1]):   # else the TOML's c changed
                done[job] = r["summary"]
    jobs = [(n, r, e, args.duration) for e in args.engines for n in names
            for r in ENGINE_ROWS[e] if r in args.rows and (n, r, e, args.duration) not in done]
    if args.table_only:
        jobs = []
    with Pool(args.jobs) as pool:
        for job, s in pool.imap_unordered(evaluate, jobs):
            done[job] = s
            with RUNS.open("a") as fh:
                fh.write(json.dumps({"job": list(job), "scale": tuned_scale(job[0], job[1]),
                                     "summary": s}) + "\n")
    table: dict = {}
    for engine in args.engines:
        print(f"\n**{engine}**\n\n{HEAD}")
        for name in names:
            for row in ENGINE_ROWS[engine]:
                s = done.get((name, row, engine, args.duration))
                if s is not None:
                    table.setdefault(engine, {}).setdefault(name, {})[row] = s
                    print(table_row(name, row, s))
    print("\n**docs/arms.md** (rigid)\n")
    for name in ARMS:
        for row in ROWS:
            s = table.get("rigid", {}).get(name, {}).get(row)
            if s is not None and "error" not in s:
                print(arms_row(name, row, s))
    path = HERE / "comparison.json"  # merged: an engine or scenario not run now is kept
    merged = json.loads(path.read_text()) if path.is_file() else {}
    for engine, rows in table.items():
        merged.setdefault(engine, {}).update(rows)
    path.write_text(json.dumps(merged, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
