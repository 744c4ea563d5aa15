"""``vsc-force demo``: the paper's Section 5 reproduced on the UMS-2.

Runs ``ums2_paper`` (zero initial errors), ``ums2_paper_reaching`` (e_p(0) = 0.1 m, first
force reading 0 N) and the baselines on both (``nominal``: the same law with ε = 0;
``osc_force``, ``impedance``), each with the scenario's own gains (the paper's for the VSC)
and then every kind with the gains ``vsc-force tune`` found for the scenario
(``controller.gains = "tuned"``, docs/tuning.md); writes each run's
``summary.json``/``result.npz``, the equivalents of the paper's Figures 2-10 (VSC and
nominal runs with their own gains), a comparison figure per scenario and gain set and a
table ``table.md``, and prints the table.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .experiment import build_experiment
from .figures import comparison_figure, run_figures
from .outputs import output_dir, write_atomic
from .schema import Scenario
from .simulation import simulate

BASELINES = ("nominal", "osc_force", "impedance")
LABELS = {"vsc": "VSC", "nominal": "nominal (ε = 0)", "osc_force": "osc_force",
          "impedance": "impedance"}
SCENARIOS = ("ums2_paper", "ums2_paper_reaching")
KINDS = ("vsc", *BASELINES)


def _runs() -> tuple[tuple[str, str, tuple[str, ...]], ...]:
    """(run name, scenario, overrides): own gains, then each kind's tuned gains."""
    out = []
    for name in SCENARIOS:
        out.append((name, name, ()))
        out += [(f"{name}_{k}", name, (f"controller.kind={k}",)) for k in BASELINES]
        tuned = Scenario.load(name).data["controller"].get("tuned", {})
        out += [(f"{name}_{k}_tuned", name, (f"controller.kind={k}", "controller.gains=tuned"))
                for k in KINDS if k in tuned]
    return tuple(out)


RUNS = _runs()
FIGURE_KINDS = ("vsc", "nominal")
"""Kinds whose runs get the paper's figures (the other baselines: the comparison figure)."""

_COLUMNS = (
    ("run", "{}"), ("controller", "{}"), ("gains", "{}"), ("max abs e_p [mm]", "{:.3f}"),
    ("rms e_p [mm]", "{:.3f}"), ("max abs e_f [N]", "{:.3f}"), ("rms e_f [N]", "{:.3f}"),
    ("min f [N]", "{:.2f}"), ("contact lost", "{}"), ("reaching [s]", "{}"),
    ("t_r bound [s]", "{}"),
)


def _row(name: str, summary: dict) -> list[str]:
    def opt(x):
        return "-" if x is None else f"{x:.3f}"

    values = [name, summary.get("controller_kind", "vsc"),
              "tuned" if name.endswith("_tuned") else "own",
              1e3 * summary["max_abs_position_error"], 1e3 * summary["rms_position_error"],
              summary["max_abs_force_error"], summary["rms_force_error"],
              summary["min_force"], str(summary["contact_lost"]).lower(),
              opt(summary["reaching_time"]), opt(summary["reaching_time_bound"])]
    return [fmt.format(v) for (_, fmt), v in zip(_COLUMNS, values, strict=True)]


def markdown_table(rows: list[list[str]]) -> str:
    """A Markdown table of demo rows."""
    head = [c for c, _ in _COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def run_demo(out: Path, quiet: bool = False) -> list[dict]:
    """Run the demo and write everything under ``out``.

    Returns:
        The summaries, in the order of :data:`RUNS`.
    """
    out = output_dir(out, "demo output folder")
    summaries, rows, results = [], [], {}
    for name, scenario_name, overrides in RUNS:
        scenario = Scenario.load(scenario_name, list(overrides))
        experiment = build_experiment(scenario)
        if not quiet:
            print(f"running {name} ...", file=sys.stderr, flush=True)
        result = simulate(experiment)
        result.save(out / name)
        if experiment.controller.kind in FIGURE_KINDS:
            run_figures(result, out / name, title=name)
        summary = result.summary()
        summaries.append(summary)
        rows.append(_row(name, summary))
        results[name] = result
    for name in SCENARIOS:
        comparison_figure([results[name]] + [results[f"{name}_{k}"] for k in BASELINES],
                          [LABELS[k] for k in ("vsc", *BASELINES)],
                          out / f"comparison_{name}.png")
        tuned = [k for k in KINDS if f"{name}_{k}_tuned" in results]
        if tuned:
            comparison_figure([results[f"{name}_{k}_tuned"] for k in tuned],
                              [f"{LABELS[k]}, tuned" for k in tuned],
                              out / f"comparison_{name}_tuned.png")
    table = markdown_table(rows)
    write_atomic(out / "table.md", table + "\n")
    print(table)
    print(f"\nfigures, summaries and results in {out}/")
    return summaries
