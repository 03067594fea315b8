"""Layer 4: the boom on a CAN bus (python-can + cantools).

The message layout is a DBC file beside the boom's URDF (``<breaker:can dbc="..."/>``);
:class:`CanPlant` is the driver (a :class:`~breaker.plants.plant.Plant`), :class:`VirtualBoomNode`
puts any plant (the simulator) on a bus as the boom's nodes, :func:`bus_load` sizes the layout,
:class:`LogReplayPlant` plays a recorded run back.
"""

from breaker.plants.can.busload import BusLoad, MessageLoad, bus_load, format_bus_load, frame_bits
from breaker.plants.can.config import CanConfig
from breaker.plants.can.crc import crc8, frame_crc
from breaker.plants.can.database import Binding, CanDatabase, Decoded, dbc_path
from breaker.plants.can.driver import CanPlant, open_bus
from breaker.plants.can.faults import FaultyBus
from breaker.plants.can.log import TrafficLog, read_log
from breaker.plants.can.node import VirtualBoomNode
from breaker.plants.can.replay import LogReplayPlant
from breaker.plants.can.virtual import virtual_can
from breaker.plants.can.watchdog import Freshness, Watchdog

__all__ = [
    "Binding",
    "BusLoad",
    "CanConfig",
    "CanDatabase",
    "CanPlant",
    "Decoded",
    "FaultyBus",
    "Freshness",
    "LogReplayPlant",
    "MessageLoad",
    "TrafficLog",
    "VirtualBoomNode",
    "Watchdog",
    "bus_load",
    "crc8",
    "dbc_path",
    "format_bus_load",
    "frame_bits",
    "frame_crc",
    "open_bus",
    "read_log",
    "virtual_can",
]
