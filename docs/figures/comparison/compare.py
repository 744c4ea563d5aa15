"""The four controllers side by side on every built-in scenario (docs/comparison.md).

Usage (from the repository root, after ``tune_baselines.py``)::

    PYTHONPATH=. python docs/figures/comparison/compare.py [--jobs 2] [--duration SECONDS]

Runs ``vsc``, ``nominal`` (the VSC law with ε = 0), ``osc_force`` and ``impedance`` (with
the gains ``tuned_gains.json`` kept) on each built-in scenario's own, uncertain world for
its full duration, writes ``comparison.json`` next to this file and prints the Markdown
table of docs/comparison.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import HERE, KINDS, run, tuned_overrides

from vsc_force.exceptions import VscForceError
from vsc_force.scenarios.schema import builtin_names


def evaluate(job):
    """One run on the scenario's own world: (job, summary numbers or the error)."""
    name, kind, duration = job
    try:
        s = run(name, kind, tuned_overrides(name, kind), duration=duration)
    except VscForceError as err:
        return job, {"error": str(err).splitlines()[0]}
    return job, {k: s[k] for k in ("max_abs_position_error", "rms_position_error",
                                   "rms_force_error", "max_abs_force_error",
                                   "mean_desired_force", "contact_lost", "max_abs_torque")}


def main(argv=None) -> int:
    """Run every scenario with every kind, write comparison.json, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    jobs = [(n, k, args.duration) for n in builtin_names() for k in KINDS]
    with Pool(args.jobs) as pool:
        results = pool.map(evaluate, jobs, chunksize=1)
    table: dict = {}
    print("| scenario | controller | max abs e_p [mm] | rms e_p [mm] | rms e_f [N] | "
          "rms e_f / mean f_d | max abs e_f [N] | contact lost |")
    print("|---|---|---|---|---|---|---|---|")
    for (name, kind, _), s in results:
        table.setdefault(name, {})[kind] = s
        if "error" in s:
            print(f"| {name} | {kind} | diverged: {s['error']} | | | | | |")
            continue
        print(f"| {name} | {kind} | {1e3 * s['max_abs_position_error']:.3f} | "
              f"{1e3 * s['rms_position_error']:.3f} | {s['rms_force_error']:.3f} | "
              f"{100 * s['rms_force_error'] / s['mean_desired_force']:.1f} % | "
              f"{s['max_abs_force_error']:.2f} | {s['contact_lost']} |")
    (HERE / "comparison.json").write_text(json.dumps(table, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
