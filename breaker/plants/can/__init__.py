"""Layer 4: the boom on a CAN bus (python-can + cantools).

The message layout is a DBC file beside the boom's URDF (``<breaker:can dbc="..."/>``);
:class:`CanPlant` is the driver (a :class:`~breaker.plants.plant.Plant`), :class:`VirtualBoomNode`
puts any plant (the simulator) on a bus as the boom's nodes, :func:`bus_load` sizes the layout,
:class:`LogReplayPlant` plays a recorded run back.
"""

from breaker.plants.can.busload import BusLoad, MessageLoad, bus_load, format_bus_load
from breaker.plants.can.config import CanConfig
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.driver import CanPlant
from breaker.plants.can.faults import FaultyBus
from breaker.plants.can.log import read_log
from breaker.plants.can.node import VirtualBoomNode
from breaker.plants.can.replay import LogReplayPlant
from breaker.plants.can.virtual import virtual_can

__all__ = [
    "BusLoad",
    "CanConfig",
    "CanDatabase",
    "CanPlant",
    "FaultyBus",
    "LogReplayPlant",
    "MessageLoad",
    "VirtualBoomNode",
    "bus_load",
    "format_bus_load",
    "read_log",
    "virtual_can",
]
