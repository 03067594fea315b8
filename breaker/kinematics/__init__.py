"""Layer 2: kinematics tools on top of the boom model.

Closed-form inverse kinematics for booms of the thesis' structure, QP differential IK for any
boom (tasks and limits as small classes, stacked by one solver), the vertical-hammer workspace,
and the site description (the grizzly grid and the sequence's poses and settings).
"""

from breaker.kinematics.backends import (
    QpSolverError,
    available_backends,
    default_backend_name,
    make_backend,
)
from breaker.kinematics.closed_form import VERTICAL_PITCH, ArmGeometry, ClosedFormIK
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits import (
    FloorLimit,
    JointLimit,
    Limit,
    StrokeLimit,
    StrokeRateLimit,
    VelocityLimit,
)
from breaker.kinematics.objective import Objective
from breaker.kinematics.qp_ik import VERTICAL_TOLERANCE, IkResult, IkStep, QpIK
from breaker.kinematics.site import Site, SiteError, default_site, load_site, site_names, sites_dir
from breaker.kinematics.stroke_map import StrokeMap
from breaker.kinematics.tasks import DOWN, AxisTask, PositionTask, PostureTask, Task, TaskError

__all__ = [
    "DOWN",
    "VERTICAL_PITCH",
    "VERTICAL_TOLERANCE",
    "ArmGeometry",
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
    "QpSolverError",
    "Site",
    "SiteError",
    "StrokeLimit",
    "StrokeMap",
    "StrokeRateLimit",
    "Task",
    "TaskError",
    "VelocityLimit",
    "available_backends",
    "default_backend_name",
    "default_site",
    "load_site",
    "make_backend",
    "site_names",
    "sites_dir",
]
