"""Real actuators and joints: torque saturation and joint-limit handling.

``plant.torque_limits`` is ``"urdf"`` (the model's effort limits, the default), a list of
nv limits [N or N m] or ``"none"``; the plant receives τ clipped to ±limit.
``plant.joint_limits`` is ``"warn"`` (default: count the samples outside the URDF range),
``"enforce"`` (after each sample a joint beyond a limit is put back on it and its
outward velocity removed: an inelastic stop, applied as a projection at the sample) or
``"ignore"``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ScenarioError
from ..kernels import loop_kernels
from ..model.robot import Robot
from ..validation import vector

JOINT_LIMIT_MODES = ("warn", "enforce", "ignore")


def torque_limits_from_spec(spec, robot: Robot, key: str = "plant.torque_limits"):
    """The torque limits (nv) [N or N m], ``inf`` where a joint has none, or None.

    Raises:
        ScenarioError: Not ``"urdf"``, ``"none"`` or a list of nv positive numbers.
    """
    nv = robot.nv
    if isinstance(spec, str):
        if spec == "none":
            return None
        if spec == "urdf":
            effort = np.array(robot.model.effortLimit, dtype=float).reshape(-1)[:nv]
            effort = np.where(np.isfinite(effort) & (effort > 0.0), effort, np.inf)
            return None if np.all(np.isinf(effort)) else effort
        raise ScenarioError(f"{key}: expected \"urdf\", \"none\" or a list of {nv} positive "
                            f"limits, got {spec!r}")
    return vector(spec, key, nv, positive=True, error=ScenarioError)


def saturate(tau: np.ndarray, limits: np.ndarray | None) -> tuple[np.ndarray, bool]:
    """(τ clipped to ±limits, whether any entry was clipped)."""
    if limits is None:
        return tau, False
    out = np.minimum(tau, limits)  # the ufuncs themselves: np.clip costs twice as much
    np.maximum(out, -limits, out=out)
    return out, bool((out != tau).any())


def saturation_fraction(tau: np.ndarray, limits: np.ndarray | None) -> float | None:
    """Fraction of samples in which some commanded |τ_i| exceeds its limit [-].

    Args:
        tau: Commanded torques, one row per sample (n × nv) [N or N m].
        limits: The ±limits the actuators saturate at (nv), or None (no limits).

    Returns:
        The fraction in [0, 1], or None without limits.
    """
    if limits is None or len(tau) == 0:
        return None
    return float(np.mean(np.any(np.abs(tau) > limits, axis=1)))


@dataclass
class JointLimits:
    """The URDF's position limits of the 1-dof joints and what to do beyond them.

    Attributes:
        mode: ``"warn"``, ``"enforce"`` or ``"ignore"``.
        names: Joint names.
        iq: Configuration index of each joint.
        iv: Velocity index of each joint.
        lower: Lower limits [m or rad].
        upper: Upper limits.
        count: Samples with a joint outside its range.
        first_time: Time of the first such sample [s].
        first_joint: Name of the joint then.
    """

    mode: str
    names: list[str]
    iq: np.ndarray
    iv: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    count: int = 0
    first_time: float | None = None
    first_joint: str | None = None
    joints: set = field(default_factory=set)

    @classmethod
    def build(cls, mode, robot: Robot, key: str = "plant.joint_limits") -> JointLimits:
        """The limits of ``robot`` (joints with nq = nv = 1 and finite limits)."""
        if mode not in JOINT_LIMIT_MODES:
            raise ScenarioError(f"{key}: expected one of {list(JOINT_LIMIT_MODES)}, got "
                                f"{mode!r}")
        model = robot.model
        names, iq, iv, lo, hi = [], [], [], [], []
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nq != 1 or joint.nv != 1:
                continue
            a, b = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if not (np.isfinite(a) and np.isfinite(b) and a < b):
                continue
            names.append(model.names[j])
            iq.append(joint.idx_q)
            iv.append(joint.idx_v)
            lo.append(a)
            hi.append(b)
        return cls(mode=mode, names=names, iq=np.array(iq, dtype=int),
                   iv=np.array(iv, dtype=int), lower=np.array(lo), upper=np.array(hi))

    def reset(self) -> None:
        """Clear the counts."""
        self.count, self.first_time, self.first_joint = 0, None, None
        self.joints = set()

    def apply(self, t: float, q: np.ndarray, v: np.ndarray, plant=None):
        """Count (and, when enforcing, undo) a limit violation at the sample (q, v) at t.

        Returns:
            (q, v): unchanged unless enforcing; then the joint sits on its limit with no
            outward velocity, and v is made consistent with the active contacts.
        """
        if self.mode == "ignore" or not self.names:
            return q, v
        q = np.ascontiguousarray(q, dtype=float)
        if loop_kernels.within(q, self.iq, self.lower, self.upper):  # the common case
            return q, v
        x = q[self.iq]
        low, high = x < self.lower, x > self.upper
        out = low | high
        if not np.any(out):
            return q, v
        self.count += 1
        bad = [self.names[i] for i in np.flatnonzero(out)]
        self.joints.update(bad)
        if self.first_time is None:
            self.first_time, self.first_joint = float(t), bad[0]
        if self.mode != "enforce":
            return q, v
        q, v = q.copy(), v.copy()
        q[self.iq] = np.clip(x, self.lower, self.upper)
        w = v[self.iv]
        w = np.where(low & (w < 0.0), 0.0, w)
        w = np.where(high & (w > 0.0), 0.0, w)
        v[self.iv] = w
        if plant is not None and hasattr(plant, "consistent_velocity"):
            v = plant.consistent_velocity(q, v)
            v[self.iv] = np.where((low & (v[self.iv] < 0)) | (high & (v[self.iv] > 0)), 0.0,
                                  v[self.iv])
        return q, v

    def summary(self) -> dict:
        """``joint_limit_violations`` of summary.json."""
        return {"count": int(self.count), "first_time": self.first_time,
                "first_joint": self.first_joint, "joints": sorted(self.joints),
                "mode": self.mode}
