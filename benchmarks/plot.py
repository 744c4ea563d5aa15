"""Plot step time against nv from ``vsc-force bench --json`` (python benchmarks/plot.py).

``python benchmarks/plot.py BENCH.json OUT.png``: log-log axes; the generated chains as
lines (the Pinocchio floor, the three calls of the compiled step, the compiled
step, the numpy step) with their fitted exponents, the arms as labelled points, and
dotted nv¹ and nv² guides through the compiled step at nv = 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

SERIES = (("step_numpy_us", "numpy step", "tab:red", "s"),
          ("step_us", "compiled step", "tab:blue", "o"),
          ("floor_us", "floor (the 6 Pinocchio calls of one step)", "tab:gray", "^"),
          ("floor_min_us", "3 Pinocchio calls of the compiled step", "tab:green", "v"))


def plot(doc: dict, out: Path) -> None:
    rows = [r for r in doc["robots"] if r.get("nv")]
    chains = sorted((r for r in rows if r["robot"].startswith("chain")), key=lambda r: r["nv"])
    arms = [r for r in rows if not r["robot"].startswith("chain")]
    fig, ax = plt.subplots(figsize=(7.5, 6.0), dpi=130)
    fit = doc.get("fit", {})
    for key, label, color, marker in SERIES:
        if chains and all(r[key] is not None for r in chains):
            nv = [r["nv"] for r in chains]
            p = fit.get(f"{key}_exponent")
            suffix = f" (chains: nv^{p:.2f})" if p is not None else ""
            ax.plot(nv, [r[key] for r in chains], marker=marker, color=color,
                    label=label + suffix)
        for r in arms:
            if r[key] is not None:
                ax.plot(r["nv"], r[key], marker=marker, color=color, linestyle="none",
                        markerfacecolor="white", markersize=8)
    seen: dict[int, int] = {}
    for r in arms:
        if r["step_us"] is not None:
            k = seen[r["nv"]] = seen.get(r["nv"], -1) + 1  # stack labels of equal nv
            ax.annotate(r["robot"], (r["nv"], r["step_us"]), textcoords="offset points",
                        xytext=(-8, 8 + 10 * k), ha="right", fontsize=8, color="tab:blue")
    if chains:
        x = np.array([2.0, 32.0])
        y0 = chains[0]["step_us"]
        for power, style in ((1, ":"), (2, "--")):
            ax.plot(x, y0 * (x / 2.0) ** power, color="black", linestyle=style, linewidth=0.8,
                    label=f"nv^{power} guide")
    ax.axhline(1000.0, color="tab:red", linewidth=0.6, alpha=0.4)
    ax.text(2.05, 1000.0 * 1.08, "1 kHz period (1000 µs)", fontsize=8, color="tab:red",
            alpha=0.7)
    ax.set_xscale("log", base=2)
    ax.set_xticks([2, 4, 6, 8, 16, 32], labels=["2", "4", "6", "8", "16", "32"])
    ax.set_yscale("log")
    ax.set_xlabel("nv (degrees of freedom); open markers: the arms' scenarios")
    ax.set_ylabel("time per controller step [µs]")
    machine = doc.get("machine", {})
    ax.set_title(f"VSC controller step against nv — {machine.get('cpu', '')}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
              frameon=False)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print(f"wrote {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", type=Path)
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    plot(json.loads(args.json.read_text()), args.out)


if __name__ == "__main__":
    main()
