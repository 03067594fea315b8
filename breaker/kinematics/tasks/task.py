"""Base class of IK tasks: objectives on the joint step."""

from __future__ import annotations

import abc
import math

from breaker.errors import BreakerError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.objective import Objective


class TaskError(BreakerError):
    """A task parameter is invalid.

    Attributes:
        name: The parameter.
        value: The offending value.
        allowed: What is allowed.
    """

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"task parameter {name!r} is {value!r}; allowed: {allowed}")


class Task(abc.ABC):
    """A weighted least-squares objective ``weight * |A dq - gain * e|^2`` on the step ``dq``.

    Args:
        weight: Cost weight (>= 0, in units that make the cost dimensionless per unit error).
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

    @abc.abstractmethod
    def objective(self, configuration: Configuration) -> Objective:
        """The task's cost on the joint step at ``configuration``."""

    @abc.abstractmethod
    def error(self, configuration: Configuration) -> float:
        """The size of the task's error at ``configuration`` (the task's unit)."""
