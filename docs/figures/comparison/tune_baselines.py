"""Tune the baselines on each built-in scenario's nominal world; keep the best gains.

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/comparison/tune_baselines.py [--duration 1.5] [--jobs 2]

The search, per scenario and per kind (``osc_force``, ``impedance``), on the nominal world
(``Scenario.nominal_world``: plant = the controller's estimate, no friction, no
disturbance), over the first ``--duration`` seconds: the bandwidth ω of the default rule
(docs/comparison.md) scaled by c ∈ {1, 2, 4, 8} (c = 0.5 never won in a first search;
osc_force: motion ω and force k_I together; impedance: every axis).
Cost = rms e_p / 1 mm + rms e_f / (2 % of the mean
f_d); a diverged run costs infinity; among costs within 1 % of the best the lowest c is
kept (lower gains, less torque). Writes ``tuned_gains.json`` next to this file (read by
``compare.py``) and prints the Markdown table of docs/comparison.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import TUNED, run

from vsc_force.exceptions import VscForceError
from vsc_force.scenarios.schema import Scenario, builtin_names

SCALES = (1.0, 2.0, 4.0, 8.0)
BASELINES = ("osc_force", "impedance")


def candidate(name: str, kind: str, c: float) -> list[str]:
    """Overrides for bandwidth scale c (the default rule's ω times c)."""
    ctrl = Scenario.load(name).data["controller"]
    kp = ctrl["Kp"] if isinstance(ctrl["Kp"], list) else [ctrl["Kp"]]
    m = len(ctrl["surfaces"])
    one = not isinstance(ctrl["Kp"], list) or len(set(kp)) == 1   # one number serves all
    if kind == "osc_force":
        bandwidth = c * kp[0] if one else [c * k for k in kp]
        return [f"controller.osc.bandwidth={bandwidth}", f"controller.osc.force_ki={c * min(kp)}"]
    bandwidth = c * kp[0] if one else [c * min(kp)] * m + [c * k for k in kp]
    return [f"controller.impedance.bandwidth={bandwidth}"]


def evaluate(job):
    """One candidate on the nominal world: (job, overrides, cost, summary numbers)."""
    name, kind, c, duration = job
    overrides = candidate(name, kind, c)
    try:
        s = run(name, kind, overrides, nominal=True, duration=duration)
    except VscForceError as err:
        return job, overrides, float("inf"), {"error": str(err)}
    cost = (s["rms_position_error"] / 1e-3
            + s["rms_force_error"] / (0.02 * s["mean_desired_force"]))
    keep = {k: s[k] for k in ("max_abs_position_error", "rms_position_error", "rms_force_error",
                              "mean_desired_force", "contact_lost")}
    return job, overrides, cost, keep


def main(argv=None) -> int:
    """Run the search, write tuned_gains.json, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.5)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    jobs = [(n, k, c, args.duration) for n in builtin_names() for k in BASELINES
            for c in SCALES]
    with Pool(args.jobs) as pool:
        results = pool.map(evaluate, jobs, chunksize=1)
    tuned: dict = {}
    print("| scenario | kind | " + " | ".join(f"cost c = {c:g}" for c in SCALES)
          + " | kept c |")
    print("|---|---|" + "---|" * (len(SCALES) + 1))
    for name in builtin_names():
        for kind in BASELINES:
            rows = [r for r in results if r[0][0] == name and r[0][1] == kind]
            best = min(r[2] for r in rows)
            kept = next(r for r in rows if r[2] <= best * 1.01)
            tuned.setdefault(name, {})[kind] = {"scale": kept[0][2], "overrides": kept[1],
                                               "cost": kept[2], "nominal": kept[3]}
            costs = " | ".join(f"{r[2]:.3g}" for r in rows)
            print(f"| {name} | {kind} | {costs} | {kept[0][2]:g} |")
    TUNED.write_text(json.dumps(tuned, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
