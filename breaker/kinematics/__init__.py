"""Layer 2: kinematics tools on top of the boom model.

Closed-form inverse kinematics for booms of the thesis' structure, QP differential IK for any
boom (tasks and limits as small classes, stacked by one solver) and the vertical-hammer workspace.
The site description lives in the model layer (:mod:`breaker.model.site`).
"""

from breaker.kinematics.backends import available_backends, default_backend_name, make_backend
from breaker.kinematics.closed_form import VERTICAL_PITCH, ClosedFormIK
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.ik_result import VERTICAL_TOLERANCE, IkResult, IkStep
from breaker.kinematics.limits import (
    FloorLimit,
    JointLimit,
    Limit,
    StrokeLimit,
    StrokeRateLimit,
    VelocityLimit,
)
from breaker.kinematics.objective import Objective
from breaker.kinematics.qp_ik import QpIK
from breaker.kinematics.tasks import DOWN, AxisTask, PositionTask, PostureTask, Task

__all__ = [
    "DOWN",
    "VERTICAL_PITCH",
    "VERTICAL_TOLERANCE",
    "AxisTask",
    "ClosedFormIK",
    "Configuration",
    "Constraint",
    "FloorLimit",
    "IkResult",
    "IkStep",
    "JointLimit",
    "Limit",
    "Objective",
    "PositionTask",
    "PostureTask",
    "QpIK",
    "StrokeLimit",
    "StrokeRateLimit",
    "Task",
    "VelocityLimit",
    "available_backends",
    "default_backend_name",
    "make_backend",
]
