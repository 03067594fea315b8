"""Layer 1: the boom model (Pinocchio) and its actuator (closed-chain) layer."""

from breaker.model.actuator import Actuator, Cylinder, RotaryMotor, Triangle
from breaker.model.boom import Boom, BoomState
from breaker.model.description import (
    NAMESPACE,
    ActuatorSpec,
    BoomDescription,
    EyeSpec,
    read_description,
)
from breaker.model.resources import DEFAULT_BOOM, boom_names, load_boom, urdf_path

__all__ = [
    "DEFAULT_BOOM",
    "NAMESPACE",
    "Actuator",
    "ActuatorSpec",
    "Boom",
    "BoomDescription",
    "BoomState",
    "Cylinder",
    "EyeSpec",
    "RotaryMotor",
    "Triangle",
    "boom_names",
    "load_boom",
    "read_description",
    "urdf_path",
]
