"""Figures of a run, the equivalents of the paper's Figures 2-10 (matplotlib, PNG).

For one result: the position tracking error e_p, the force f against f_d, the force error
e_f, the switching function s and the joint torques τ. :func:`comparison_figure` overlays
several runs (VSC against the nominal baseline).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..exceptions import PlottingUnavailable
from .results import SimulationResult


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise PlottingUnavailable(
            "figures need matplotlib: pip install \"vsc-force[plot]\"") from None
    return plt


FIGURES = ("position_error", "force", "force_error", "switching_function", "joint_torque")


def run_figures(result: SimulationResult, directory: str | Path, prefix: str = "",
                title: str | None = None) -> list[Path]:
    """Write the five figures of a run as PNG files.

    Args:
        result: The run.
        directory: Output folder (created).
        prefix: File-name prefix.
        title: Title prefix (default the scenario name).

    Returns:
        The files written.
    """
    plt = _pyplot()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    a = result.arrays
    t = a["t"]
    title = title or result.name
    out = []

    def save(fig, name):
        path = directory / f"{prefix}{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(path)

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i in range(a["e_p"].shape[1]):
        ax.plot(t, 1e3 * a["e_p"][:, i], label=f"e_p[{i}]")
    ax.set(xlabel="t [s]", ylabel="position error e_p [mm or mrad]",
           title=f"{title}: position tracking error")
    ax.grid(True, alpha=0.3)
    if a["e_p"].shape[1] > 1:
        ax.legend(fontsize=8)
    save(fig, "position_error")

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i in range(a["f"].shape[1]):
        ax.plot(t, a["f"][:, i], label=f"f[{i}] measured")
        ax.plot(t, a["f_d"][:, i], "--", label=f"f_d[{i}] desired")
    ax.set(xlabel="t [s]", ylabel="force [N]", title=f"{title}: contact force")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "force")

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i in range(a["e_f"].shape[1]):
        ax.plot(t, a["e_f"][:, i], label=f"e_f[{i}]")
    ax.set(xlabel="t [s]", ylabel="force error e_f [N]", title=f"{title}: force tracking error")
    ax.grid(True, alpha=0.3)
    save(fig, "force_error")

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i in range(a["s"].shape[1]):
        ax.plot(t, a["s"][:, i], label=f"s[{i}]")
    ax.plot(t, np.linalg.norm(a["s"], axis=1), "k:", label="||s||")
    ax.axhline(result.boundary_layer, color="grey", lw=0.8, ls="--", label="Δ")
    ax.set(xlabel="t [s]", ylabel="switching function s", title=f"{title}: switching function")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "switching_function")

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i in range(a["tau"].shape[1]):
        ax.plot(t, a["tau"][:, i], label=f"τ[{i}]")
    ax.set(xlabel="t [s]", ylabel="joint torque / force [N or N m]",
           title=f"{title}: joint torques")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "joint_torque")
    return out


def comparison_figure(results: Sequence[SimulationResult], labels: Sequence[str],
                      path: str | Path) -> Path:
    """Position and force errors of several runs on one figure."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 5.4), sharex=True)
    for res, label in zip(results, labels, strict=True):
        a = res.arrays
        axes[0].plot(a["t"], 1e3 * np.max(np.abs(a["e_p"]), axis=1), label=label)
        axes[1].plot(a["t"], np.max(np.abs(a["e_f"]), axis=1), label=label)
    axes[0].set(ylabel="|e_p| [mm]", yscale="log")
    axes[1].set(xlabel="t [s]", ylabel="|e_f| [N]", yscale="log")
    for ax in axes:
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0].set_title("tracking errors")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
