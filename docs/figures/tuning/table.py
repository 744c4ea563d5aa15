"""Print docs/tuning.md's table of what the tuner found, from tuned.json beside this file.

python docs/figures/tuning/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _mm(x):
    return "n/a" if x is None else f"{1e3 * x:.3f}"


def _n(x):
    return "n/a" if x is None else f"{x:.3f}"


def main() -> None:
    """Print one row per scenario and kind."""
    data = json.loads((HERE / "tuned.json").read_text())
    print("| scenario | kind | tuned c (ω [1/s]) | worst cost: tuned / c = 1 | worst max e_p "
          "[mm]: tuned / c = 1 | worst rms(f_true − f_d) [N]: tuned / c = 1 | γ, t_r bound "
          "(Eq. 26) |\n|---|---|---|---|---|---|---|")
    for name, entry in data.items():
        for kind, k in entry["kinds"].items():
            t, ref = k["tuned"], k["reference"]
            best = None if t is None else next(
                (c for c in k["candidates"] if c["scale"] == t["scale"]), None)

            def cost(x):
                return "fails" if x is None or x.get("worst_cost") is None \
                    else f"{x['worst_cost']:.3g}"

            def col(key, fmt, best=best, ref=ref):
                a = None if best is None else best.get(key)
                b = None if ref is None else ref.get(key)
                return f"{fmt(a)} / {fmt(b)}"

            cert = k.get("certificates") or {}
            certs = "" if not cert else (
                f"{cert['gamma']:.3g}, {cert['reaching_time_bound']:.3g} s"
                if cert.get("reaching_time_bound") is not None else f"{cert['gamma']:.3g}")
            scale = "none" if t is None else f"{t['scale']:.3g} ({t['bandwidth']:.4g})"
            print(f"| {name} | {kind} | {scale} | "
                  f"{cost(best) if best else 'fails'} / {cost(ref)} | "
                  f"{col('max_max_position_error', _mm)} | "
                  f"{col('max_rms_true_force_error', _n)} "
                  f"| {certs} |")


if __name__ == "__main__":
    main()
