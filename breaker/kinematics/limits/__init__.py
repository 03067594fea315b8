"""IK limits: each returns a :class:`~breaker.kinematics.constraint.Constraint` ``(G, h)``."""

from breaker.kinematics.limits.floor_limit import FloorLimit, tool_reach
from breaker.kinematics.limits.joint_limit import JointLimit
from breaker.kinematics.limits.limit import Limit
from breaker.kinematics.limits.stroke_limit import StrokeLimit
from breaker.kinematics.limits.stroke_rate_limit import StrokeRateLimit
from breaker.kinematics.limits.velocity_limit import VelocityLimit

__all__ = [
    "FloorLimit",
    "JointLimit",
    "Limit",
    "StrokeLimit",
    "StrokeRateLimit",
    "VelocityLimit",
    "tool_reach",
]
