"""The hydraulic boom simulator (layer 4): a :class:`~breaker.plants.Plant` from the URDF."""

from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.rock import ROCK_STIFFNESS, Rock, RockState
from breaker.plants.sim.simulator import Simulator
from breaker.plants.sim.truth import SimTruth

__all__ = ["ROCK_STIFFNESS", "Rock", "RockState", "SimConfig", "SimTruth", "Simulator"]
