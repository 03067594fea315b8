"""Base class of IK tasks: objectives on the joint step."""

from __future__ import annotations

import abc
import math

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.objective import Objective
from breaker.kinematics.residual import Residual


class Task(abc.ABC):
    """A weighted least-squares objective ``weight * |J dq - gain * e|^2`` on the step ``dq``.

    Subclasses implement :meth:`residual` (``A = sqrt(weight) J``, ``b = -sqrt(weight) gain e``);
    :meth:`objective` follows from it. A task that is not a least-squares term may override
    :meth:`objective` instead and return None from :meth:`residual`.

    Args:
        weight: Cost weight (>= 0, per unit of the task's error squared).
        gain: Fraction of the error to remove in one step, in (0, 1].

    Raises:
        TaskError: ``weight`` or ``gain`` is out of range.
    """

    def __init__(self, weight: float, gain: float = 1.0):
        if not (math.isfinite(weight) and weight >= 0.0):
            raise TaskError("weight", weight, "a finite number >= 0")
        if not (math.isfinite(gain) and 0.0 < gain <= 1.0):
            raise TaskError("gain", gain, "a number in (0, 1]")
        self.weight = float(weight)
        self.gain = float(gain)
        self._sqrt_w = math.sqrt(self.weight)

    @abc.abstractmethod
    def residual(self, configuration: Configuration) -> Residual | None:
        """The task as a residual ``A dq + b`` (weights folded in), or None."""

    def objective(self, configuration: Configuration) -> Objective:
        """The task's cost ``0.5 dq^T H dq + c^T dq`` at ``configuration`` (twice the residual's
        squared norm, constant dropped)."""
        r = self.residual(configuration)
        if r is None:
            raise NotImplementedError(
                f"{type(self).__name__} defines neither residual nor objective"
            )
        At = r.A.T
        return Objective(At.dot(r.A), At.dot(r.b))

    @abc.abstractmethod
    def error(self, configuration: Configuration) -> float:
        """The size of the task's error at ``configuration`` (the task's unit)."""
