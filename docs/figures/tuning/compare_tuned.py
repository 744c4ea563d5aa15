"""Every kind with its tuned and its own gains on every in-contact built-in scenario.

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/tuning/compare_tuned.py [--jobs 2]
        [--engines rigid mujoco] [--scenarios NAME ...] [--table-only]

Each built-in in-contact scenario runs, on its own uncertain world and for its full
duration, every kind with the scenario's own gains and every kind that has a
``[controller.tuned.KIND]`` table (written by ``tune_builtins.py``, i.e. ``vsc-force
tune``) with ``controller.gains = "tuned"``, on the rigid plant and on MuJoCo (explicit
friction). Writes
``comparison.json`` beside this file, prints the Markdown tables of docs/comparison.md
and the check of the tuned VSC against its own gains (3 times tighter max |e_p|, no worse
rms(f_true − f_d), torque saturation ≤ 5 %, contact kept).
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import Pool
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "comparison"))
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "arms"))

from common import run  # noqa: E402
from make_arms import SCENARIOS as ARMS  # noqa: E402
from make_arms import natural_errors  # noqa: E402
from tune_builtins import IN_CONTACT  # noqa: E402

from vsc_force.exceptions import VscForceError  # noqa: E402
from vsc_force.scenarios.gains import TUNABLE_KINDS  # noqa: E402
from vsc_force.scenarios.schema import Scenario  # noqa: E402

OUT = HERE / "comparison.json"
CAMPAIGNS = ("ums2_paper", "panda_tilted_plane", "ums2_realistic")
KEYS = ("max_abs_position_error", "max_abs_position_error_after_reaching",
        "rms_position_error", "rms_force_error", "rms_true_force_error",
        "rms_true_force_error_whole_run", "mean_desired_force", "contact_lost",
        "torque_saturation", "max_torque_ratio", "min_true_force", "tool_max", "angle_max")


def tuned_kinds(name: str) -> list[str]:
    """The kinds with a tuned table in a built-in scenario."""
    tuned = Scenario.load(name).data["controller"].get("tuned", {})
    return [k for k in TUNABLE_KINDS if k in tuned]


def evaluate(job):
    """One run: (job, the summary's numbers or the error)."""
    name, kind, gains, engine = job
    try:
        s = run(name, kind, [f"controller.gains={gains}"], engine=engine,
                natural=natural_errors if name in ARMS else None)
    except VscForceError as err:
        return job, {"error": " ".join(str(err).split())[:200]}
    return job, {k: s.get(k) for k in KEYS}


def _mm(x):
    return "n/a" if x is None else f"{1e3 * x:.3f}"


def _n(x, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def row(name: str, kind: str, gains: str, s: dict) -> str:
    """One Markdown row."""
    if "error" in s:
        return f"| {name} | {kind} | {gains} | failed: {s['error']} | | | | | |"
    sat = s.get("torque_saturation")
    ratio = s["rms_true_force_error"] / s["mean_desired_force"] \
        if s.get("rms_true_force_error") is not None else None
    return (f"| {name} | {kind} | {gains} | {_mm(s['max_abs_position_error_after_reaching'])} "
            f"| {_mm(s['rms_position_error'])} | "
            f"{_n(s.get('rms_true_force_error'))} | "
            f"{'n/a' if ratio is None else f'{100 * ratio:.2f} %'} | "
            f"{'yes' if s['contact_lost'] else 'no'} | "
            f"{'n/a' if sat is None else f'{100 * sat:.1f} %'} |")


HEAD = ("| scenario | controller | gains | max abs e_p after reaching [mm] | rms e_p [mm] | "
        "rms(f_true − f_d) after reaching [N] | ÷ mean f_d | contact lost | "
        "samples above a torque limit |\n|---|---|---|---|---|---|---|---|---|")


def check_vsc(table: dict) -> list[str]:
    """The tuned VSC against its own gains, per scenario (rigid plant)."""
    lines = ["| scenario | max e_p own → tuned [mm] | tighter by | rms e_f,true own → tuned [N] "
             "| saturation (tuned) | contact (tuned) | met |", "|---|---|---|---|---|---|---|"]
    for name, rows in table.get("rigid", {}).items():
        own, tuned = rows.get("vsc own"), rows.get("vsc tuned")
        if not own or not tuned or "error" in own or "error" in tuned:
            continue
        a, b = own["max_abs_position_error_after_reaching"], \
            tuned["max_abs_position_error_after_reaching"]
        fa, fb = own["rms_true_force_error"], tuned["rms_true_force_error"]
        sat = tuned.get("torque_saturation") or 0.0
        ok = (a is not None and b is not None and b * 3 <= a and fb <= fa * (1 + 1e-9)
              and sat <= 0.05 and not tuned["contact_lost"])
        lines.append(f"| {name} | {_mm(a)} → {_mm(b)} | "
                     f"{'n/a' if not b else f'{a / b:.1f}×'} | {fa:.3f} → {fb:.3f} | "
                     f"{100 * sat:.1f} % | {'lost' if tuned['contact_lost'] else 'kept'} | "
                     f"{'yes' if ok else 'no'} |")
    return lines


def main(argv=None) -> int:
    """Run the table's runs (resuming from comparison.json) and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--engines", nargs="+", default=["rigid", "mujoco"])
    ap.add_argument("--scenarios", nargs="+", default=list(IN_CONTACT))
    ap.add_argument("--table-only", action="store_true")
    ap.add_argument("--campaigns", nargs="*", default=list(CAMPAIGNS), metavar="NAME",
                    help="scenarios whose box is also run as a campaign of --samples "
                         "worlds, every tuned kind on the same worlds")
    ap.add_argument("--samples", type=int, default=64)
    args = ap.parse_args(argv)
    table = json.loads(OUT.read_text()) if OUT.is_file() else {}
    jobs = [(n, k, g, e) for e in args.engines for n in args.scenarios
            for k in TUNABLE_KINDS for g in ("tuned", "own")
            if (g == "own" or k in tuned_kinds(n))
            and f"{k} {g}" not in table.get(e, {}).get(n, {})]
    if not args.table_only and jobs:
        with Pool(args.jobs) as pool:
            for (n, k, g, e), s in pool.imap_unordered(evaluate, jobs):
                table.setdefault(e, {}).setdefault(n, {})[f"{k} {g}"] = s
                OUT.write_text(json.dumps(table, indent=1) + "\n")
    for engine in args.engines:
        print(f"\n**{engine}**\n\n{HEAD}")
        for name in args.scenarios:
            for key, s in table.get(engine, {}).get(name, {}).items():
                kind, gains = key.split()
                print(row(name, kind, gains, s))
    print("\n**docs/arms.md** (rigid)\n")
    print("| scenario | controller | gains | max abs e_p, all Psi [mm] | rms e_p [mm] | max tool "
          "position error [mm] | max angle error [mrad] | rms(f_true − f_d) [N] | "
          "contact lost |\n|---|---|---|---|---|---|---|---|---|")
    for name in ARMS:
        for key, s in table.get("rigid", {}).get(name, {}).items():
            if "error" in s:
                continue
            kind, gains = key.split()
            print(f"| {name} | {kind} | {gains} | {_mm(s['max_abs_position_error'])} | "
                  f"{_mm(s['rms_position_error'])} | {_mm(s.get('tool_max'))} | "
                  f"{_mm(s.get('angle_max'))} | {_n(s.get('rms_true_force_error'))} | "
                  f"{'yes' if s['contact_lost'] else 'no'} |")
    print("\n**tuned VSC against its own gains (rigid)**\n")
    print("\n".join(check_vsc(table)))
    print("\n**campaigns: the same worlds of each scenario's box for every kind "
          "(tuned gains)**\n")
    print("| scenario | controller | passed | 95 % interval | statuses | worst max e_p [mm] |"
          "\n|---|---|---|---|---|---|")
    for name in args.campaigns:
        doc = campaign(name, args.samples, args.jobs, args.table_only)
        if doc is None:
            continue
        for entry in doc["table"].values():
            p = entry["scales"][0]
            lo, hi = p["interval_95"]
            w = p["worst"] or {}
            print(f"| {name} | {entry['kind']} | {p['passed']}/{p['runs']} | "
                  f"{100 * lo:.1f}–{100 * hi:.1f} % | "
                  f"{', '.join(f'{k} {v}' for k, v in p['statuses'].items() if v)} | "
                  f"{_mm(w.get('max_position_error'))} |")
    return 0


def campaign(name: str, samples: int, workers: int, table_only: bool) -> dict | None:
    """Scale 1 of the frontier (the scenario's own box): every tuned kind, same worlds.

    Runs in ``frontier/NAME`` (resumed), the folder ``vsc-force frontier NAME`` uses.
    """
    folder = Path("frontier") / name
    path = folder / "frontier.json"
    if path.is_file():  # a frontier already run there: its scale 1
        doc = json.loads(path.read_text())
        doc["table"] = {k: {**v, "scales": [p for p in v["scales"] if p["scale"] == 1.0]}
                        for k, v in doc["table"].items() if k.endswith(".tuned")}
        done = {v["kind"] for v in doc["table"].values() if v["scales"]}
        if table_only or (done >= set(tuned_kinds(name)) and doc["samples"] >= samples):
            return doc
    if table_only:
        return None
    from vsc_force.campaigns.frontier import frontier

    return frontier(name, tuned_kinds(name), [1.0], samples=samples, workers=workers,
                    out=folder, resume=True, gain_sets=["tuned"], progress=False,
                    figures=False).document


if __name__ == "__main__":
    sys.exit(main())
