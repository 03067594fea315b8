"""The tuning numbers of perception, each with its unit (none describes a boom or a site)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from breaker.errors import InvalidParameter


@dataclass(frozen=True)
class PerceptionConfig:
    """How a scan is read.

    Attributes:
        plane_threshold_m: RANSAC inlier distance from the grid plane (m).
        rock_height_m: A point this far above the grid plane belongs to a rock (m).
        cluster_radius_m: Points closer than this are of one rock (m).
        peak_prominence_m: Two peaks of one group are two rocks when the valley between them
            dips this far below the line joining them (m).
        min_rock_points: Fewer points are not a rock (noise, a pebble).
        min_grid_points: A scan with fewer grid-plane points is unusable (heavy dropout).
        min_return_fraction: A scan returning fewer of its rays is unusable (1).
        top_band_m: Breaking-point candidates lie within this of the rock's top (m).
        normal_radius_m: Largest neighbourhood of a candidate's face fit (m).
        max_face_tilt_rad: The hammer's face must be flatter than this (rad), its tilt's
            uncertainty included (the estimate plus two standard deviations).
        min_normal_points: Fewer neighbours give no normal.
        face_radius_fraction: The face fit's neighbourhood radius as a fraction of the rock's
            footprint width (the second largest extent), between ``min_face_radius_m`` and
            ``normal_radius_m``: a small fragment's faces are small.
        min_face_radius_m: Smallest neighbourhood of a face fit (m).
        face_roughness_m: RMS deviation from its plane a face may show beyond the sensor's
            noise (m); a neighbourhood across an edge shows more and is no face.
        max_candidates: Breaking points kept per rock (flattest first, a neighbourhood apart).
    """

    plane_threshold_m: float = 0.02
    rock_height_m: float = 0.03
    cluster_radius_m: float = 0.06
    peak_prominence_m: float = 0.04
    min_rock_points: int = 15
    min_grid_points: int = 500
    min_return_fraction: float = 0.02
    top_band_m: float = 0.06
    normal_radius_m: float = 0.1
    max_face_tilt_rad: float = 0.35
    min_normal_points: int = 6
    face_radius_fraction: float = 0.2
    min_face_radius_m: float = 0.035
    face_roughness_m: float = 0.004
    max_candidates: int = 4

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == "int":
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise InvalidParameter(f"PerceptionConfig.{f.name}", v, "an integer >= 1")
            elif not (isinstance(v, float) and math.isfinite(v) and v > 0.0):
                raise InvalidParameter(f"PerceptionConfig.{f.name}", v, "a finite number > 0")
        if self.min_face_radius_m > self.normal_radius_m:
            raise InvalidParameter(
                "PerceptionConfig.min_face_radius_m", self.min_face_radius_m, f"<= normal_radius_m ({self.normal_radius_m} m)"
            )
        if self.min_return_fraction >= 1.0 or self.max_face_tilt_rad >= 0.5 * math.pi:
            raise InvalidParameter(
                "PerceptionConfig", (self.min_return_fraction, self.max_face_tilt_rad),
                "min_return_fraction < 1 and max_face_tilt_rad < pi/2",
            )
