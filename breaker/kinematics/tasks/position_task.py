"""Tool tip position task."""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.residual import Residual
from breaker.kinematics.tasks.task import Task


class PositionTask(Task):
    """Bring the tool tip to a target position: ``J_tool dq = gain (p* - p)``.

    Args:
        target: Tool tip target (x, y, z) in the base frame (m).
        weight: Cost weight per m^2 of error.
        gain: Fraction of the error to remove in one step, in (0, 1].

    Raises:
        TaskError: A parameter is out of range.
    """

    def __init__(self, target: np.ndarray | None = None, weight: float = 1.0, gain: float = 1.0):
        super().__init__(weight, gain)
        self.target = np.zeros(3)
        if target is not None:
            self.set_target(target)

    def set_target(self, target: np.ndarray) -> None:
        """Set the target (x, y, z) (m).

        Raises:
            TaskError: Not three finite numbers.
        """
        t = np.array(target, dtype=float)
        # (three numbers: the finiteness check on Python floats is cheaper than in numpy)
        if t.shape != (3,) or not all(map(math.isfinite, t.tolist())):
            raise TaskError("target", target, "three finite numbers (x, y, z) in m")
        self.target = t

    def residual(self, configuration: Configuration) -> Residual:
        """``sqrt(w) (J_tool dq - gain (p* - p))``."""
        sw, k = self._sqrt_w, self._sqrt_w * self.gain
        A, e = configuration.J_tool, configuration.tool_position - self.target
        # a factor of exactly 1 (the default weight and gain) changes nothing: skip its product
        return Residual(A if sw == 1.0 else sw * A, e if k == 1.0 else k * e)

    def error(self, configuration: Configuration) -> float:
        """Distance from the tool tip to the target (m)."""
        return float(np.linalg.norm(self.target - configuration.tool_position))
