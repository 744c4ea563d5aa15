"""The frontier's verdicts and files.

Pass rates with their intervals, the frontier s*, and ``frontier.json``,
``frontier.parquet`` and ``frontier.png``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..scenarios.results import json_safe
from ..scenarios.schema import Scenario
from .runner import ScenarioSource
from .sampling import Parameter
from .summary import Acceptance, badness, clopper_pearson, describe_run, passes

FRONTIER_LEVEL = 0.90
"""A scale is survived when the 95 % interval's lower end of its pass rate is at least this."""


def frontier_scale(rates: Sequence[tuple[float, float]], level: float = FRONTIER_LEVEL
                   ) -> float | None:
    """s*: the largest scale of a run of survived scales from the smallest.

    Args:
        rates: (scale, lower end of the 95 % interval) in increasing scale.
        level: The lower end a survived scale needs.

    Returns:
        s*, or None when the smallest scale is not survived.
    """
    best = None
    for scale, lower in sorted(rates):
        if lower < level:
            break
        best = scale
    return best


def pass_rates(levels: Mapping[float, Mapping], kind: str, gains: str,
               acceptance: Acceptance) -> list[tuple[float, float]]:
    """(scale, lower end of the 95 % interval of the pass rate) of a kind and gain set."""
    out = []
    for s, level in levels.items():
        rows = level["rows"].get(f"{kind}.{gains}", [])
        k = sum(passes(r, acceptance) for r in rows)
        out.append((s, clopper_pearson(k, len(rows))[0]))
    return sorted(out)


def scale_summary(rows: Sequence[Mapping], params: Sequence[Parameter], spec: str,
                  acceptance: Acceptance) -> dict:
    """Pass rate, its 95 % interval, statuses and the worst world of one kind at one scale."""
    n = len(rows)
    k = sum(passes(r, acceptance) for r in rows)
    lo, hi = clopper_pearson(k, n)
    statuses = {"ok": 0, "lost": 0, "diverged": 0, "timeout": 0, "error": 0}
    for r in rows:
        status = r["status"]
        if status == "ok" and r.get("contact_lost"):
            status = "lost"
        statuses[status] = statuses.get(status, 0) + 1
    worst = max(rows, key=lambda r: (badness(r, acceptance), -r["index"])) if rows else None
    return {"runs": n, "passed": int(k), "pass_rate": k / n if n else None,
            "interval_95": [lo, hi], "statuses": statuses,
            "worst": None if worst is None else describe_run(
                worst, params, spec, worst["replay_overrides"], acceptance)}


def write_frontier(root: Path, source: ScenarioSource, base: Scenario,
                   levels: Mapping[float, Mapping], kinds: Sequence[str],
                   gain_sets: Sequence[str], params: Sequence[Parameter],
                   acceptance: Acceptance, *, samples: int, seed: int, elapsed: float,
                   executor, figures: bool, not_tuned: Sequence[str] = ()) -> dict:
    """Write the frontier's files into ``root``; return the ``frontier.json`` document."""
    scales = sorted(levels)
    gamma_limit = next((s for s in scales if not levels[s]["gamma_ok"]), None)
    table = {}
    for kind in kinds:
        for gains in gain_sets:
            if gains == "tuned" and kind in not_tuned:
                continue
            key = f"{kind}.{gains}"
            per = []
            for s in scales:
                rows = levels[s]["rows"].get(key)
                if rows is None:
                    continue  # not run: above the first scale this set did not survive
                per.append({"scale": s, **scale_summary(rows, params, source.spec,
                                                        acceptance),
                            "beyond_gamma": kind == "vsc" and not levels[s]["gamma_ok"]})
            star = frontier_scale(pass_rates(levels, kind, gains, acceptance))
            table[key] = {"kind": kind, "gains": gains, "frontier": star, "scales": per}
    document = json_safe({
        "scenario": source.spec, "name": base.name, "overrides": list(base.overrides),
        "samples": samples, "seed": seed, "acceptance": acceptance.__dict__,
        "frontier_level": FRONTIER_LEVEL,
        "rule": "s* = the largest scale, of the survived scales from the smallest, whose "
                "95 % Clopper-Pearson lower end of the pass rate is >= 90 %",
        "scales": [{"scale": s, "gamma": levels[s]["gamma"],
                    "vsc_bounds_from_scale": levels[s].get("fallback_scale", s),
                    "gamma_ok": levels[s]["gamma_ok"], "bounds": levels[s]["bounds"],
                    "bounds_error": levels[s]["bounds_error"],
                    "box": [{"path": p.path, "nominal": p.nominal, "lo": p.lo, "hi": p.hi}
                            for p in levels[s]["box"]]} for s in scales],
        "gamma_limit_scale": gamma_limit,
        "not_tuned": list(not_tuned),
        "table": table,
        "executor": executor.name, "workers": executor.workers, "wall_time": elapsed,
    })
    tmp = root / ".frontier.json.tmp"
    tmp.write_text(json.dumps(document, indent=2) + "\n")
    os.replace(tmp, root / "frontier.json")
    for name in ("runs.parquet", "runs.csv"):
        if (root / name).is_file():
            shutil.copyfile(root / name, root / name.replace("runs", "frontier"))
    if figures:
        with contextlib.suppress(ImportError):  # matplotlib is the extra 'plot'
            plot_frontier(root / "frontier.png", document)
    return document


def plot_frontier(path: Path, document: Mapping) -> None:
    """Pass rate against scale, one line per kind and gain set, intervals as bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    kinds = sorted({v["kind"] for v in document["table"].values()})
    entries = list(document["table"].values())
    markers = "osD^v"
    for i, entry in enumerate(entries):
        color = f"C{kinds.index(entry['kind'])}"
        style = "-" if entry["gains"] == "tuned" else ":"
        shift = 1.0 + 0.012 * (i - (len(entries) - 1) / 2)  # overlapping lines stay visible
        xs = [p["scale"] * shift for p in entry["scales"]]
        ys = [p["pass_rate"] for p in entry["scales"]]
        lo = [p["interval_95"][0] for p in entry["scales"]]
        hi = [p["interval_95"][1] for p in entry["scales"]]
        star = entry["frontier"]
        label = f"{entry['kind']} ({entry['gains']} gains), s* = " + (
            "none" if star is None else f"{star:g}")
        ax.plot(xs, ys, style, marker=markers[kinds.index(entry["kind"]) % len(markers)],
                color=color, label=label, alpha=0.85)
        ax.fill_between(xs, lo, hi, color=color, alpha=0.12 if entry["gains"] == "tuned"
                        else 0.06)
    if document["gamma_limit_scale"] is not None:
        ax.axvline(document["gamma_limit_scale"], color="k", ls="--", lw=1)
        ax.text(document["gamma_limit_scale"], 0.02, " γ ≥ 1 (Eq. 20)", fontsize=8)
    ax.axhline(document["frontier_level"], color="grey", lw=0.8)
    ax.set_xlabel("box scale s (half-widths × s about the nominal point; lines offset "
                  "slightly to stay visible)")
    ax.set_ylabel("pass rate (95 % Clopper-Pearson band)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"vsc-force frontier {document['name']}: {document['samples']} worlds per "
                 "scale and kind")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
