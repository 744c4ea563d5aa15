"""Campaign pass rates of the four controllers over the same worlds (docs/comparison.md).

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/comparison/campaigns.py [--samples 32] [--workers 2]
        [--scenarios ums2_paper panda_tilted_plane] [--kinds vsc ...] [--duration SECONDS]
        [--folder TEMPLATE] [--table-only]

For each scenario and each kind (``vsc``, ``nominal``, ``osc_force``, ``impedance``, the
baselines with their scenario's tuned scale c) one ``vf.sweep`` with ``seed = 0``: the same
Sobol worlds of the scenario's ``[uncertainty]`` box for every kind, judged by the
scenario's ``[acceptance]`` (max |e_p|, rms e_f / mean f_d, contact kept). The campaign
folder of a scenario and kind is ``--folder`` (default ``campaigns/comparison/{name}-{kind}``;
``{short}`` is the name's first word, e.g. ``/work/camp/{short}_{kind}``). With
``--table-only`` nothing is run: the table is read from the folders' first ``--samples``
worlds (sample indices 0..N-1, the same worlds in every folder of a seed, also when a
folder holds a larger campaign, e.g. one made by ``vsc-force sweep``). Writes
``campaigns.json`` next to this file and prints the Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import HERE, KINDS

from vsc_force.campaigns.campaign import sweep
from vsc_force.campaigns.executors import make_executor
from vsc_force.campaigns.folders import read_campaign, verdict
from vsc_force.campaigns.summary import Acceptance
from vsc_force.scenarios.schema import Scenario

DEFAULT = ("ums2_paper", "panda_tilted_plane")


def main(argv=None) -> int:
    """Run (or read) the campaigns, write campaigns.json, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scenarios", nargs="*", default=list(DEFAULT))
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--folder", default="campaigns/comparison/{name}-{kind}")
    parser.add_argument("--kinds", nargs="*", default=list(KINDS))
    parser.add_argument("--table-only", action="store_true",
                        help="run nothing: read the folders' first --samples worlds")
    args = parser.parse_args(argv)
    extra = [] if args.duration is None else [f"duration={args.duration}"]
    table: dict = {}
    executor = None if args.table_only else make_executor(args.workers, None)
    try:
        for name in args.scenarios:
            acceptance = Acceptance.of(Scenario.load(name).data)
            for kind in args.kinds:
                folder = Path(args.folder.format(name=name, short=name.split("_")[0],
                                                 kind=kind))
                if executor is not None:
                    sweep(name, args.samples, seed=0,
                          overrides=[f"controller.kind={kind}", *extra], out=folder,
                          figures=False, resume=True, executor=executor)
                campaign = read_campaign(folder, args.samples)
                manifest = campaign.manifest
                if manifest["seed"] != 0 or manifest["scenario"] != name:
                    raise SystemExit(f"{folder}: not a seed-0 campaign of {name}")
                table.setdefault(name, {})[kind] = {
                    **verdict(campaign.rows, acceptance),
                    "folder": str(folder), "overrides": manifest["overrides"],
                    "acceptance": vars(acceptance)}
    finally:
        if executor is not None:
            executor.close()
    print("| scenario | controller | worlds | pass rate | 95 % interval | contact lost | "
          "worst max abs e_p [mm] | worst rms e_f / mean f_d |")
    print("|---|---|---|---|---|---|---|---|")
    for name, kinds in table.items():
        for kind, s in kinds.items():
            lo, hi = s["pass_rate_interval_95"]
            ep = s["max_position_error_max"]
            ef = s["rms_force_error_ratio_max"]
            rate = "-" if s["pass_rate"] is None else f"{100 * s['pass_rate']:.1f} %"
            print(f"| {name} | {kind} | {s['runs']} | {rate} | "
                  f"{100 * lo:.1f}-{100 * hi:.1f} % | {s['contact_lost']} | "
                  f"{'-' if ep is None else f'{1e3 * ep:.2f}'} | "
                  f"{'-' if ef is None else f'{100 * ef:.1f} %'} |")
    path = HERE / "campaigns.json"
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged = {n: k for n, k in merged.items() if "folder" in next(iter(k.values()), {})}
    merged.update(table)   # a scenario's entry is replaced whole; the others are kept
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
