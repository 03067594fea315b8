"""Layer 1: the boom model (Pinocchio), its actuator (closed-chain) layer and the site description."""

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
from breaker.model.site import Site, default_site, load_site, site_names, sites_dir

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
    "Site",
    "Triangle",
    "boom_names",
    "default_site",
    "load_boom",
    "load_site",
    "read_description",
    "site_names",
    "sites_dir",
    "urdf_path",
]
