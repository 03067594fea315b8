"""IK tasks: each returns an :class:`~breaker.kinematics.objective.Objective` ``(H, c)``, built
from its least-squares :class:`~breaker.kinematics.residual.Residual` ``(A, b)``."""

from breaker.kinematics.tasks.axis_task import DOWN, AxisTask
from breaker.kinematics.tasks.position_task import PositionTask
from breaker.kinematics.tasks.posture_task import PostureTask
from breaker.kinematics.tasks.task import Task

__all__ = ["DOWN", "AxisTask", "PositionTask", "PostureTask", "Task"]
