"""Hop statistics of MuJoCo's stiff sliding contact under a constant push (no controller).

    PYTHONPATH=$PWD python benchmarks/mujoco_hops.py [--duration 0.5] [--timesteps]

The UMS-2 pushes its true wall (x - 0.3 y = 0, μ = 0.2) with τ = g + Jᵀ(30 N n̂) plus
15 N up the vertical joint, so the tool slides up the wall while pressing 30 N. Every
MuJoCo step's force (``Plant.force_listener``) is split into its normal part
f_n = F·n̂; the table gives the fraction of steps with f_n < 1 N ("hops"), the mean,
max and standard deviation of f_n, and the mean friction ratio |F_t| / f_n, for each
friction mode and cone, beside the rigid plant at the same samples. ``--timesteps``
prints instead the hop statistics against MuJoCo's timestep (elliptic cone, as MuJoCo has
it and with the cone correction), with the mean time between hops, the reading a 500 Hz
first-order sensor filter fed
by every step gives at the sample instants (its mean and standard deviation over the last
two thirds of the run) and MuJoCo's wall time per 1.25 ms sample.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane
from vsc_force.plant import MujocoPlant
from vsc_force.plant.front import Plant
from vsc_force.plant.mujoco_model import MujocoOptions

WALL = Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])
TS = 0.00125


def push(robot: Robot) -> np.ndarray:
    """The constant torque: hold 30 N against the wall and drive 15 N up it."""
    n = WALL.normal / np.linalg.norm(WALL.normal)
    t = robot.terms(np.zeros(2), np.zeros(2), "tool")
    return t.g + t.J.T @ (30.0 * n) + np.array([15.0, 0.0])


def stats(forces: np.ndarray) -> dict:
    """Hop statistics of world forces (k x 3) on the wall."""
    n = WALL.normal / np.linalg.norm(WALL.normal)
    fn = forces @ n
    ft = np.linalg.norm(forces - np.outer(fn, n), axis=1)
    pushing = fn > 1.0
    return {"hop_fraction": float(np.mean(~pushing)), "mean": float(np.mean(fn)),
            "max": float(np.max(fn)), "std": float(np.std(fn)),
            "friction_ratio": float(np.mean(ft[pushing] / fn[pushing])) if pushing.any()
            else float("nan")}


def run_mujoco(robot: Robot, options: MujocoOptions, duration: float,
               bandwidth_hz: float = 500.0) -> dict:
    """Step forces of one MuJoCo configuration, and the filtered reading at the samples."""
    plant = MujocoPlant(robot, "tool", [WALL], 0.2, options=options, check_at=np.zeros(2))
    steps: list[np.ndarray] = []
    plant.force_listener = lambda t, F: steps.append(F.copy())
    q, v, tau = np.zeros(2), np.zeros(2), push(robot)
    n = WALL.normal / np.linalg.norm(WALL.normal)
    decay = math.exp(-2.0 * math.pi * bandwidth_hz * plant.timestep)
    y, readings = 0.0, []
    start = time.perf_counter()
    for k in range(round(duration / TS)):
        first = len(steps)
        q, v = plant.advance(k * TS, q, v, tau, TS, 4)
        for F in steps[first:]:  # the sensor's exact filter step of a held input
            y = decay * y + (1.0 - decay) * float(F @ n)
        readings.append(y)
    cost = (time.perf_counter() - start) / round(duration / TS) * 1e6
    out = stats(np.array(steps))
    late = np.array(readings[len(readings) // 3:])
    out.update(speed=float(v[0]), reading_mean=float(late.mean()),
               reading_std=float(late.std()), cost_us=cost,
               hop_period=hop_period(np.array(steps) @ n, plant.timestep))
    return out


def hop_period(fn: np.ndarray, h: float) -> float:
    """Mean time between hops [s]; NaN without hops.

    The time between the starts of the contact runs (f_n > 1 N) in the last two thirds of
    the steps.
    """
    on = np.flatnonzero(fn > 1.0)
    starts = on[np.r_[True, np.diff(on) > 1]] if on.size else on
    starts = starts[starts > len(fn) // 3]
    return float(np.diff(starts).mean() * h) if len(starts) > 1 else float("nan")


def run_rigid(robot: Robot, duration: float) -> dict:
    """The rigid plant's force at every sample."""
    plant = Plant(robot, "tool", [WALL], 0.2)
    q, v, tau = np.zeros(2), np.zeros(2), push(robot)
    forces = []
    for k in range(round(duration / TS)):
        forces.append(plant.dynamics(k * TS, q, v, tau).F)
        q, v = plant.advance(k * TS, q, v, tau, TS, 4)
    out = stats(np.array(forces))
    out["speed"] = float(v[0])
    return out


POINT_MASS = """<mujoco><option timestep="0.0003125" cone="{cone}"/><worldbody>
<geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="0"/>
<body pos="0 0 0.001"><joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
<geom name="ball" type="sphere" size="0.001" mass="10" contype="0" conaffinity="0"/></body>
</worldbody><contact><pair geom1="ball" geom2="floor" condim="3" friction="0.2 0.2 0 0 0"
solref="0.002 1" solimp="0.99 0.99 0.001 0.5 2"/></contact></mujoco>"""


