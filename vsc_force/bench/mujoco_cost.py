"""The MuJoCo engine's time per control sample against MuJoCo itself (``mujoco_ratio``).

``mujoco_us`` is one :meth:`MujocoPlant.advance` over a control sample on the robot's
closed-loop states with ``friction = "contact"`` and its cone correction (the default);
``mujoco_ratio`` divides it by a plain loop of ``mj_step`` over the same model, the same
number of steps and the same states and torques: the engine's cost beyond MuJoCo's own.
``mujoco_raw_ratio`` is the same with MuJoCo's contact uncorrected
(``cone_correction = false``). Each ratio is the median of per-round ratios, the engine
and the plain loop timed back to back in every round, on the thread's CPU time (both run
in this thread; a shared machine's waits for a core are left out).
"""

from __future__ import annotations

import statistics
import time

from ..exceptions import VscForceError


def _plain_loop(plant, args) -> float:
    """Seconds of ``mj_step`` loops over the samples of ``args``, on a copy of the data."""
    engine = plant.backend  # the front's MuJoCo engine
    mujoco = engine._mj
    model = engine.world.model
    data = mujoco.MjData(model)
    n = max(1, round(args[0][4] / plant.timestep))
    model.opt.timestep = args[0][4] / n
    qpos = [plant.world.qpos(a[1]) for a in args]
    start = time.thread_time()
    for a, x in zip(args, qpos, strict=True):
        data.qpos[:] = x
        data.qvel[:] = a[2]
        data.qfrc_applied[:] = a[3]
        for _ in range(n):
            mujoco.mj_step(model, data)
    return time.thread_time() - start


def _engine(plant, args) -> float:
    plant.reset()
    start = time.thread_time()
    for a in args:
        plant.advance(*a)
    return time.thread_time() - start


def mujoco_costs(case, rounds: int = 5, samples: int = 32) -> dict:
    """``mujoco_us``, ``mujoco_ratio``, ``mujoco_raw_us``, ``mujoco_raw_ratio`` of a case.

    Args:
        case: A :class:`~vsc_force.bench.core.Case` with its closed-loop states.
        rounds: Timed rounds (after one warm-up).
        samples: Control samples per timed block (the states cycled).

    Returns:
        The four values (None where the MuJoCo plant cannot be built, with a ``note``).
    """
    from ..plant.mujoco_plant import build_mujoco_plant

    ex = case.experiment
    sc = ex.scenario
    out: dict = dict.fromkeys(("mujoco_us", "mujoco_ratio", "mujoco_raw_us",
                               "mujoco_raw_ratio"))
    plants = {}
    for key, corrected in (("mujoco", True), ("mujoco_raw", False)):
        spec = dict(sc.data["plant"])
        spec["mujoco"] = {**(spec.get("mujoco") or {}), "friction": "contact",
                          "cone_correction": corrected}
        try:
            plants[key] = build_mujoco_plant(spec, ex.robot, ex.frame, ex.plant.surfaces,
                                             ex.plant.disturbance, sc.sample_time,
                                             sc.substeps, ex.q0)
        except (VscForceError, ImportError) as err:
            out["mujoco_note"] = f"MuJoCo plant unavailable ({' '.join(str(err).split())[:80]})"
            return out
    states = case.states
    args = [(k * sc.sample_time, *states[k % len(states)][1:3], states[k % len(states)][4],
             sc.sample_time, sc.substeps) for k in range(samples)]
    plain_args = [(a[0], a[1], a[2], a[3], a[4]) for a in args]
    ratios: dict[str, list[float]] = {key: [] for key in plants}
    times: dict[str, list[float]] = {key: [] for key in plants}
    for r in range(rounds + 1):
        for key, plant in plants.items():
            try:
                engine = _engine(plant, args)
            except VscForceError as err:
                out[f"{key}_note"] = f"engine run failed ({' '.join(str(err).split())[:80]})"
                continue
            plain = _plain_loop(plant, plain_args)
            if r:
                times[key].append(1e6 * engine / samples)
                ratios[key].append(engine / plain)
    for key in plants:
        if times[key]:
            out[f"{key}_us"] = statistics.median(times[key])
            out[f"{key}_ratio"] = statistics.median(ratios[key])
    return out
