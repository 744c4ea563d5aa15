"""Cost per control sample of the MuJoCo plant beside the rigid plant.

    PYTHONPATH=$PWD python benchmarks/mujoco_plant.py [scenario ...]

For each scenario (default: ums2_paper, panda_tilted_plane), both plants advance one
sample (sample_time, substeps) from the scenario's start with the controller's first
torque, repeated; the median of 5 blocks of 100 is printed in µs per sample. The MuJoCo
columns: explicit friction, MuJoCo's own friction with the cone correction (the default),
and without it.
"""

from __future__ import annotations

import sys

from vsc_force.plant.mujoco_plant import cost_per_sample
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario


def main() -> None:
    """Print the table."""
    names = sys.argv[1:] or ["ums2_paper", "panda_tilted_plane"]
    print("| scenario | rigid plant [µs/sample] | MuJoCo explicit [µs/sample] | "
          "MuJoCo contact [µs/sample] | MuJoCo contact, no cone correction [µs/sample] |")
    print("|---|---|---|---|---|")
    for name in names:
        rigid = build_experiment(Scenario.load(name))
        cells = [cost_per_sample(rigid.plant, rigid)]
        for extra in (["plant.mujoco.friction=explicit"], ["plant.mujoco.friction=contact"],
                      ["plant.mujoco.friction=contact", "plant.mujoco.cone_correction=false"]):
            ex = build_experiment(Scenario.load(name, ["plant.engine=mujoco", *extra]))
            cells.append(cost_per_sample(ex.plant, ex))
        print(f"| {name} | " + " | ".join(f"{c:.0f}" for c in cells) + " |", flush=True)


if __name__ == "__main__":
    main()
