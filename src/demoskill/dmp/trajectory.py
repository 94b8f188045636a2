"""The planned trajectory a DMP returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A time-stamped plan.

    Attributes
    ----------
    times : (m,) seconds from the plan's start, uniform with the plan's ``dt``.
    positions : (m, d) the planned values (for poses x y z qx qy qz qw [gripper], unit
        quaternions).
    velocities : (m, d) time derivatives of the columns of ``positions`` (units per second;
        for quaternion columns ``q̇ = ½ ω ⊗ q``).
    accelerations : (m, d) second time derivatives.
    converged : whether the plan reached its goal: always with the default goal-reaching
        phase (the last sample is the goal); with ``arrival="spring"``, whether every dimension
        ended within its threshold (``False``: the plan stopped at ``max_duration``).
    channels : names of the columns, if known.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    converged: bool = True
    channels: tuple[str, ...] | None = None

    @property
    def n_steps(self) -> int:
        """Number of samples m."""
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last sample, seconds."""
        return float(self.times[-1])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (lists of floats)."""
        return {
            "times": self.times.tolist(),
            "positions": self.positions.tolist(),
            "velocities": self.velocities.tolist(),
            "accelerations": self.accelerations.tolist(),
            "converged": bool(self.converged),
            "channels": None if self.channels is None else list(self.channels),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Trajectory:
        """Inverse of :meth:`to_dict`."""
        channels = data.get("channels")
        return cls(
            times=np.asarray(data["times"], dtype=float),
            positions=np.asarray(data["positions"], dtype=float),
            velocities=np.asarray(data["velocities"], dtype=float),
            accelerations=np.asarray(data["accelerations"], dtype=float),
            converged=bool(data.get("converged", True)),
            channels=None if channels is None else tuple(channels),
        )