def corrected_step(mujoco, m, d, iterations: int = 20) -> None:
    """``mj_step`` (Euler) with the elliptic cone's separating term out of the normal rows.

    An independent, plain fixed-point version of ``MujocoEngine._correct``: each contact's
    normal reference is lowered by T = ‖μ ⊙ (J_t q̈ − a_ref,t)‖ of the last solve.
    """
    mujoco.mj_step1(m, d)
    base = np.array(d.efc_aref)
    mujoco.mj_fwdActuation(m, d)
    mujoco.mj_fwdAcceleration(m, d)
    mujoco.mj_fwdConstraint(m, d)
    jv = np.zeros(d.nefc)
    for _ in range(iterations):
        mujoco.mj_mulJacVec(m, d, jv, d.qacc)
        for c in range(d.ncon):
            s, n = int(d.contact.efc_address[c]), int(d.contact.dim[c])
            if s >= 0 and n > 1:
                d.efc_aref[s] = base[s] - np.linalg.norm(
                    d.contact.friction[c][:n - 1] * (jv[s + 1:s + n] - base[s + 1:s + n]))
        mujoco.mj_fwdConstraint(m, d)
    mujoco.mj_Euler(m, d)


def run_point_mass(cone: str, duration: float, corrected: bool = False) -> dict:
    """A bare MJCF point mass sliding on a floor, without the robot or the project's code.

    10 kg, 300 N down (gravity included), 80 N along, μ = 0.2, the plant's solref/solimp;
    ``corrected``: each step is :func:`corrected_step` (elliptic cone).
    """
    import mujoco

    m = mujoco.MjModel.from_xml_string(POINT_MASS.format(cone=cone))
    d = mujoco.MjData(m)
    d.qvel[0] = 0.2
    f6, forces = np.zeros(6), []
    for _ in range(round(duration / m.opt.timestep)):
        d.qfrc_applied[:] = [80.0, -300.0 + 10.0 * 9.81]
        if corrected:
            corrected_step(mujoco, m, d)
        else:
            mujoco.mj_step(m, d)
        F = np.zeros(3)
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, f6)
            F += d.contact.frame[c].reshape(3, 3).T @ f6[:3]
        forces.append(F)
    fn = np.array(forces)[:, 2]
    ft = np.abs(np.array(forces)[:, 0])
    pushing = fn > 1.0
    return {"hop_fraction": float(np.mean(~pushing)), "mean": float(np.mean(fn)),
            "max": float(np.max(fn)), "std": float(np.std(fn)),
            "friction_ratio": float(np.mean(ft[pushing] / fn[pushing])),
            "speed": float(d.qvel[0])}


UNCORRECTED = {"cone_correction": False}
CASES = [
    ("explicit", {}),
    ("contact, pyramidal", {"friction": "contact", "cone": "pyramidal", **UNCORRECTED}),
    ("contact, elliptic", {"friction": "contact", **UNCORRECTED}),
    ("contact, elliptic, impratio 100", {"friction": "contact", "impratio": 100.0,
                                         **UNCORRECTED}),
    ("contact, elliptic, solref 0.02 s", {"friction": "contact", "solref": (0.02, 1.0),
                                          **UNCORRECTED}),
    ("contact, elliptic, corrected (default)", {"friction": "contact"}),
]
TIMESTEPS = (TS / 4, TS / 10, TS / 20, TS / 40, TS / 80)  # 312.5 µs ... 15.6 µs


def timestep_table(robot: Robot, duration: float) -> None:
    """Print the hop statistics against MuJoCo's timestep (elliptic cone)."""
    print("| timestep [µs] | solref τ_c [s] | cone correction | steps with f_n < 1 N | "
          "max/mean f_n | hop period [ms] | reading at the samples: mean, std [N] | "
          "µs per sample |")
    print("|---|---|---|---|---|---|---|---|")
    for h in TIMESTEPS:
        for tc, corrected in ((0.002, False), (2.0 * h, False), (0.002, True)):
            if corrected and h < TS / 20:
                continue
            r = run_mujoco(robot, MujocoOptions(friction="contact", timestep=h,
                                                solref=(tc, 1.0),
                                                cone_correction=corrected), duration)
            print(f"| {1e6 * h:.2f} | {tc:.3g} | {'yes' if corrected else 'no'} | "
                  f"{100 * r['hop_fraction']:.1f} % | {r['max'] / r['mean']:.1f} | "
                  f"{1e3 * r['hop_period']:.2f} | "
                  f"{r['reading_mean']:.2f}, {r['reading_std']:.2f} | {r['cost_us']:.0f} |",
                  flush=True)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--timesteps", action="store_true",
                    help="the hop statistics against MuJoCo's timestep instead")
    args = ap.parse_args()
    robot = Robot.load("ums2", gravity=[0.0, -9.8, 0.0])
    if args.timesteps:
        timestep_table(robot, args.duration)
        return
    print("| plant | steps with f_n < 1 N | mean f_n [N] | max f_n [N] | std f_n [N] | "
          "mean abs(F_t)/f_n | sliding speed at the end [m/s] |")
    print("|---|---|---|---|---|---|---|")
    rows = [("rigid (per sample)", run_rigid(robot, args.duration))]
    for label, spec in CASES:
        rows.append((f"MuJoCo {label}", run_mujoco(robot, MujocoOptions(**spec),
                                                   args.duration)))
    for cone in ("pyramidal", "elliptic"):
        rows.append((f"bare MJCF point mass, {cone} (no robot)", run_point_mass(
            cone, args.duration)))
    rows.append(("bare MJCF point mass, elliptic, corrected (no robot)", run_point_mass(
        "elliptic", args.duration, corrected=True)))
    for label, r in rows:
        print(f"| {label} | {100 * r['hop_fraction']:.1f} % | {r['mean']:.2f} | "
              f"{r['max']:.1f} | {r['std']:.2f} | {r['friction_ratio']:.3f} | "
              f"{r['speed']:.4f} |", flush=True)


if __name__ == "__main__":
    main()
