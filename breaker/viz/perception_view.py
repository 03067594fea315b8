"""A scan and its detections drawn into the meshcat preview: what the autopilot sees.

Scene paths (under ``/meshcat/breaker/perception``): ``cloud`` the scan's points;
``rocks/<track>/box`` a wireframe box of each rock's extents (its footprint's principal axes,
from the grid up), ``rocks/<track>/point`` a sphere on its breaking point and ``rocks/<track>/approach``
the approach line above it. A rock's colour says its status (:data:`STATUSES`); the materials
are unlit, so a status reads as one exact colour on a screenshot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import meshcat.geometry as mg
import numpy as np

from breaker.errors import VizError
from breaker.viz.geometry import COLORS, polyline, translation
from breaker.viz.preview import Preview

#: Statuses of a drawn detection: its colour is ``COLORS["detection_<status>"]``.
STATUSES = ("too_big", "passes", "pending", "target", "skipped")
#: Most scan points drawn (an even subsample beyond).
MAX_POINTS = 30000
#: Radius of a breaking-point marker (m) and length of the approach line (m).
MARKER_M, APPROACH_M = 0.06, 0.6


@dataclass(frozen=True)
class DetectionMark:
    """One detection as drawn.

    Attributes:
        track: Its track number (the node's name).
        centroid_m: Mean of its points (m), shape (3,).
        extents_m: Footprint length and width, height above the grid (m).
        point_m: Its breaking point (m), shape (3,), or None.
        status: One of :data:`STATUSES`.
        yaw_rad: Direction of the footprint's length about base Z (rad).
        grid_z_m: Height of the grid top the box stands on (m).
    """

    track: int
    centroid_m: np.ndarray
    extents_m: tuple[float, float, float]
    point_m: np.ndarray | None
    status: str
    yaw_rad: float = 0.0
    grid_z_m: float = 0.0

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise VizError(f"detection status must be one of {', '.join(STATUSES)}, got {self.status!r}")
        c = np.asarray(self.centroid_m, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or not all(math.isfinite(e) and e >= 0 for e in self.extents_m):
            raise VizError(f"detection {self.track}: centroid must be 3 finite numbers and extents >= 0 (m)")


def show_cloud(preview: Preview, points: np.ndarray, *, size_m: float = 0.02) -> None:
    """Draw a scan's points (m, (N, 3)), replacing the scan drawn before.

    Raises:
        VizError: The points are not an (N, 3) array of finite numbers, or the preview is closed.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
        raise VizError(f"a point cloud needs an (N, 3) array of finite points (m), got shape {pts.shape}")
    node = preview.node("perception")["cloud"]
    if len(pts) == 0:
        node.delete()
        return
    if len(pts) > MAX_POINTS:
        pts = pts[:: math.ceil(len(pts) / MAX_POINTS)]
    c = COLORS["cloud"]
    rgb = np.array([(c >> 16) & 255, (c >> 8) & 255, c & 255], dtype=np.float32) / 255.0
    colors = np.repeat(rgb[:, None], len(pts), axis=1)
    node.set_object(mg.PointCloud(pts.T.astype(np.float32), colors, size=float(size_m)))


def show_detections(preview: Preview, marks: Sequence[DetectionMark]) -> None:
    """Draw the detections, replacing those drawn before.

    Raises:
        VizError: The preview is closed.
    """
    root = preview.node("perception")["rocks"]
    root.delete()
    for m in marks:
        color = COLORS[f"detection_{m.status}"]
        node = root[str(m.track)]
        length, width, height = (max(float(e), 1e-3) for e in m.extents_m)
        box = np.eye(4)
        cy, sy = math.cos(m.yaw_rad), math.sin(m.yaw_rad)
        box[:3, :3] = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]
        box[:3, 3] = [float(m.centroid_m[0]), float(m.centroid_m[1]), m.grid_z_m + 0.5 * height]
        node["box"].set_object(mg.Box([length, width, height]), mg.MeshBasicMaterial(color=color, wireframe=True))
        node["box"].set_transform(box)
        if m.point_m is not None:
            p = np.asarray(m.point_m, dtype=float)
            node["point"].set_object(mg.Sphere(MARKER_M), mg.MeshBasicMaterial(color=color))
            node["point"].set_transform(translation(p))
            node["approach"].set_object(polyline(np.array([p, p + np.array([0.0, 0.0, APPROACH_M])]), color))
