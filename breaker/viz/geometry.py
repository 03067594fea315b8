"""Geometry helpers of the meshcat preview: the scene's colours, the transform that lays a
cylinder primitive along a segment, and the small meshcat shapes meshcat lacks (a plane, a line).
"""

from __future__ import annotations

from typing import Any

import meshcat.geometry as mg
import numpy as np

ROOT = "breaker"

#: Colours (0xRRGGBB) of the scene's parts.
COLORS: dict[str, int] = {
    "boom": 0xF2B705,
    "cylinder_barrel": 0x3A3A3A,
    "cylinder_rod": 0xD8D8D8,
    "cell": 0x8C9BA5,
    "cell_unreachable": 0xB04040,
    "cell_selected": 0x38B000,
    "rock": 0x6B5B4B,
    "planned": 0xFFFFFF,
    "nominal": 0x00E000,
    "modified": 0xFF2020,
    "tool": 0x101010,
    "force": 0xFF00FF,
    "workspace": 0x17BECF,
    "cloud": 0x2F6FD0,
    "detection_too_big": 0xFF8C00,
    "detection_passes": 0x7CFC00,
    "detection_pending": 0xFF1493,
    "detection_target": 0xFF0000,
    "detection_skipped": 0x707070,
}

DEFAULT_GRAY = np.array([0.9, 0.9, 0.9, 1.0])
Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


def rgb(color: int) -> int:
    return int(color) & 0xFFFFFF


def rgba_to_int(rgba: np.ndarray) -> int:
    r, g, b = (round(float(np.clip(c, 0.0, 1.0)) * 255) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def segment_transform(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Transform that maps a unit-height, Y-axis meshcat cylinder onto a segment.

    The matrix scales the Y axis to the segment length, so one geometry serves every length.

    Args:
        start: Segment start (m), shape (3,).
        end: Segment end (m), shape (3,).

    Returns:
        4 x 4 matrix: column 1 is ``end - start``, column 3 the midpoint.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    y = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    m = np.eye(4)
    m[:3, 0] = x
    m[:3, 1] = y * max(length, 1e-9)
    m[:3, 2] = z
    m[:3, 3] = 0.5 * (start + end)
    return m


def translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = np.asarray(p, dtype=float)
    return m


class PlaneGeometry(mg.Geometry):  # type: ignore[misc]
    """A flat rectangle in its XY plane, facing +Z (three.js PlaneGeometry)."""

    def __init__(self, width: float, height: float):
        super().__init__()
        self.width = width
        self.height = height

    def lower(self, object_data: Any) -> dict[str, Any]:
        return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height}


def polyline(points: np.ndarray, color: int) -> mg.Line:
    pts = np.asarray(points, dtype=np.float32)
    return mg.Line(mg.PointsGeometry(pts.T), mg.LineBasicMaterial(color=rgb(color), linewidth=3))
