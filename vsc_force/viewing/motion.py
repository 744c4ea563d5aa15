"""A recorded contact motion as plain arrays, checked once and sampled for display.

The viewer takes a run as arrays over N samples: times t (N) [s], configurations q
(N x nq), and optionally the contact point (N x 3) [m], the measured contact force on
the environment (N x 3) [N] and the desired force (N x 3) [N], all in world coordinates.
:class:`ContactMotion` checks their shapes and picks the samples shown at a given frame
rate (:meth:`ContactMotion.frame_indices`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInput
from ..model.robot import Robot


@dataclass(frozen=True, eq=False)
class ContactMotion:
    """Arrays of one run, checked.

    Attributes:
        t: Sample times, non-decreasing (N) [s].
        q: Configurations (N x nq).
        contact_points: Contact-point positions (N x 3) [m]; the contact frame's
            origin when not given.
        force: Measured contact force on the environment (N x 3) [N], or None. Rows
            with non-finite entries are "no measurement" (no arrow).
        desired_force: Desired contact force (N x 3) [N], or None (same convention).
    """

    t: np.ndarray
    q: np.ndarray
    contact_points: np.ndarray
    force: np.ndarray | None = None
    desired_force: np.ndarray | None = None

    @classmethod
    def from_arrays(cls, robot: Robot, frame: str, t, q, *, contact_points=None,
                    force=None, desired_force=None) -> ContactMotion:
        """Check the arrays of a run against the robot and the contact frame.

        Raises:
            UnknownFrame: ``frame`` is not a frame of the robot.
            InvalidInput: A shape is wrong, t is not finite and non-decreasing, q or the
                contact points are not finite.
        """
        robot.frame_id(frame)
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise InvalidInput(f"t must be a non-empty 1-D array of times [s], got shape "
                               f"{t.shape}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise InvalidInput("t must be finite and non-decreasing")
        n = t.size
        q = np.asarray(q, dtype=float)
        if q.shape != (n, robot.nq):
            raise InvalidInput(f"q must have shape (len(t), nq) = ({n}, {robot.nq}), got "
                               f"{q.shape}")
        if not np.all(np.isfinite(q)):
            raise InvalidInput("q must be finite")
        if contact_points is None:
            contact_points = np.array([robot.frame_position(qi, frame) for qi in q])
        contact_points = _rows3(contact_points, n, "contact_points")
        if not np.all(np.isfinite(contact_points)):
            raise InvalidInput("contact_points must be finite")
        force = None if force is None else _rows3(force, n, "force")
        desired = None if desired_force is None else _rows3(desired_force, n, "desired_force")
        return cls(t=t, q=q, contact_points=contact_points, force=force,
                   desired_force=desired)

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    def frame_indices(self, rate: float) -> np.ndarray:
        """Indices of the samples nearest to a grid of ``rate`` frames per simulated second.

        The grid is t[0] + k / rate; the first and last samples are always included and
        no sample appears twice, so a run sampled more sparsely than ``rate`` keeps all of
        its samples.

        Args:
            rate: Frames per second of simulated time [1/s], positive.

        Raises:
            InvalidInput: The rate is not positive.
        """
        if not np.isfinite(rate) or rate <= 0:
            raise InvalidInput(f"the frame rate must be positive [1/s], got {rate!r}")
        t = self.t
        count = int(np.floor(self.duration * rate + 1e-9)) + 1
        grid = t[0] + np.arange(count) / rate
        right = np.clip(np.searchsorted(t, grid), 0, t.size - 1)
        left = np.clip(right - 1, 0, t.size - 1)
        nearest = np.where(np.abs(t[left] - grid) <= np.abs(t[right] - grid), left, right)
        return np.unique(np.concatenate([[0], nearest, [t.size - 1]]))


def _rows3(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n, 3):
        raise InvalidInput(f"{name} must have shape (len(t), 3) = ({n}, 3), got {arr.shape}")
    return arr
