"""Layer 1: the boom model (Pinocchio), its actuator (closed-chain) layer and the site description."""

from breaker.model.actuator import Actuator, Cylinder, RotaryMotor
from breaker.model.boom import Boom
from breaker.model.boom_state import BoomState
from breaker.model.description import NAMESPACE
from breaker.model.resources import DEFAULT_BOOM, boom_names, load_boom, urdf_path
from breaker.model.site import Site, default_site, load_site, site_names

__all__ = [
    "DEFAULT_BOOM",
    "NAMESPACE",
    "Actuator",
    "Boom",
    "BoomState",
    "Cylinder",
    "RotaryMotor",
    "Site",
    "boom_names",
    "default_site",
    "load_boom",
    "load_site",
    "site_names",
    "urdf_path",
]
