"""Every built-in scenario on both plant engines (rigid, MuJoCo), VSC and nominal.

    PYTHONPATH=$PWD python benchmarks/mujoco_scenarios.py [--friction explicit|contact]
        [--kinds vsc,nominal] [--scenarios a,b] [--json out.json]

Prints one markdown row per (scenario, controller): max |e_p| [mm], rms e_f [N], lift-offs,
max penetration [mm] on each engine, and whether the MuJoCo run agrees with the rigid one
(max |e_p| within 10 %, rms e_f within 25 % or 0.05 N, no contact lost). Both
engines run the rigid contact (a scenario's compliant ``[plant.contact]`` is replaced).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from vsc_force.bench.tables import Column, Table
from vsc_force.exceptions import VscForceError
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario, builtin_names
from vsc_force.scenarios.simulation import simulate


def run(name: str, kind: str, engine: str, friction: str) -> dict:
    """Summary numbers of one run (or the error that stopped it)."""
    # MuJoCo's contact is its own (plant.mujoco.solref): a compliant wall is not mapped, so
    # both engines run the rigid contact (the realistic scenarios' light walls replaced).
    overrides = [f"controller.kind={kind}", f"plant.engine={engine}",
                 'plant.contact={kind="rigid"}']
    if engine == "mujoco":
        overrides += [f"plant.mujoco.friction={friction}"]
    try:
        result = simulate(build_experiment(Scenario.load(name, overrides)), analyse=False)
    except VscForceError as err:
        return {"error": str(err).splitlines()[0][:160]}
    s = result.summary()
    pen = result.arrays["penetration"]
    return {"max_ep_mm": 1e3 * s["max_abs_position_error"], "rms_ef": s["rms_force_error"],
            "lift_offs": sum(e["kind"] == "lift-off" for e in result.events),
            "max_penetration_mm": 1e3 * float(np.max(pen)) if pen.size else 0.0,
            "wall_time": s["wall_time"]}


def agrees(rigid: dict, mj: dict) -> bool:
    """Whether the MuJoCo run agrees with the rigid one (friction = "explicit").

    Agreement: max e_p within 10 %, rms e_f within 25 % (or 0.05 N), no lift-off.
    """
    if "error" in rigid or "error" in mj:
        return False
    ep = abs(mj["max_ep_mm"] - rigid["max_ep_mm"]) <= 0.10 * rigid["max_ep_mm"]
    ef = (abs(mj["rms_ef"] - rigid["rms_ef"]) <= max(0.25 * rigid["rms_ef"], 0.05))
    return bool(ep and ef and mj["lift_offs"] == 0)


def _side(side: str, key: str, fmt: str, title: str) -> Column:
    """A column of one engine's result (its error in the first column of the side)."""
    def value(row: dict):
        r = row[side]
        if "error" in r:
            return f"error: {r['error']}" if key == "max_ep_mm" else None
        return r[key]

    return Column(title, value, fmt)


def columns(friction: str) -> tuple[Column, ...]:
    """The table's columns (:class:`vsc_force.bench.tables.Table`)."""
    sides = []
    for side, name in (("rigid", "rigid"), ("mujoco", f"MuJoCo ({friction})")):
        sides += [_side(side, "max_ep_mm", ".4g", f"{name} max e_p [mm]"),
                  _side(side, "rms_ef", ".4g", "rms e_f [N]"),
                  _side(side, "lift_offs", "", "lift-offs"),
                  _side(side, "max_penetration_mm", ".2g", "pen. [mm]")]
    return (Column("scenario", "scenario"), Column("law", "kind"), *sides,
            Column("agree", "agree"))


def main() -> None:
    """Run the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--friction", default="explicit", choices=["explicit", "contact"])
    ap.add_argument("--kinds", default="vsc,nominal")
    ap.add_argument("--scenarios", default=",".join(builtin_names()))
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    table = Table(columns(args.friction), style="markdown")
    print(table.header())
    for name in args.scenarios.split(","):
        for kind in args.kinds.split(","):
            rigid = run(name, kind, "rigid", args.friction)
            mj = run(name, kind, "mujoco", args.friction)
            ok = agrees(rigid, mj)
            rows.append({"scenario": name, "kind": kind, "rigid": rigid, "mujoco": mj,
                         "friction": args.friction, "agree": ok})
            print(table.row(rows[-1]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
