"""The hydraulic boom simulator (layer 4): a :class:`~breaker.plants.Plant` from the URDF."""

from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.rock import Rock, RockState
from breaker.plants.sim.simulator import SimTruth, Simulator

__all__ = ["Rock", "RockState", "SimConfig", "SimTruth", "Simulator"]
