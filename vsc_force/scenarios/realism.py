"""The real-signal stages of one run: sensor, input conditioning, actuators, joint limits.

Built from ``[plant.sensor]``, ``[plant.contact]``, ``plant.torque_limits``,
``plant.joint_limits`` and ``[controller.force_input]`` by :func:`build_realism` (called by
the experiment builder) and used by :func:`~vsc_force.scenarios.simulation.simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.conditioning import ConditionedController, force_input_from_spec
from ..exceptions import ScenarioError
from ..plant.actuators import JointLimits, saturate, torque_limits_from_spec
from ..plant.sensor import ForceSensor, advance_sampling, sensor_from_spec
from ..validation import integer


@dataclass
class Realism:
    """What stands between the ideal plant and the ideal controller in one run.

    Attributes:
        sensor: The force sensor, or None when ideal.
        stage: The conditioned controller (its ``step`` replaces the controller's).
        torque_limits: ±limits the plant saturates at (nv), or None.
        joint_limits: The joint-limit watcher.
    """

    sensor: ForceSensor | None
    stage: ConditionedController
    torque_limits: np.ndarray | None
    joint_limits: JointLimits

    def reset(self) -> None:
        """Reset every stage."""
        if self.sensor is not None:
            self.sensor.reset()
        self.stage.reset()
        self.joint_limits.reset()

    def read(self, f_true_world: np.ndarray, T: np.ndarray, first: np.ndarray) -> np.ndarray:
        """The reading at a sample from the true world force F and the selection T."""
        if self.sensor is None:
            return T @ f_true_world
        return self.sensor.read(T @ self.sensor.filtered(f_true_world), first)

    def advance(self, plant, t, q, v, tau, dt, substeps, clipped: bool = False):
        """One sample of the plant under the saturated torque, then the joint limits.

        ``clipped``: τ comes from :attr:`stage`, which already clipped it to the limits.
        """
        if not clipped:
            tau, _ = saturate(tau, self.torque_limits)
        q, v = advance_sampling(plant, self.sensor, t, q, v, tau, dt, substeps)
        return self.joint_limits.apply(t + dt, q, v, plant)

    def summary(self) -> dict:
        """summary.json entries."""
        out = self.stage.summary()
        out["joint_limit_violations"] = self.joint_limits.summary()
        out["sensor_spikes"] = 0 if self.sensor is None else int(self.sensor.spike_count)
        return out

    def warnings(self) -> list[str]:
        """Warnings to print after a run (joint limits in ``warn`` mode)."""
        jl = self.joint_limits
        if jl.mode == "warn" and jl.count:
            return [f"joint limits: {jl.count} sample(s) with a joint outside its URDF range "
                    f"(first at t = {jl.first_time:.4g} s, joint {jl.first_joint!r}; joints "
                    f"{sorted(jl.joints)}); set plant.joint_limits = \"enforce\" to stop them"]
        return []


def build_realism(experiment) -> Realism:
    """The stages of an experiment's scenario (validates every key).

    Raises:
        ScenarioError: A bad key or value, named.
    """
    sc = experiment.scenario
    data = sc.data
    plant_spec, ctrl_spec = data["plant"], data["controller"]
    seed = integer(data.get("seed", 0), "seed", minimum=0, error=ScenarioError)
    spec = sensor_from_spec(plant_spec.get("sensor"))
    m = experiment.m
    sensor = None if spec.ideal else ForceSensor(spec, m, sc.sample_time, seed)
    limits = torque_limits_from_spec(plant_spec.get("torque_limits", "urdf"), experiment.robot)
    joints = JointLimits.build(plant_spec.get("joint_limits", "warn"), experiment.robot)
    times = np.linspace(0.0, sc.duration, 2001)
    f_d = np.array([experiment.force_trajectory(t)[0] for t in times])
    law = experiment.law if experiment.law is not None else experiment.controller
    gains = law.gains
    conditioning = force_input_from_spec(ctrl_spec.get("force_input"), m, f_d.min(axis=0),
                                         f_d.max(axis=0), gains.Kf, gains.boundary_layer,
                                         switching=law.kind == "vsc")
    stage = ConditionedController(law, conditioning, limits, sc.sample_time)
    return Realism(sensor=sensor, stage=stage, torque_limits=limits, joint_limits=joints)
