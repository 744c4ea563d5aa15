"""Markdown rows of finished campaigns, side by side (the tables of docs/campaigns.md).

    python tools/campaign_report.py DIR [DIR ...] [--first N]

Each DIR is a ``vsc-force sweep`` folder. ``--first N`` restricts every campaign to its
sample worlds 0 .. N-1 (the same Sobol' worlds in campaigns of the same seed), with the
pass rate's Clopper-Pearson interval recomputed over them.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from vsc_force.campaigns.store import CampaignStore
from vsc_force.campaigns.summary import Acceptance, badness, clopper_pearson, passes


def _rows(folder: Path, first: int | None) -> tuple[dict, list[dict]]:
    summary = json.loads((folder / "summary.json").read_text())
    rows = [r for r in CampaignStore(folder, ()).rows("sample")
            if first is None or r["index"] < first]
    return summary, rows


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
        summary, rows = _rows(folder, args.first)
        a = summary["acceptance"]
        acc = Acceptance(a["max_position_error"], a["max_rms_force_error_ratio"],
                         a["contact_kept"])
        n, k = len(rows), sum(passes(r, acc) for r in rows)
        lo, hi = clopper_pearson(k, n)
        ok = [r for r in rows if r["status"] == "ok"]
        ep = max((r["max_position_error"] for r in ok), default=math.nan)
        rf = max((r["rms_force_error_ratio"] for r in ok), default=math.nan)
        fmin = min((r["min_force"] for r in ok), default=math.nan)
        sat = [r["torque_saturation"] for r in ok
               if r.get("torque_saturation") is not None
               and math.isfinite(r["torque_saturation"])]
        worst = max(rows, key=lambda r: badness(r, acc))
        wall = summary["wall_time"] if args.first is None else math.fsum(
            r["wall_time"] for r in rows)
        print(f"| {folder.name} | {n} | {k}/{n} = {100 * k / n:.1f} % | "
              f"[{100 * lo:.1f} %, {100 * hi:.1f} %] | {_fmt(ep, 1e3)} | "
              f"{_fmt(rf, 100, '.2f')} % | {_fmt(fmin, 1, '.2f')} | "
              f"{sum(bool(r['contact_lost']) for r in rows)} | "
              f"{sum(r['status'] != 'ok' for r in rows)} | "
              f"{_fmt(max(sat, default=math.nan), 100, '.1f')} % | "
              f"{wall:.0f}{'' if args.first is None else ' (sum of runs)'} |")
        print(f"<!-- {folder.name}: worst sample #{worst['index']}, badness "
              f"{badness(worst, acc):.4g} -->")


if __name__ == "__main__":
    main()
