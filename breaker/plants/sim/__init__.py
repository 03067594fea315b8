"""The hydraulic boom simulator (layer 4): a :class:`~breaker.plants.Plant` from the URDF."""

from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.convex_rock import ConvexRock, random_rock
from breaker.plants.sim.rock import ROCK_STIFFNESS, Rock, RockState
from breaker.plants.sim.simulator import Simulator
from breaker.plants.sim.truth import SimTruth

__all__ = ["ROCK_STIFFNESS", "ConvexRock", "Rock", "RockState", "SimConfig", "SimTruth", "Simulator", "random_rock"]
