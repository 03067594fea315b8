"""breaker: automation of hydraulic rock breaker booms.

Layers (each imports only those above it): ``errors``; ``model`` (URDF in Pinocchio and the
actuator layer); ``kinematics`` (IK, workspace); ``control``; ``plants`` (simulator, CAN);
front ends (``cli``, ``viz``, ``web``).
"""

from breaker.errors import (
    BreakerError,
    ModelError,
    OutsideJointLimits,
    OutsideLimits,
    OutsideStrokeLimits,
    UnknownName,
    UnreachableTarget,
)
from breaker.model import Boom, BoomState, Cylinder, RotaryMotor, load_boom, urdf_path

__version__ = "0.1.0"

__all__ = [
    "Boom",
    "BoomState",
    "BreakerError",
    "Cylinder",
    "ModelError",
    "OutsideJointLimits",
    "OutsideLimits",
    "OutsideStrokeLimits",
    "RotaryMotor",
    "UnknownName",
    "UnreachableTarget",
    "__version__",
    "load_boom",
    "urdf_path",
]
