"""Campaign pass rates of the four controllers over the same worlds (docs/comparison.md).

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/comparison/campaigns.py [--samples 32] [--workers 2]
        [--scenarios ums2_paper panda_tilted_plane] [--duration SECONDS]

For each scenario and each kind (``vsc``, ``nominal``, ``osc_force``, ``impedance``, the
baselines with their scenario's tuned scale c) one ``vf.sweep`` with ``seed = 0``: the same
Sobol worlds of the scenario's ``[uncertainty]`` box for every kind, judged by the
scenario's ``[acceptance]`` (max |e_p|, rms e_f / mean f_d, contact kept). Campaign folders
go to ``campaigns/comparison/NAME-KIND``; writes ``campaigns.json`` next to this file and
prints the Markdown table.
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

DEFAULT = ("ums2_paper", "panda_tilted_plane")


def main(argv=None) -> int:
    """Run the campaigns, write campaigns.json, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scenarios", nargs="*", default=list(DEFAULT))
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--out", default="campaigns/comparison")
    parser.add_argument("--kinds", nargs="*", default=list(KINDS))
    args = parser.parse_args(argv)
    extra = [] if args.duration is None else [f"duration={args.duration}"]
    table: dict = {}
    executor = make_executor(args.workers, None)
    try:
        for name in args.scenarios:
            for kind in args.kinds:
                c = sweep(name, args.samples, seed=0, overrides=[f"controller.kind={kind}",
                                                                 *extra],
                          out=Path(args.out) / f"{name}-{kind}", figures=False,
                          resume=True, executor=executor)
                s = c.summary
                table.setdefault(name, {})[kind] = {
                    k: s[k] for k in ("runs", "passed", "pass_rate", "pass_rate_interval_95",
                                      "statuses", "contact_lost", "max_position_error_max",
                                      "rms_force_error_ratio_max", "acceptance")}
    finally:
        executor.close()
    print("| scenario | controller | worlds | pass rate | 95 % interval | contact lost | "
          "worst max abs e_p [mm] | worst rms e_f / mean f_d |")
    print("|---|---|---|---|---|---|---|---|")
    for name, kinds in table.items():
        for kind, s in kinds.items():
            lo, hi = s["pass_rate_interval_95"]
            ep = s["max_position_error_max"]
            ef = s["rms_force_error_ratio_max"]
            print(f"| {name} | {kind} | {s['runs']} | {100 * s['pass_rate']:.0f} % | "
                  f"{100 * lo:.0f}-{100 * hi:.0f} % | {s['contact_lost']} | "
                  f"{'-' if ep is None else f'{1e3 * ep:.2f}'} | "
                  f"{'-' if ef is None else f'{100 * ef:.1f} %'} |")
    path = HERE / "campaigns.json"
    merged = json.loads(path.read_text()) if path.is_file() else {}
    for name, kinds in table.items():
        merged.setdefault(name, {}).update(kinds)
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
