"""The force-loop damping table of docs/sensing.md: ``python docs/figures/sensing/damping.py``.

Runs each world with and without ``controller.force_input.damping`` and rewrites the table
between the ``<!-- damping -->`` markers of docs/sensing.md (numbers also in damping.json).
"""

import json

import numpy as np
from make import rewrite_table  # this folder's make.py (the script's directory is on sys.path)

from vsc_force.exceptions import SimulationDiverged
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario
from vsc_force.scenarios.simulation import simulate

NV = 'controller.force_input={damping = {kind = "normal_velocity"}}'
NONE = "controller.force_input.damping=none"


def _soft(k, c):
    return [f"plant.contact.stiffness={k}", f"plant.contact.damping={c}"]


def _compliant(k, c):
    return [f'plant.contact={{kind = "compliant", stiffness = {k}, damping = {c}}}']


HP5 = 'controller.force_input.damping={kind = "normal_velocity", filter_hz = 5.0, slope_time = 0.0}'
RAW = 'controller.force_input.damping={kind = "normal_velocity", slope_time = 0.0}'
ROWS = [
    ("ums2_realistic (1e6, c = 1000)", "normal_velocity (default)", "ums2_realistic", []),
    ("ums2_realistic (1e6, c = 1000)", "none", "ums2_realistic", [NONE]),
    ("ums2_realistic (1e6, c = 1000)", "normal_velocity, slope_time 0.05 s", "ums2_realistic",
     ["controller.force_input.damping.slope_time=0.05"]),
    ("ums2_realistic (1e6, c = 1000)", "normal_velocity, high-pass 5 Hz, no slope",
     "ums2_realistic", [HP5]),
    ("ums2_realistic (1e6, c = 1000)", "normal_velocity, no high-pass, no slope",
     "ums2_realistic", [RAW]),
    ("ums2_realistic (1e6, c = 1000)", "force_rate, k̂ = 1e6", "ums2_realistic",
     ['controller.force_input.damping={kind = "force_rate", stiffness = 1.0e6}']),
    ("ums2 on 3e5 N/m (c = 530, ζ = 0.15)", "normal_velocity (default)", "ums2_realistic",
     _soft(3.0e5, 530.0)),
    ("ums2 on 3e5 N/m (c = 530)", "normal_velocity, slope_time 0.05 s", "ums2_realistic",
     [*_soft(3.0e5, 530.0), "controller.force_input.damping.slope_time=0.05"]),
    ("ums2 on 3e5 N/m (c = 530)", "none", "ums2_realistic", [*_soft(3.0e5, 530.0), NONE]),
    ("ums2 on 3e5 N/m (c = 530)", "normal_velocity, high-pass 5 Hz, no slope",
     "ums2_realistic", [*_soft(3.0e5, 530.0), HP5]),
    ("ums2 on 3e6 N/m (c = 1680, ζ = 0.15)", "normal_velocity (default)", "ums2_realistic",
     _soft(3.0e6, 1680.0)),
    ("ums2 on 3e6 N/m (c = 1680)", "none", "ums2_realistic", [*_soft(3.0e6, 1680.0), NONE]),
    ("panda_realistic (2e5, c = 300)", "normal_velocity (default)", "panda_realistic", []),
    ("panda_realistic (2e5, c = 300)", "none", "panda_realistic", [NONE]),
    ("panda_realistic (2e5, c = 300)", "force_rate, k̂ = 2e5", "panda_realistic",
     ['controller.force_input.damping={kind = "force_rate", stiffness = 2.0e5}']),
    ("kinova_plane, 2e5 N/m, c = 94 (ζ = 0.15, f_d = 10 N)", "normal_velocity",
     "kinova_plane", [*_compliant(2.0e5, 94.0), NV]),
    ("kinova_plane, 2e5 N/m, c = 94", "none", "kinova_plane", _compliant(2.0e5, 94.0)),
    ("ur5_sphere, 1e6 N/m, c = 650 (ζ = 0.15, f_d = 15 N)", "normal_velocity", "ur5_sphere",
     [*_compliant(1.0e6, 650.0), NV]),
    ("ur5_sphere, 1e6 N/m, c = 650", "none", "ur5_sphere", _compliant(1.0e6, 650.0)),
    ("ums2_paper, MuJoCo (rigid)", "normal_velocity", "ums2_paper",
     ["plant.engine=mujoco", NV]),
    ("ums2_paper, MuJoCo (rigid)", "none", "ums2_paper", ["plant.engine=mujoco"]),
    ("ums2_paper (rigid)", "normal_velocity", "ums2_paper", [NV]),
    ("ums2_paper (rigid)", "none", "ums2_paper", []),
]


def measure(name, over):
    """The acceptance numbers of one run (rms without t < 0.1 s, and 1.9-2.1 s on the UMS-2)."""
    ex = build_experiment(Scenario.load(name, over))
    try:
        r = simulate(ex, analyse=False)
    except SimulationDiverged as err:
        return {"diverged_at_s": float(err.time)}
    t, ft, fd = r.t, r.f_true[:, 0], r.f_d[:, 0]
    mask = t >= 0.1
    if "ums2" in name:
        mask &= ~((t >= 1.9) & (t <= 2.1))
    ep = np.max(np.abs(r.e_p), axis=1)
    rms = np.sqrt(np.mean((ft[mask] - fd[mask]) ** 2)) / np.mean(np.abs(fd[mask]))
    events = getattr(ex.plant, "events", None)
    return {"min_f_true": float(ft[t >= 0.1].min()), "max_e_p_mm": 1e3 * float(ep[t >= 0.1].max()),
            "rms_pct": 100 * float(rms), "events": None if events is None else len(events)}


def main() -> None:
    """Run every row; rewrite the table in docs/sensing.md."""
    lines = ["| world | damping | min f_true (t ≥ 0.1 s) [N] | max \\|e_p\\| [mm] | "
             "rms(f_true − f_d) / mean f_d | contact events |", "|---|---|---|---|---|---|"]
    out = []
    for world, label, name, over in ROWS:
        m = measure(name, over)
        out.append({"world": world, "damping": label, "scenario": name, "overrides": over, **m})
        print(out[-1], flush=True)
        if "diverged_at_s" in m:
            lines.append(f"| {world} | {label} | diverged at t = {m['diverged_at_s']:.3g} s "
                         "| | | |")
            continue
        ev = "–" if m["events"] is None else str(m["events"])
        lines.append(f"| {world} | {label} | {m['min_f_true']:.2f} | {m['max_e_p_mm']:.3f} | "
                     f"{m['rms_pct']:.2f} % | {ev} |")
    with open("docs/figures/sensing/damping.json", "w") as fh:
        json.dump(out, fh, indent=1, ensure_ascii=False)
    rewrite_table("damping", lines)


if __name__ == "__main__":
    main()
