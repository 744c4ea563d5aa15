"""What ``vsc-force tune`` writes: ``tuning.json``, ``tuned.toml`` and ``tuning.png``."""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..scenarios.builders import robot_model_path
from ..scenarios.results import json_safe
from ..scenarios.schema import Scenario
from ..scenarios.toml_writer import dumps
from .runner import ScenarioSource
from .sampling import Parameter, World
from .summary import replay_command
from .tuning_space import GRID, MARGIN_STEPS, Evaluation, KindResult, cost, feasible

PARAMETERIZATION = {
    "vsc": "Kp = c Kp0, Ks = c Ks0, Kf = Kf0, eps1 = eps1_0, boundary_layer = "
           "max(boundary_layer0 / c, 2 min_boundary_layer(c)) (a noisy reading: "
           "max(boundary_layer0, 2 min_boundary_layer(c))); bounds recomputed for the box",
    "nominal": "Kp = c Kp0, Ks = c Ks0, Kf = Kf0 (the VSC law with epsilon = 0)",
    "osc_force": "[controller.osc] scale = c (omega = c Kp, k_I = c min Kp)",
    "impedance": "[controller.impedance] scale = c (every omega_i times c)",
}
"""The gain parameterization of each kind, as written into ``tuning.json``."""


def _row_brief(row: Mapping | None) -> dict | None:
    if row is None:
        return None
    keys = ("status", "max_position_error", "rms_true_force_error", "rms_force_error",
            "contact_lost", "torque_saturation", "message")
    out = {k: row.get(k) for k in keys}
    out["cost"] = cost(row)
    out["feasible"] = feasible(row)
    return out


def _evaluation(e: Evaluation, box: Sequence[World] | None, spec: str,
                pinned: Sequence[str], nominal: Sequence[str]) -> dict:
    out = {"step": e.step, "scale": e.scale, "table": e.table, "feasible": e.feasible,
           "worst_cost": e.worst_cost if e.feasible else None}
    if box is None:
        out["nominal_world"] = _row_brief(e.rows[0] if e.rows else None)
        return out
    rows = sorted(e.rows, key=lambda r: r["index"])
    out["costs"] = [cost(r) for r in rows]
    out["failed_worlds"] = [r["index"] for r in rows if not feasible(r)]
    finite = [r for r in rows if r.get("status") == "ok"]
    for key in ("max_position_error", "rms_true_force_error", "torque_saturation"):
        vals = [r[key] for r in finite if r.get(key) is not None and math.isfinite(r[key])]
        out[f"max_{key}"] = max(vals) if vals else None
    if rows:
        worst = max(rows, key=lambda r: (not feasible(r), cost(r)))
        out["worst_world"] = {"index": worst["index"], **_row_brief(worst),
                              "replay": replay_command(spec, [
                                  *pinned, f"controller.kind={e.kind}",
                                  *worst["overrides"]])}
    return out


def _kind_document(res: KindResult, box, spec, pinned, nominal, omega0: float) -> dict:
    best = res.best
    ref = next((e for e in res.worlds if e.step == 0), None)
    doc = {
        "parameterization": PARAMETERIZATION[res.kind],
        "grid": [{**_evaluation(e, None, spec, pinned, nominal),
                  "bandwidth": e.scale * omega0} for e in res.nominal],
        "candidates": [_evaluation(e, box, spec, pinned, nominal) for e in res.worlds],
        "reference": None if ref is None else _evaluation(ref, box, spec, pinned, nominal),
        "probe": None if res.probe is None else {
            "world": res.probe,
            "costs": [{"scale": GRID[s], "cost": c} for s, c in sorted(res.probe_costs.items())]},
        "tuned": None,
        "certificates": res.certificates,
    }
    if best is not None:
        margin = res.nominal[best.step + MARGIN_STEPS]
        doc["tuned"] = {"scale": best.scale, "bandwidth": best.scale * omega0,
                        "table": best.table, "worst_cost": best.worst_cost,
                        "margin": {"scale": margin.scale, "nominal_world_feasible":
                                   margin.feasible, "gain_margin_db": 20 * math.log10(
                                       margin.scale / best.scale)}}
    return doc


