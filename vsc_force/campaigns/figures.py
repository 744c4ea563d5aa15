"""The campaign's figures (PNG, matplotlib: the extra ``plot``).

``metrics_vs_parameters.png``: each metric against each parameter, passing runs blue,
failing red; ``histograms.png``: each metric's histogram; ``pass_fail_map.png``: pass/fail
over the two parameters that matter most, those whose values are most rank-correlated
(|Spearman ρ|) with the badness.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from .sampling import Parameter
from .search import CAP
from .summary import Acceptance, badness, passes

PLOTTED = (("max_position_error", "max |e_p| after reaching [mm]", 1e3),
           ("rms_force_error_ratio", "rms e_f / mean f_d [%]", 100.0),
           ("min_force", "min force [N]", 1.0),
           ("wall_time", "wall time [s]", 1.0))


def importance(rows: Sequence[dict], params: Sequence[Parameter],
               acceptance: Acceptance) -> list[float]:
    """|Spearman ρ| between each parameter and the (capped) badness (0 when undefined)."""
    bad = np.array([min(badness(r, acceptance), CAP) for r in rows])
    out = []
    for j, p in enumerate(params):
        x = np.array([r["values"][j] for r in rows])
        if p.hi <= p.lo or np.ptp(bad) == 0 or len(rows) < 3:
            out.append(0.0)
            continue
        rho = spearmanr(x, bad).statistic
        out.append(0.0 if not math.isfinite(rho) else abs(float(rho)))
    return out


def write_figures(root: Path, rows: Sequence[dict], params: Sequence[Parameter],
                  acceptance: Acceptance) -> list[str]:
    """Write the three figures into ``root/figures``; their file names (none w/o matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    if not rows:
        return []
    folder = root / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    ok = np.array([passes(r, acceptance) for r in rows])
    colour = np.where(ok, "tab:blue", "tab:red")
    values = np.array([r["values"] for r in rows], dtype=float)

    def metric(key, scale):
        return np.array([np.nan if r.get(key) is None else float(r[key]) * scale
                         for r in rows])

    names = []
    fig, axes = plt.subplots(len(PLOTTED), len(params), squeeze=False,
                             figsize=(3.0 * len(params), 2.4 * len(PLOTTED)))
    for i, (key, label, scale) in enumerate(PLOTTED):
        y = metric(key, scale)
        for j, p in enumerate(params):
            ax = axes[i][j]
            ax.scatter(values[:, j], y, s=6, c=colour, linewidths=0)
            if i == len(PLOTTED) - 1:
                ax.set_xlabel(p.path)
            if j == 0:
                ax.set_ylabel(label)
    fig.suptitle(f"{len(rows)} worlds: pass (blue), fail (red)")
    fig.tight_layout()
    fig.savefig(folder / "metrics_vs_parameters.png", dpi=90)
    plt.close(fig)
    names.append("figures/metrics_vs_parameters.png")

    fig, axes = plt.subplots(1, len(PLOTTED), figsize=(3.2 * len(PLOTTED), 2.8))
    for ax, (key, label, scale) in zip(axes, PLOTTED, strict=True):
        y = metric(key, scale)
        y = y[np.isfinite(y)]
        if y.size:
            ax.hist(y, bins=30, color="tab:gray")
        ax.set_xlabel(label)
    axes[0].set_ylabel("runs")
    fig.tight_layout()
    fig.savefig(folder / "histograms.png", dpi=90)
    plt.close(fig)
    names.append("figures/histograms.png")

    if len(params) >= 2:
        rank = np.argsort(importance(rows, params, acceptance))[::-1]
        a, b = int(rank[0]), int(rank[1])
        fig, ax = plt.subplots(figsize=(5.0, 4.2))
        ax.scatter(values[ok, a], values[ok, b], s=10, c="tab:blue", label="pass")
        ax.scatter(values[~ok, a], values[~ok, b], s=14, c="tab:red", marker="x",
                   label="fail")
        ax.set_xlabel(params[a].path)
        ax.set_ylabel(params[b].path)
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"pass {int(ok.sum())}/{len(rows)}")
        fig.tight_layout()
        fig.savefig(folder / "pass_fail_map.png", dpi=90)
        plt.close(fig)
        names.append("figures/pass_fail_map.png")
    return names
