"""Markdown rows of finished campaigns, side by side (the tables of docs/campaigns.md).

    python tools/campaign_report.py DIR [DIR ...] [--first N]

Each DIR is a ``vsc-force sweep`` folder. ``--first N`` restricts every campaign to its
sample worlds 0 .. N-1 (the same Sobol' worlds in campaigns of the same seed), with the
pass rate's Clopper-Pearson interval recomputed over them.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from vsc_force.campaigns.folders import read_campaign, verdict
from vsc_force.campaigns.summary import badness


def _fmt(x: float, scale: float = 1.0, digits: str = ".3g") -> str:
    return "n/a" if x is None or not math.isfinite(x) else format(scale * x, digits)


def main() -> None:
    """Print the rows of the folders given."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--first", type=int, default=None)
    args = ap.parse_args()
    print("| campaign | worlds | pass | 95 % interval | worst max \\|e_p\\| [mm] | "
          "worst rms e_f / mean f_d | min force [N] | contact lost | not finished | "
          "max torque saturation | wall time [s] |")
    print("|" + "---|" * 11)
    for folder in args.folders:
        campaign = read_campaign(folder, args.first)
        rows, acc = campaign.rows, campaign.acceptance
        v = verdict(rows, acc)
        n, k = v["runs"], v["passed"]
        lo, hi = v["pass_rate_interval_95"]
        worst = max(rows, key=lambda r: badness(r, acc))
        wall = campaign.summary["wall_time"] if args.first is None else math.fsum(
            r["wall_time"] for r in rows)
        print(f"| {folder.name} | {n} | {k}/{n} = {100 * k / n:.1f} % | "
              f"[{100 * lo:.1f} %, {100 * hi:.1f} %] | {_fmt(v['max_position_error_max'], 1e3)}"
              f" | {_fmt(v['rms_force_error_ratio_max'], 100, '.2f')} % | "
              f"{_fmt(v['min_force_min'], 1, '.2f')} | {v['contact_lost']} | "
              f"{n - v['statuses']['ok']} | "
              f"{_fmt(v['torque_saturation_max'], 100, '.1f')} % | "
              f"{wall:.0f}{'' if args.first is None else ' (sum of runs)'} |")
        print(f"<!-- {folder.name}: worst sample #{worst['index']}, badness "
              f"{badness(worst, acc):.4g} -->")


if __name__ == "__main__":
    main()
