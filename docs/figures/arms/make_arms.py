"""Run the built-in arm scenarios, VSC and the nominal baseline; write figures and tables.

Usage (from the repository root, in the project's environment)::

    python docs/figures/arms/make_arms.py [--out results/arms] [--duration SECONDS]

For every arm scenario this runs ``vsc-force run NAME`` and
``vsc-force run NAME --set controller.kind=nominal`` (the same code, through the library),
saves both result folders under ``--out``, draws ``docs/figures/arms/NAME.png`` and prints
the two Markdown tables of ``docs/arms.md`` (VSC against nominal; the acceptance numbers).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

SCENARIOS = ("panda_tilted_plane", "ur5_sphere", "kinova_plane", "panda_groove")
HERE = Path(__file__).resolve().parent


def natural_errors(experiment, result) -> dict:
    """Tool-position error [m] and orientation/joint error [rad] in natural units.

    The default Ψ scales angles by k_i [m/rad] (docs/arms.md); dividing by k_i gives rad.
    """
    m = experiment.m
    psi = experiment.coordinates_hat.psi
    e_p = result.arrays["e_p"]
    n_tan = 3 - m
    scales = np.array([getattr(c, "scale", 1.0) for c in psi])
    tool = np.linalg.norm(e_p[:, :n_tan], axis=1)
    angles = np.abs(e_p[:, n_tan:] / scales[n_tan:]) if len(psi) > n_tan else np.zeros((1, 1))
    return {"tool_max": float(np.max(tool)), "tool_rms": float(np.sqrt(np.mean(tool**2))),
            "angle_max": float(np.max(angles))}


def run(name: str, overrides: list[str], duration: float | None):
    """Build and simulate one scenario; returns (experiment, result, wall time [s])."""
    scenario = Scenario.load(name, overrides)
    start = time.perf_counter()
    experiment = build_experiment(scenario)
    result = simulate(experiment, duration=duration)
    return experiment, result, time.perf_counter() - start


def figure(name: str, runs: dict, path: Path) -> None:
    """Draw the six panels of one scenario's figure.

    The tool's motion, its offset from the estimated surface, the tool position error,
    f against f_d, e_f, and the orientation/joint errors in rad.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    colours = {"vsc": "C0", "nominal": "C3"}
    experiment, vsc = runs["vsc"][0], runs["vsc"][1].arrays
    m = experiment.m
    n_tan = 3 - m
    scales = np.array([getattr(c, "scale", 1.0) for c in experiment.coordinates_hat.psi])
    planar = n_tan == 2 and np.ptp(vsc["r_pd"][:, 1]) > 1e-6
    for kind, (_, result, _) in runs.items():
        a, c = result.arrays, colours[kind]
        t = a["t"]
        if planar:
            axes[0, 0].plot(1e3 * a["r_p"][:, 0], 1e3 * a["r_p"][:, 1], color=c, label=kind)
        else:
            axes[0, 0].plot(t, 1e3 * a["r_p"][:, 0], color=c, label=kind)
        for i in range(m):
            axes[0, 1].plot(t, -1e3 * a["phi_hat"][:, i], color=c, ls="-" if i == 0 else "--",
                            label=f"{kind}" + (f" surface {i}" if m > 1 else ""))
        tool = np.linalg.norm(a["e_p"][:, :n_tan], axis=1)
        axes[0, 2].semilogy(t, np.maximum(1e3 * tool, 1e-6), color=c, label=kind)
        for i in range(m):
            axes[1, 0].plot(t, a["f"][:, i], color=c, lw=1.0, ls="-" if i == 0 else "--",
                            label=f"{kind} f[{i}]" if m > 1 else kind)
            axes[1, 1].plot(t, a["e_f"][:, i], color=c, lw=1.0, ls="-" if i == 0 else "--",
                            label=f"{kind} e_f[{i}]" if m > 1 else kind)
        angles = np.max(np.abs(a["e_p"][:, n_tan:] / scales[n_tan:]), axis=1)
        axes[1, 2].semilogy(t, np.maximum(1e3 * angles, 1e-6), color=c, label=kind)
    if planar:
        axes[0, 0].plot(1e3 * vsc["r_pd"][:, 0], 1e3 * vsc["r_pd"][:, 1], "k--", lw=0.8,
                        label="desired")
        axes[0, 0].set(xlabel="x_t [mm]", ylabel="y_t [mm]",
                       title="tool on the estimated surface (tangential Psi)")
        axes[0, 0].axis("equal")
    else:
        axes[0, 0].plot(vsc["t"], 1e3 * vsc["r_pd"][:, 0], "k--", lw=0.8, label="desired")
        axes[0, 0].set(xlabel="t [s]", ylabel="first tangential Psi [mm]",
                       title="tool motion" + (" along the edge" if m == 2 else ""))
    for i in range(m):
        axes[1, 0].plot(vsc["t"], vsc["f_d"][:, i], "k:", lw=1.0,
                        label="f_d" if i == 0 else None)
    axes[0, 1].set(xlabel="t [s]", ylabel="-phi_hat [mm]",
                   title="tool off the estimated surface (following the true one)")
    axes[0, 2].set(xlabel="t [s]", ylabel="|tangential position error| [mm]",
                   title="tool position error")
    axes[1, 0].set(xlabel="t [s]", ylabel="f [N]", title="controlled force f = T F")
    axes[1, 1].set(xlabel="t [s]", ylabel="e_f [N]", title="force error")
    axes[1, 2].set(xlabel="t [s]", ylabel="max |angle error| [mrad]",
                   title="orientation and joint errors (unscaled)")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{name}: VSC (Theorem 1) against the nominal baseline (controller.kind = "
                 "nominal)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    """Run everything and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/arms", help="result folders go here")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated time [s] (default each scenario's)")
    parser.add_argument("--names", nargs="+", default=list(SCENARIOS))
    args = parser.parse_args(argv)
    out = Path(args.out)
    compare, accept = [], []
    for name in args.names:
        runs = {}
        for kind, overrides in (("vsc", []), ("nominal", ["controller.kind=nominal"])):
            experiment, result, wall = run(name, overrides, args.duration)
            result.save(out / (name if kind == "vsc" else f"{name}-nominal"))
            runs[kind] = (experiment, result, wall)
            s = result.summary()
            nat = natural_errors(experiment, result)
            compare.append(
                f"| {name} | {kind} | {1e3 * s['max_abs_position_error']:.3f} | "
                f"{1e3 * s['rms_position_error']:.3f} | {1e3 * nat['tool_max']:.3f} | "
                f"{1e3 * nat['angle_max']:.2f} | {s['max_abs_force_error']:.3f} | "
                f"{s['rms_force_error']:.3f} | {s['min_force']:.2f} | {s['contact_lost']} |")
            if kind == "vsc":
                check = experiment.check()
                cert = s["contact_certificate"]
                accept.append(
                    f"| {name} | {1e3 * s['max_abs_position_error_after_reaching']:.3f} | "
                    f"{1e3 * s['rms_position_error_after_reaching']:.3f} | "
                    f"{s['rms_force_error_after_reaching']:.3f} | "
                    f"{0.05 * s['mean_desired_force']:.2f} | "
                    f"{s['max_constraint_residual']:.1e} | {s['contact_lost']} | "
                    f"{check.bounds_computed.gamma:.4f} | {s['reaching_time']:g} "
                    f"(bound {s['reaching_time_bound']:.3g}) | "
                    f"{'holds' if cert['holds'] else 'not certified'} (c6 = {cert['c6']:.3g}) "
                    f"| {check.report.worst_condition:.3g} | {s['wall_time']:.1f} |")
            print(f"{name} {kind}: wall {wall:.1f} s", file=sys.stderr)
        figure(name, runs, HERE / f"{name}.png")
    print("| scenario | controller | max abs e_p, all Psi [mm] | rms e_p [mm] | "
          "max tool position error [mm] | max angle error [mrad] | max abs e_f [N] | "
          "rms e_f [N] | min f [N] | contact lost |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(compare))
    print()
    print("| scenario | max abs e_p after reaching [mm] | rms e_p after reaching [mm] | "
          "rms e_f after reaching [N] | 5 % of mean f_d [N] | max abs Phi [m] | "
          "contact lost | gamma (computed) | t_r [s] | Theorem 2 | worst cond J_q | "
          "simulation wall time [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(accept))
    return 0


if __name__ == "__main__":
    sys.exit(main())
