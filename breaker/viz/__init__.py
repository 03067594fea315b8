"""Layer 5: the meshcat preview of a boom, its site and a run of the sequence."""

from breaker.viz.geometry import COLORS
from breaker.viz.preview import Preview
from breaker.viz.scene import Scene, SceneNode

__all__ = ["COLORS", "Preview", "Scene", "SceneNode"]
