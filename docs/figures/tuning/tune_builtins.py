"""Tune every kind on the built-in scenarios with `vsc-force tune` and store the gains.

    python docs/figures/tuning/tune_builtins.py [--scenarios NAME ...] [--kinds KIND ...]
        [--workers 2] [--write]

Each scenario is tuned by :func:`vsc_force.campaigns.tuning.tune` with the settings below
(the same for every scenario and kind). ``--write`` stores the tuned tables as
``[controller.tuned.KIND]`` in the built-in TOML files (selected with
``--set controller.gains=tuned``) and the tunings' results in ``tuned.json`` beside this
script, which docs/tuning.md and docs/comparison.md are written from.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vsc_force.campaigns.tuning import tune
from vsc_force.scenarios.gains import TUNABLE_KINDS
from vsc_force.scenarios.schema import builtin_dir
from vsc_force.scenarios.toml_writer import replace_tables

HERE = Path(__file__).resolve().parent
IN_CONTACT = ("ums2_paper", "ums2_paper_reaching", "ums2_realistic", "panda_tilted_plane",
              "panda_groove", "panda_realistic", "ur5_sphere", "ur5_ellipsoid",
              "kinova_plane")
APPROACH = ("ums2_approach", "panda_approach")
SETTINGS = {"worlds": 4, "seed": 0, "candidates": 2}
"""The tuner's settings for every built-in scenario (also the slow test's)."""


def comment(kinds) -> str:
    """The comment line above the stored tables."""
    return (f"Tuned gains: vsc-force tune NAME --kind {' '.join(kinds)} --worlds "
            f"{SETTINGS['worlds']} --seed {SETTINGS['seed']} (docs/tuning.md).\n"
            "Selected with --set controller.gains=tuned; the gains above stay the default.")


def entry(doc: dict) -> dict:
    """A tuning's ``tuning.json`` document reduced to what the docs' tables read."""
    return {"settings": SETTINGS, "wall_time": doc["wall_time"], "bounds": doc["bounds"],
            "kinds": {k: {"tuned": v["tuned"], "reference": v["reference"],
                          "certificates": v["certificates"], "candidates": v["candidates"]}
                      for k, v in doc["kinds"].items()}}


def main() -> None:
    """Tune the scenarios asked for; with --write store their tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=[*IN_CONTACT, *APPROACH])
    ap.add_argument("--kinds", nargs="+", default=list(TUNABLE_KINDS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="tuning", help="folder of the tunings' runs")
    ap.add_argument("--write", action="store_true", help="store the tables in the TOMLs")
    ap.add_argument("--summary-only", action="store_true",
                    help="only rebuild tuned.json from the tunings' folders")
    args = ap.parse_args()
    summary_path = HERE / "tuned.json"
    if args.summary_only:  # tuned.json from the tunings' folders, nothing run
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
        for name in args.scenarios:
            path = Path(args.out) / name / "tuning.json"
            if path.is_file():
                new = entry(json.loads(path.read_text()))
                old = summary.get(name, {}).get("kinds", {})
                summary[name] = {**new, "kinds": {**old, **new["kinds"]}}
        summary_path.write_text(json.dumps(summary, indent=1) + "\n")
        return
    for name in args.scenarios:
        result = tune(name, args.kinds, workers=args.workers, out=Path(args.out) / name,
                      resume=True, **SETTINGS)
        doc = result.document
        tables = {f"controller.tuned.{k}": r.best.table
                  for k, r in result.results.items() if r.best is not None}
        line = ", ".join(f"{k} c={r.best.scale:.3g}" if r.best else f"{k} none"
                         for k, r in result.results.items())
        print(f"{name}: {line} ({doc['wall_time']:.0f} s)", flush=True)
        if args.write:
            path = builtin_dir() / f"{name}.toml"
            text = path.read_text(encoding="utf-8")
            path.write_text(replace_tables(text, tables, comment(args.kinds)),
                            encoding="utf-8")
            summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
            old = summary.get(name, {}).get("kinds", {})
            summary[name] = entry(doc)
            summary[name]["kinds"] = {**old, **summary[name]["kinds"]}
            summary_path.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
