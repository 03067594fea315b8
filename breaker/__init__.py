"""breaker: automation of hydraulic rock breaker booms.

Layers (each imports only those above it): ``errors`` and ``signals``; ``model`` (URDF in
Pinocchio, the actuator layer, the site); ``kinematics`` (IK, workspace); ``control`` (the
sequence); ``plants`` (simulator, CAN, the control loop); ``runs`` and ``identification``; front
ends (``cli``, ``viz``, ``web``).

The names users need most live here. The model and the errors are imported with the package;
the rest (IK, sequence, simulator, CAN driver, loop) on first use, so ``import breaker`` stays
light::

    import breaker

    boom = breaker.load_boom("x88_540r")
    site = breaker.default_site(boom.name)
    with breaker.Simulator(boom) as sim:
        sample = sim.read()
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from breaker import errors
from breaker.errors import BreakerError
from breaker.model import Boom, Site, default_site, load_boom, load_site, urdf_path
from breaker.signals import Command, SensorSample

if TYPE_CHECKING:
    from breaker.control import BreakingSequence
    from breaker.kinematics import ClosedFormIK, QpIK
    from breaker.plants import run_loop
    from breaker.plants.can import CanPlant
    from breaker.plants.sim import Simulator

__version__ = "0.1.0"

#: Names imported on first use (PEP 562): name -> module that defines or exports it.
_LAZY = {
    "BreakingSequence": "breaker.control",
    "CanPlant": "breaker.plants.can",
    "ClosedFormIK": "breaker.kinematics",
    "QpIK": "breaker.kinematics",
    "Simulator": "breaker.plants.sim",
    "run_loop": "breaker.plants",
}

__all__ = [
    "Boom",
    "BreakerError",
    "BreakingSequence",
    "CanPlant",
    "ClosedFormIK",
    "Command",
    "QpIK",
    "SensorSample",
    "Simulator",
    "Site",
    "default_site",
    "errors",
    "load_boom",
    "load_site",
    "run_loop",
    "urdf_path",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'breaker' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
