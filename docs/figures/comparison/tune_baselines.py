"""Tune the baselines on each built-in scenario's nominal world: the bandwidth scale c.

Usage (from the repository root)::

    PYTHONPATH=. python docs/figures/comparison/tune_baselines.py [--duration 0.6] [--jobs 2]
        [--scenarios NAME ...]

The search, per scenario and per kind (``osc_force``, ``impedance``), on the nominal world
(``Scenario.nominal_world``: plant = the controller's estimate, no friction, no
disturbance; the scenario's sensor, contact and torque limits kept), over the first
``--duration`` seconds: the default rule's bandwidth (docs/comparison.md) times a scale c
(``controller.osc.scale`` / ``controller.impedance.scale``: osc_force's motion ω and force
k_I together, impedance's every axis). Cost = rms e_p / 1 mm + rms e_f / (2 % of the mean
f_d); a diverged run or a lost contact costs infinity. c starts on :data:`FIRST` and the
range grows by factors of 2 (down to :data:`LOWEST`, up to :data:`HIGHEST`) while the
best c is on its edge, so that the best c is bracketed: the cost rises (or the loop
diverges, the sampling limit) on both sides of it, or the table says it is not. A c is
**admissible** only with a gain margin: c and MARGIN c (twice the bandwidth, 6 dB) must
run on the nominal world without diverging, losing contact or riding on the torque
limits (more than HELD of the samples at a limit; the search runs MARGIN c). Among the
admissible costs within 10 % of the best admissible one the c nearest the rule c = 1 is
kept (leaving the VSC's bandwidth must buy more than 10 %); the kept c is then run on the
scenario's own, uncertain world for its full duration, and if it diverges there (beyond
DIVERGED m of its initial error) it is dropped and the next kept (docs/comparison.md).
Each run is appended to ``tuning_runs.jsonl`` (a rerun resumes); writes ``tuning.json``
next to this file and prints the Markdown table of
docs/comparison.md and the TOML lines the built-in scenarios carry
(``[controller.osc] scale = c``; ``--write`` puts them there). Arm scenarios start
moving at t = 0.5-1 s: search them with ``--duration 1.5`` (the UMS-2 ones move from
t = 0: ``--duration 0.6``).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from common import BASELINES, GAIN_TABLE, HERE, run

from vsc_force.exceptions import VscForceError
from vsc_force.scenarios.schema import builtin_dir

FIRST = (1.0, 4.0, 16.0, 32.0)
LOWEST, HIGHEST = 1.0 / 32, 256.0
KEEP_WITHIN = 1.10
MARGIN = 2.0
"""Gain margin: a kept c must leave MARGIN c stable on the nominal world (6 dB)."""
DIVERGED = 0.2
"""[m] beyond the initial error: the own-world run diverged (the tests' bound)."""
HELD = 0.5
"""A nominal run with a torque at its limit on more than this fraction of its samples is
held by saturation (a limit cycle): it does not count as stable for the margin."""
RUNS = HERE / "tuning_runs.jsonl"
ORDER = ("ums2_paper", "ums2_paper_reaching", "ums2_realistic", "panda_tilted_plane",
         "ur5_sphere", "kinova_plane", "panda_groove", "ur5_ellipsoid", "panda_realistic")
"""The default scenarios, in the order searched (the planar robot first: it is cheap)."""


def evaluate(job):
    """One candidate: (job, cost, summary numbers).

    ``world = "nominal"``: the cost over the first ``duration`` seconds of the nominal
    world. ``world = "own"``: the scenario's own, uncertain world for its full duration;
    the cost is 0 if the run does not diverge (it stays finite and within DIVERGED m of
    its initial error, the bound of the tests) and infinite if it does.
    """
    name, kind, c, duration, world = job
    nominal = world == "nominal"
    try:
        s = run(name, kind, [f"controller.{GAIN_TABLE[kind]}.scale={c}"], nominal=nominal,
                duration=duration if nominal else None, natural=_initial_error)
    except VscForceError as err:
        return job, math.inf, {"error": str(err).splitlines()[0]}
    keep = {k: s[k] for k in ("max_abs_position_error", "rms_position_error", "rms_force_error",
                              "mean_desired_force", "contact_lost",
                              "torque_saturated_fraction", "max_torque_ratio",
                              "initial_position_error")}
    if not nominal:
        ok = s["max_abs_position_error"] < DIVERGED + s["initial_position_error"]
        return job, (0.0 if ok else math.inf), keep
    cost = (s["rms_position_error"] / 1e-3
            + s["rms_force_error"] / (0.02 * s["mean_desired_force"]))
    if s["contact_lost"] or not math.isfinite(cost):
        cost = math.inf
    return job, cost, keep


def _initial_error(experiment, result) -> dict:
    """The initial max |e_p(0)| [m]: the reaching scenario starts 0.1 m off its path."""
    return {"initial_position_error": float(np.max(np.abs(result.e_p[0])))}


def stable(costs: dict[float, float], c: float, held=frozenset()) -> bool:
    """Whether c ran on the nominal world: finite cost, not ``held`` by the torque limits."""
    return math.isfinite(costs.get(c, math.inf)) and c not in held


def admissible(costs: dict[float, float], fragile=frozenset(),
               held=frozenset()) -> dict[float, float]:
    """The admissible costs.

    Those of the c that keep the gain margin (c and MARGIN c stable on the nominal world,
    :func:`stable`) and are not ``fragile`` (diverged on the scenario's own world).
    """
    return {c: v for c, v in costs.items() if c not in fragile
            and stable(costs, c, held) and stable(costs, MARGIN * c, held)}


def kept_scale(costs: dict[float, float], fragile=frozenset(),
               held=frozenset()) -> tuple[float, bool]:
    """(the kept c, whether the best admissible c is inside the range).

    Kept: among the admissible c whose cost is within KEEP_WITHIN of the best admissible
    one, the one nearest the rule c = 1 (in log c): leaving the VSC's bandwidth must buy
    more than 10 %. Raises ``ValueError`` when no c is admissible.
    """
    adm = admissible(costs, fragile, held)
    if not adm:
        raise ValueError("no scale keeps the gain margin")
    best_c = min(adm, key=adm.get)
    near = [c for c, v in adm.items() if v <= adm[best_c] * KEEP_WITHIN]
    kept = min(near, key=lambda c: (abs(math.log(c)), c))
    return kept, min(costs) < best_c < max(costs)


def next_scales(costs: dict[float, float], fragile=frozenset(),
                held=frozenset()) -> list[float]:
    """The scales to run on the nominal world next.

    MARGIN c for each candidate c within KEEP_WITHIN of the best candidate and not yet
    margin-checked, then one step below the low edge while it holds the best admissible
    cost.
    """
    if not costs:
        return list(FIRST)
    lower = [c for c in (min(costs) / 2,) if c >= LOWEST]
    # Candidates: stable, not fragile, MARGIN c within the range and not run yet or stable.
    open_ = {c: v for c, v in costs.items() if c not in fragile and stable(costs, c, held)
             and MARGIN * c <= HIGHEST
             and (MARGIN * c not in costs or stable(costs, MARGIN * c, held))}
    if not open_:
        return lower
    best = min(open_.values())
    missing = sorted({MARGIN * c for c, v in open_.items()
                      if v <= best * KEEP_WITHIN and MARGIN * c not in costs})
    if missing:
        return missing
    adm = admissible(costs, fragile, held)
    return lower if min(adm, key=adm.get) == min(costs) else []


def load_runs(duration: float) -> tuple[dict, dict]:
    """The finished runs.

    ({(name, kind): {c: (cost, numbers)}} on the nominal world over ``duration``, the same
    for the own-world checks (cost 0 or infinity)).
    """
    done: dict = {}
    own: dict = {}
    if RUNS.is_file():
        for line in RUNS.read_text().splitlines():
            r = json.loads(line)
            cost = math.inf if r["cost"] is None else r["cost"]
            if r.get("world", "nominal") == "own":
                own.setdefault((r["name"], r["kind"]), {})[r["scale"]] = (cost, r["run"])
            elif r["duration"] == duration:
                done.setdefault((r["name"], r["kind"]), {})[r["scale"]] = (cost, r["run"])
    return done, own


def fragile_scales(own: dict, key) -> frozenset:
    """The c that diverged on the scenario's own world."""
    return frozenset(c for c, v in own.get(key, {}).items() if math.isinf(v[0]))


def held_scales(runs: dict) -> frozenset:
    """The c held by the torque limits on the nominal world.

    A run with a torque at its limit on more than HELD of its samples: a loop held by
    saturation (a limit cycle), not a stable one.
    """
    return frozenset(c for c, v in runs.items()
                     if v[1].get("torque_saturated_fraction", 0.0) > HELD)


def search(pool, name: str, duration: float, done: dict, own: dict) -> None:
    """Search both kinds of one scenario.

    Per kind: grow the range of c on the nominal world until the best admissible c is
    bracketed and margin-checked, then check the kept c on the scenario's own world; a
    kept c that diverges there is dropped and the next one checked.
    """
    while True:
        jobs = []
        for k in BASELINES:
            runs = done.get((name, k), {})
            costs = {c: v[0] for c, v in runs.items()}
            fragile, held = fragile_scales(own, (name, k)), held_scales(runs)
            scales = next_scales(costs, fragile, held)
            jobs += [(name, k, c, duration, "nominal") for c in scales]
            if not scales:
                kept = kept_scale(costs, fragile, held)[0]
                if kept not in own.get((name, k), {}):
                    jobs.append((name, k, kept, None, "own"))
        if not jobs:
            return
        for job, cost, numbers in pool.imap_unordered(evaluate, jobs):
            n, kind, c, d, world = job
            (done if world == "nominal" else own).setdefault((n, kind), {})[c] = (cost, numbers)
            with RUNS.open("a") as fh:
                fh.write(json.dumps({"name": n, "kind": kind, "scale": c, "duration": d,
                                     "world": world,
                                     "cost": None if math.isinf(cost) else cost,
                                     "run": numbers}) + "\n")


def write_tomls(tuning: dict) -> None:
    """Put each scenario's kept scales at the end of its built-in TOML (replacing them)."""
    for name, t in tuning.items():
        path = builtin_dir() / f"{name}.toml"
        text = re.sub(r"\n# Baseline gains \(tuned.*\Z", "\n", path.read_text(), flags=re.S)
        path.write_text(
            text.rstrip("\n") + "\n\n# Baseline gains (tuned on the nominal world, "
            "docs/comparison.md; scale 1 = the default rule,\n# the VSC's bandwidth). Read "
            "only by controller.kind = osc_force / impedance.\n[controller.osc]\nscale = "
            f"{t['osc_force']['kept_scale']!r}\n\n[controller.impedance]\nscale = "
            f"{t['impedance']['kept_scale']!r}\n")


def main(argv=None) -> int:
    """Run the search, write tuning.json, print the table and the TOML lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.6)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--scenarios", nargs="*", default=None)
    parser.add_argument("--write", action="store_true",
                        help="write the kept scales into the built-in scenario TOMLs")
    args = parser.parse_args(argv)
    names = args.scenarios or ORDER
    done, own = load_runs(args.duration)
    with Pool(args.jobs) as pool:
        for name in names:  # one scenario at a time: a stopped search leaves whole ones
            search(pool, name, args.duration, done, own)
    tuning: dict = {}
    print("| scenario | kind | window [s] | cost at c | kept c | best bracketed | "
          "own world at kept c: max abs e_p [mm], contact lost | max abs τ / limit at kept c |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        for kind in BASELINES:
            runs = done[(name, kind)]
            costs = {c: v[0] for c, v in runs.items()}
            fragile, held = fragile_scales(own, (name, kind)), held_scales(runs)
            kept, inside = kept_scale(costs, fragile, held)
            adm = admissible(costs, fragile, held)
            checked = own[(name, kind)]
            tuning.setdefault(name, {})[kind] = {
                "kept_scale": kept, "best_inside": inside, "duration": args.duration,
                "margin": MARGIN, "held": sorted(f"{c:g}" for c in held),
                "costs": {f"{c:g}": (None if math.isinf(v) else v)
                          for c, v in sorted(costs.items())},
                "admissible": sorted(f"{c:g}" for c in adm),
                "own_world_diverged": {f"{c:g}": math.isinf(v[0])
                                       for c, v in sorted(checked.items())},
                "own_world_runs": {f"{c:g}": v[1] for c, v in sorted(checked.items())},
                "runs": {f"{c:g}": runs[c][1] for c in sorted(runs)}}
            cells = ", ".join(
                f"{c:g}: " + ("diverged" if math.isinf(v) else f"{v:.3g}")
                + ("" if c in adm or math.isinf(v) else
                   " (own world diverged)" if c in fragile else
                   " (held by the torque limits)" if c in held else
                   f" ({MARGIN * c:g} not run)" if MARGIN * c not in costs else
                   " (no margin)")
                for c, v in sorted(costs.items()))
            k = checked[kept][1]
            print(f"| {name} | {kind} | {args.duration:g} | {cells} | **{kept:g}** | "
                  f"{'yes' if inside else 'no'} | {1e3 * k['max_abs_position_error']:.1f}, "
                  f"{'yes' if k['contact_lost'] else 'no'} | "
                  f"{runs[kept][1]['max_torque_ratio']:.2f} |")
    print()
    for name in names:
        print(f"# {name}.toml")
        for kind in BASELINES:
            print(f"[controller.{GAIN_TABLE[kind]}]\nscale = {tuning[name][kind]['kept_scale']:g}")
    path = HERE / "tuning.json"
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged.update(tuning)   # a run over some scenarios keeps the others' entries
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    if args.write:
        write_tomls(tuning)
    return 0


if __name__ == "__main__":
    sys.exit(main())
