"""Figures and numbers of docs/approach.md: ``python docs/figures/approach/make.py NAME``.

Runs scenario NAME (an ``[approach]`` scenario) with the VSC law and with the nominal law,
saves each run under ``--runs`` (default /tmp/vsc_force_approach; a run already saved there
is loaded, not run again), and writes ``docs/figures/approach/NAME.png`` (distance to the
true surface, true force and f_d, phase) and ``NAME.json`` (the summary entries of the
table in docs/approach.md). ``--set KEY=VALUE`` overrides both runs; ``--duration D``
shortens them (the nominal run ends earlier when it finds no contact).
"""

import argparse
import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.results import SimulationResult
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

HERE = Path(__file__).resolve().parent
LAWS = {"vsc": [], "nominal": ["controller.kind=nominal"]}
KEYS = ("duration", "approach_status", "touch_down_time", "peak_true_force",
        "lift_offs_after_touch_down", "switch_torque_jump", "switch_torque_bound",
        "max_abs_position_error_after_settling", "max_true_force_error_ratio_after_settling",
        "rms_true_force_error_ratio_after_settling", "sensor_spikes")


def run(name: str, label: str, sets: list, runs: Path, duration: float | None):
    """(result, summary) of NAME with LAW's overrides, run and saved first when missing."""
    where = runs / f"{name}_{label.replace(' ', '_')}"
    if not (where / "summary.json").exists():
        sc = Scenario.load(name, [*sets, *LAWS[label]])
        simulate(build_experiment(sc), duration=duration, analyse=False).save(where)
    summary = json.loads((where / "summary.json").read_text())
    return SimulationResult.load(where), summary


def distance(result: SimulationResult) -> np.ndarray:
    """Distance [m] of the contact point outside the first true surface (negative inside).

    φ = nᵀ(p − p0) with the scenario's (not unit) normal n; tilt and shift keep ‖n‖.
    """
    n = np.asarray(result.scenario["plant"]["surfaces"][0]["normal"], dtype=float)
    return -result.phi[:, 0] / np.linalg.norm(n)


def main(argv=None) -> None:
    """Run both laws on NAME; write the figure and the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--runs", type=Path, default=Path("/tmp/vsc_force_approach"))
    ap.add_argument("--tag", default="", help="suffix of the figure and JSON names")
    args = ap.parse_args(argv)
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    numbers, colours = {}, {"vsc": "tab:blue", "nominal": "tab:red"}
    fmax = 0.0
    for label in LAWS:
        r, s = run(args.name, label, args.set, args.runs, args.duration)
        numbers[label] = {k: s.get(k) for k in KEYS}
        print(label, numbers[label], flush=True)
        c = colours[label]
        ax[0].plot(r.t, 1e3 * distance(r), color=c, label=label)
        ax[1].plot(r.t, r.f_true[:, 0], color=c, lw=0.7, label=f"f_true ({label})")
        if label == "vsc":
            ax[1].plot(r.t, r.f_d[:, 0], "k--", lw=0.8, label="f_d (vsc)")
            fmax = 1.5 * float(np.max(r.f_d[:, 0]))
            if s.get("touch_down_time") is not None:
                for a in ax:
                    a.axvline(s["touch_down_time"], color="0.6", lw=0.6)
        ax[2].step(r.t, r.phase, where="post", color=c, label=label)
    ax[0].set_ylabel("distance to the true surface [mm]")
    ax[0].legend(loc="upper right")
    ax[1].set_ylim(-0.1 * fmax, fmax)
    ax[1].set_ylabel("force [N]")
    ax[1].legend(loc="upper right", fontsize="small")
    ax[2].set_yticks([0, 1, 2], ["approach", "settle", "contact"])
    ax[2].set_ylabel("phase")
    ax[2].set_xlabel("t [s]")
    fig.suptitle(f"{args.name}{' ' + ' '.join(args.set) if args.set else ''}: VSC against "
                 "nominal", fontsize="medium")
    fig.tight_layout()
    stem = HERE / f"{args.name}{args.tag}"
    fig.savefig(stem.with_suffix(".png"), dpi=90)
    stem.with_suffix(".json").write_text(json.dumps(numbers, indent=1) + "\n")
    print(f"wrote {stem}.png and {stem}.json")


if __name__ == "__main__":
    main()
