"""Figures and numbers of docs/sensing.md: ``python docs/figures/sensing/make.py NAME``.

Runs NAME with the VSC law, the nominal law, the VSC law without input conditioning (its
force-loop damping kept) and without the force-loop damping, writes
``docs/figures/sensing/NAME.png`` and ``NAME.json`` (the numbers of the table);
``python docs/figures/sensing/make.py --table`` rewrites the table of docs/sensing.md from
the JSON files.
"""

import json
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from vsc_force.exceptions import SimulationDiverged
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

OFF = ('controller.force_input={range = "none", integral_limit = "none", '
       'conditional_integration = false, damping = {kind = "normal_velocity"}}')
RUNS = {"vsc": [], "nominal": ["controller.kind=nominal"], "vsc, no conditioning": [OFF],
        "vsc, no damping": ["controller.force_input.damping=none"]}


def main(name: str) -> None:
    """Run the three laws on scenario NAME; write the figure and the numbers."""
    out = {}
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for label, over in RUNS.items():
        ex = build_experiment(Scenario.load(name, over))
        try:
            r = simulate(ex, analyse=False)
        except SimulationDiverged as err:  # e.g. without conditioning: reported, not drawn
            out[label] = {"diverged_at_s": float(err.time)}
            print(label, out[label], flush=True)
            continue
        t, ft, fd = r.t, r.f_true[:, 0], r.f_d[:, 0]
        mask = t >= 0.1
        if "ums2" in name:
            mask &= ~((t >= 1.9) & (t <= 2.1))
        ep = np.max(np.abs(r.e_p), axis=1)
        lim = ex.realism.torque_limits
        rms = np.sqrt(np.mean((ft[mask] - fd[mask]) ** 2)) / np.mean(np.abs(fd[mask]))
        out[label] = {"min_f_true_after_0.1": float(ft[t >= 0.1].min()),
                      "max_abs_e_p_after_0.1_mm": 1e3 * float(ep[t >= 0.1].max()),
                      "rms_ftrue_minus_fd_pct": 100 * float(rms),
                      "max_tau_over_limit": float(np.max(np.abs(r.tau) / lim)),
                      "max_penetration_mm": 1e3 * float(r.penetration.max()),
                      "spikes": r.summary()["sensor_spikes"],
                      "clamped": r.summary()["force_input_clamped"],
                      "held": r.summary()["force_input_held"],
                      "contact_events": len(ex.plant.events)}
        print(label, out[label], flush=True)
        if label == "vsc":
            ax[0].plot(t, r.f[:, 0], lw=0.5, label="f (read)")
            ax[0].plot(t, ft, lw=0.8, label="f_true")
            ax[0].plot(t, fd, "k--", lw=0.8, label="f_d")
            ax[0].set_ylim(0, 2.5 * fd.max())
            ax[0].set_ylabel("force [N]")
            ax[1].plot(t, 1e6 * r.penetration[:, 0])
            ax[1].set_ylabel("penetration [um]")
            for j in range(r.tau.shape[1]):
                ax[2].plot(t, r.tau[:, j] / lim[j], lw=0.6)
            ax[2].axhline(1, color="r")
            ax[2].axhline(-1, color="r")
            ax[2].set_ylabel("tau / limit")
        ax[3].plot(t, 1e3 * ep, lw=0.7, label=label)
    ax[0].legend(loc="upper right")
    ax[3].set_ylabel("max |e_p| [mm]")
    ax[3].set_yscale("log")
    ax[3].legend()
    ax[3].set_xlabel("t [s]")
    fig.suptitle(name)
    fig.tight_layout()
    fig.savefig(f"docs/figures/sensing/{name}.png", dpi=90)
    with open(f"docs/figures/sensing/{name}.json", "w") as fh:
        json.dump(out, fh, indent=1)


def table(names=("ums2_realistic", "panda_realistic")) -> None:
    """Rewrite the table between the ``<!-- results -->`` markers of docs/sensing.md."""
    lines = ["| scenario | law | min f_true (t ≥ 0.1 s) [N] | max \\|e_p\\| [mm] | "
             "rms(f_true − f_d) / mean f_d | max \\|τ\\|/limit | max penetration [mm] | "
             "spikes | held / clamped | contact events |", "|" + "---|" * 10]
    for name in names:
        with open(f"docs/figures/sensing/{name}.json") as fh:
            data = json.load(fh)
        for label, d in data.items():
            if "diverged_at_s" in d:
                lines.append(f"| {name} | {label} | diverged at t = {d['diverged_at_s']:.3g} s "
                             "(the arm left) | | | | | | | |")
                continue
            lines.append(
                f"| {name} | {label} | {d['min_f_true_after_0.1']:.2f} | "
                f"{d['max_abs_e_p_after_0.1_mm']:.3f} | {d['rms_ftrue_minus_fd_pct']:.2f} % | "
                f"{d['max_tau_over_limit']:.3f} | {d['max_penetration_mm']:.4f} | "
                f"{d['spikes']} | {d['held']} / {d['clamped']} | {d['contact_events']} |")
    rewrite_table("results", lines)


def rewrite_table(marker: str, lines: list[str], path: str = "docs/sensing.md") -> None:
    """Replace what stands between ``<!-- marker -->`` and ``<!-- /marker -->`` by lines."""
    import re
    from pathlib import Path

    doc = Path(path)
    new = f"<!-- {marker} -->\n" + "\n".join(lines) + f"\n<!-- /{marker} -->"
    text = re.sub(f"<!-- {marker} -->.*?<!-- /{marker} -->", lambda _: new,
                  doc.read_text(encoding="utf-8"), flags=re.S)
    doc.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    if sys.argv[1] == "--table":
        table()
    else:
        main(sys.argv[1])
