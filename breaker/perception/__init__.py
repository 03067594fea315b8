"""Perception: rocks on the grid from a depth sensor's point clouds.

``cloud`` (a scan as data, PLY files), ``plane`` (the grid plane, RANSAC), ``segment`` (points cut
into rocks), ``rocks`` (:func:`perceive`: a scan -> a :class:`Scene` of :class:`RockDetection`),
``tracking`` (rocks followed over scans). Layer 3: it reads the model (the site), never a plant;
the simulated sensor (:mod:`breaker.plants.sim.depth_sensor`) renders the clouds it reads.
"""

from breaker.perception.cloud import PointCloud, read_ply, write_ply
from breaker.perception.config import PerceptionConfig
from breaker.perception.rocks import BreakingPoint, RockDetection, Scene, perceive
from breaker.perception.tracking import Track, Tracker

__all__ = [
    "BreakingPoint",
    "PerceptionConfig",
    "PointCloud",
    "RockDetection",
    "Scene",
    "Track",
    "Tracker",
    "perceive",
    "read_ply",
    "write_ply",
]
