"""Tool axis task: keep the hammer along a commanded direction (vertical by default)."""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.residual import Residual
from breaker.kinematics.tasks.task import Task

#: Downward vertical in the base frame: the hammer at 90 degrees to the grid.
DOWN = (0.0, 0.0, -1.0)


class AxisTask(Task):
    """Align the unit tool axis ``a`` with a direction ``a*``.

    To first order ``a(q + dq) = a - [a]x J_rot dq``, so the task is
    ``-[a]x J_rot dq = gain (a* - a)``; rotation about the tool axis itself is left free. With
    a weight well above the position task's, it dominates: the axis is held whenever the
    limits allow it and the position is only approached as closely as that permits.

    Args:
        axis: Commanded direction in the base frame (normalised here).
        weight: Cost weight per unit (rad^2) of axis error.
        gain: Fraction of the error to remove in one step, in (0, 1].

    Raises:
        TaskError: A parameter is out of range.
    """

    def __init__(
        self,
        axis: np.ndarray | tuple[float, float, float] = DOWN,
        weight: float = 1e4,
        gain: float = 1.0,
    ):
        super().__init__(weight, gain)
        self.axis = np.array(DOWN)
        self._skew = np.zeros((3, 3))  # scratch for residual(), overwritten on every call
        self.set_axis(axis)

    def set_axis(self, axis: np.ndarray | tuple[float, float, float]) -> None:
        """Set the commanded direction.

        Raises:
            TaskError: Not three finite numbers of non-zero length.
        """
        a = np.asarray(axis, dtype=float)
        n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
        if not (math.isfinite(n) and n > 1e-9):
            raise TaskError("axis", axis, "three finite numbers, not all zero")
        self.axis = a / n

    def residual(self, configuration: Configuration) -> Residual:
        """``sqrt(w) (-[a]x J_rot dq - gain (a* - a))``."""
        sw, k = self._sqrt_w, self._sqrt_w * self.gain
        # on Python floats: three numbers, cheaper than numpy calls
        x0, x1, x2 = configuration.tool_axis.tolist()
        t0, t1, t2 = self.axis.tolist()
        a0, a1, a2 = sw * x0, sw * x1, sw * x2
        # -[a]x J_rot: each column w of J_rot becomes w x a (the zero diagonal is never written)
        skew = self._skew
        skew[0, 1], skew[0, 2] = a2, -a1
        skew[1, 0], skew[1, 2] = -a2, a0
        skew[2, 0], skew[2, 1] = a1, -a0
        b = np.array((k * (x0 - t0), k * (x1 - t1), k * (x2 - t2)))
        return Residual(skew.dot(configuration.J_rot), b)

    def error(self, configuration: Configuration) -> float:
        """Angle between the tool axis and the commanded direction (rad)."""
        c = float(configuration.tool_axis.dot(self.axis))
        return math.acos(1.0 if c > 1.0 else (-1.0 if c < -1.0 else c))  # (np.clip's result, NaN kept)