def write_outputs(root: Path, source: ScenarioSource, base: Scenario,
                  results: Mapping[str, KindResult], bounds: Mapping,
                  box: Sequence[World], params: Sequence[Parameter], pinned: Sequence[str],
                  nominal: Sequence[str], *, seed: int, worlds: int, figures: bool,
                  elapsed: float, executor) -> dict:
    """Write the tuning's files into ``root`` and return the ``tuning.json`` document."""
    ctrl = base.data["controller"]
    kp = ctrl["Kp"] if isinstance(ctrl["Kp"], list) else [ctrl["Kp"]]
    omega0 = float(min(kp))
    document = {
        "scenario": source.spec,
        "name": base.name,
        "overrides": list(base.overrides),
        "seed": seed, "sobol_worlds": worlds,
        "worlds": [{"index": w.index, "values": list(w.values),
                    "kind": "vertex" if w.index < len(box) - worlds else "sobol"}
                   for w in box],
        "parameters": [{"path": p.path, "lo": p.lo, "hi": p.hi} for p in params],
        "bounds": dict(bounds),
        "grid": list(GRID), "omega0": omega0,
        "cost": "max over worlds of max|e_p| / 1 mm + rms(f_true - f_d) / (1 % of mean |f_d|)"
                ", after reaching",
        "constraints": "no divergence, contact kept, torque saturation <= 5 % of samples, "
                       "the same at twice the scale on the nominal world (6 dB)",
        "kinds": {k: _kind_document(r, box, source.spec, pinned, nominal, omega0)
                  for k, r in results.items()},
        "executor": executor.name, "workers": executor.workers, "wall_time": elapsed,
    }
    document = json_safe(document)
    tmp = root / ".tuning.json.tmp"
    tmp.write_text(json.dumps(document, indent=2) + "\n")
    os.replace(tmp, root / "tuning.json")
    write_tuned_toml(root / "tuned.toml", base, results)
    if figures:
        with contextlib.suppress(ImportError):  # matplotlib is the extra 'plot'
            plot_tuning(root / "tuning.png", results, omega0, base.name)
    return document


def tuned_document(base: Scenario, tables: Mapping[str, Mapping]) -> dict:
    """The scenario document with ``[controller.tuned.KIND]`` tables and ``gains = "tuned"``.

    With one kind tuned the controller runs that kind; the robot model's path is made
    absolute so that the file runs from any folder.
    """
    data = copy.deepcopy(base.data)
    ctrl = data["controller"]
    tuned = ctrl.setdefault("tuned", {})
    for kind, table in tables.items():
        tuned[kind] = copy.deepcopy(dict(table))
    if len(tables) == 1:
        ctrl["kind"] = next(iter(tables))
    if ctrl.get("kind", "vsc") in tuned:
        ctrl["gains"] = "tuned"
    data["robot"]["model"] = robot_model_path(data["robot"]["model"], base.base_dir)
    return data


def write_tuned_toml(path: Path, base: Scenario, results: Mapping[str, KindResult]) -> None:
    """Write ``tuned.toml``: the scenario with the tuned gains (runnable as it is)."""
    tables = {k: r.best.table for k, r in results.items() if r.best is not None}
    data = tuned_document(base, tables)
    kinds = ", ".join(f"{k} c = {r.best.scale:.4g}" if r.best else f"{k}: none admissible"
                      for k, r in results.items())
    header = (f"{base.name} with the gains of `vsc-force tune` ({kinds}).\n"
              "Select another tuned kind with --set controller.kind=KIND; the scenario's own "
              "gains with --set controller.gains=own.")
    tmp = path.with_suffix(".tmp")
    tmp.write_text(dumps(data, header=header))
    os.replace(tmp, path)


def plot_tuning(path: Path, results: Mapping[str, KindResult], omega0: float,
                name: str) -> None:
    """Cost against bandwidth per kind: the nominal world's grid and the worst world."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for i, (kind, res) in enumerate(results.items()):
        color = f"C{i}"
        xs = [e.scale * omega0 for e in res.nominal]
        ys = [cost(e.rows[0]) if e.rows else math.nan for e in res.nominal]
        ok = [e.feasible for e in res.nominal]
        ax.plot(xs, [y if math.isfinite(y) else math.nan for y in ys], "--", color=color,
                alpha=0.6, label=f"{kind}: nominal world")
        ax.plot([x for x, o in zip(xs, ok, strict=True) if not o],
                [y if math.isfinite(y) else math.nan for y, o in zip(ys, ok, strict=True) if not o],
                "x", color=color)
        cand = sorted(res.worlds, key=lambda e: e.scale)
        cx = [e.scale * omega0 for e in cand]
        cy = [max(cost(r) for r in e.rows) if e.rows else math.nan for e in cand]
        ax.plot(cx, [y if math.isfinite(y) else math.nan for y in cy], "o-", color=color,
                label=f"{kind}: worst world")
        if res.best is not None:
            ax.plot([res.best.scale * omega0], [res.best.worst_cost], "*", color=color,
                    markersize=16, markeredgecolor="k")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("bandwidth ω = c ω₀ [1/s]")
    ax.set_ylabel("cost: max|e_p|/1 mm + rms e_f,true/(1 % f_d)")
    ax.set_title(f"vsc-force tune {name}: × fails a constraint, ★ tuned")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
