"""Generated serial chains (nv = 2 ... 32 revolute joints) for the scaling benchmarks.

``vsc-force bench`` times them beside the built-in arms (docs/performance.md); the tests
use them to cover many joint counts with the compiled controller step.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..exceptions import InvalidInput

CHAIN_REACH = 0.9      # [m] total length of the links
CHAIN_MASS = 6.0       # [kg] total mass of the links
_CHAIN_RADIUS = 0.03   # [m] links are solid rods of this radius
_CHAIN_AXES = {2: "yy", 4: "zyyy"}
_CHAIN_PATTERN = "zyyxyx"  # yaw, shoulder, elbow, roll, pitch, roll, then repeated


def chain_axes(nv: int) -> str:
    """The joint axes of the nv-joint chain, one letter (x, y, z) per joint."""
    if nv in _CHAIN_AXES:
        return _CHAIN_AXES[nv]
    if nv < 6:
        raise InvalidInput(f"chains have nv in {sorted(_CHAIN_AXES)} or nv >= 6, got {nv}")
    return (_CHAIN_PATTERN * (nv // 6 + 1))[:nv]


def chain_urdf(nv: int) -> str:
    """URDF of a serial chain of nv revolute joints (rod links along x, tip frame "tip").

    Link i has length l = ``CHAIN_REACH``/nv and mass ``CHAIN_MASS``/nv, a solid rod of
    radius 3 cm along its x axis; joint i + 1 sits at its end. The axes follow
    :func:`chain_axes`. The fixed frame ``tip`` is at the end of the last link.
    """
    axes = chain_axes(nv)
    length, mass, r = CHAIN_REACH / nv, CHAIN_MASS / nv, _CHAIN_RADIUS
    ixx = 0.5 * mass * r * r
    iyy = mass * (3 * r * r + length * length) / 12.0
    vec = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}
    parts = [f'<?xml version="1.0"?>\n<robot name="chain{nv}">', '  <link name="base"/>']
    parent = "base"
    for i, axis in enumerate(axes, start=1):
        origin = "0 0 0" if i == 1 else f"{length:.12g} 0 0"
        parts += [
            f'  <link name="l{i}"><inertial><origin xyz="{length / 2:.12g} 0 0"/>'
            f'<mass value="{mass:.12g}"/><inertia ixx="{ixx:.12g}" ixy="0" ixz="0" '
            f'iyy="{iyy:.12g}" iyz="0" izz="{iyy:.12g}"/></inertial></link>',
            f'  <joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="{origin}"/><axis xyz="{vec[axis]}"/>'
            '<limit lower="-6.3" upper="6.3" effort="1000" velocity="100"/></joint>',
        ]
        parent = f"l{i}"
    parts += ['  <link name="tip"/>',
              f'  <joint name="tip_joint" type="fixed"><parent link="{parent}"/>'
              f'<child link="tip"/><origin xyz="{length:.12g} 0 0"/></joint>', "</robot>"]
    return "\n".join(parts) + "\n"


def chain_start(nv: int) -> dict[str, float]:
    """Start joint values [rad] of the nv-joint chain: bent, tip below the base."""
    axes = chain_axes(nv)
    pitch = [i for i, a in enumerate(axes) if a == "y"]
    values = {}
    for i, axis in enumerate(axes):
        if axis == "y":
            # the pitch joints share a 100 deg bend (the tip points down and forward),
            # the first one leaning forward
            values[f"j{i + 1}"] = math.radians(100.0) / len(pitch) * (1.4 if i == pitch[0]
                                                                       else 0.9)
        elif axis == "z":
            values[f"j{i + 1}"] = 0.15 * (1 + i % 3)
        else:
            values[f"j{i + 1}"] = 0.25 * (-1) ** i
    return values


def chain_free_joints(nv: int) -> tuple[int, ...]:
    """The 6 joints (1-based) the default Ψ of an nv ≥ 6 chain leaves free.

    The others are the redundancy components of Ψ. Two at the base, two in the middle,
    the last two: J_q is then well conditioned at :func:`chain_start` (cond(J_q) ≈ 30,
    120 and 300 for nv = 8, 16 and 32); with the first six free it is ≈ 2e3 for nv = 16
    and the closed loop diverges for nv = 32.
    """
    h = nv // 2
    return (1, 2, h + 1, h + 2, nv - 1, nv)


def chain_scenario(nv: int, folder: Path | str) -> dict:
    """A scenario document: the nv-joint chain presses 10 N on a plane under its tip.

    The URDF is written to ``folder``. The true plane is tilted 2 deg from the estimate
    and has friction μ = 0.1 (estimate 0); the bounds are given (not computed). Ψ is the
    tip's position along x (nv = 2); x, y and the shoulder j2 (nv = 4); the arm default
    with every joint but those of :func:`chain_free_joints` as a redundancy component
    (nv ≥ 6). The tip moves on a circle of 2 cm radius (a 2 cm cosine along x for
    nv = 2), starting from rest.
    """
    from .robot import Robot

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"chain{nv}.urdf"
    path.write_text(chain_urdf(nv), encoding="utf-8")
    start = chain_start(nv)
    robot = Robot.load(path)
    p0 = robot.frame_position(robot.configuration(start), "tip")
    point = [float(x) for x in p0]
    plane = {"kind": "plane", "point": point, "normal": [0.0, 0.0, -1.0]}
    controller: dict = {
        "kind": "vsc", "surfaces": [dict(plane)], "force": {"kind": "normal"},
        "Kf": 0.2, "Kp": 20.0, "Ks": 10.0, "eps1": 1.0, "boundary_layer": 0.1,
        # The model is exact; the plane's 2 deg tilt and the friction are not.
        "bounds": {"delta_M": 0.0, "delta_C": 0.0, "delta_g": 0.0, "delta_B": 0.15,
                   "delta_F": 0.0, "gamma": 0.05},
    }
    if nv == 2:
        controller["coordinates"] = [{"kind": "position", "direction": [1.0, 0.0, 0.0],
                                      "origin": point}]
        position = {"kind": "cosine", "offset": [0.0], "amplitude": [0.02],
                    "omega": math.pi, "origin": "start"}
    else:
        if nv == 4:
            controller["coordinates"] = [
                {"kind": "position", "direction": [1.0, 0.0, 0.0], "origin": point},
                {"kind": "position", "direction": [0.0, 1.0, 0.0], "origin": point},
                {"kind": "joint", "joint": "j2"}]
        else:
            controller["coordinates"] = "default"
            free = chain_free_joints(nv)
            controller["redundant_joints"] = [f"j{i}" for i in range(1, nv + 1)
                                              if i not in free]
        position = {"kind": "circle", "center": 0.0, "radius": 0.02, "period": 2.0,
                    "ramp": 0.5, "origin": "start"}
    return {
        "name": f"chain{nv}", "description": f"generated {nv}-joint chain on a plane",
        "duration": 2.0, "sample_time": 0.00125, "substeps": 4,
        "robot": {"model": str(path), "contact_frame": "tip", "locked_joints": []},
        "plant": {"friction": 0.1, "sliding_regularization": 0.002,
                  "surfaces": [{**plane, "tilt": 2.0, "tilt_axis": [0.0, 1.0, 0.0]}]},
        "controller": controller,
        "trajectory": {"position": position,
                       "force": {"kind": "constant", "value": [10.0]}},
        "initial": {"q": start},
    }
