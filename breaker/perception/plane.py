"""The grid plane from a cloud: RANSAC over near-horizontal planes, refined by least squares."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.errors import PerceptionError


@dataclass(frozen=True)
class Plane:
    """A plane ``normal . x = offset`` (normal unit, pointing up).

    Attributes:
        normal: Unit normal, z > 0, shape (3,).
        offset: Offset (m).
        inliers: Points within the RANSAC threshold.
        rms_m: RMS distance of the inliers (m).
    """

    normal: np.ndarray
    offset: float
    inliers: int
    rms_m: float

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height of points above the plane (m), shape (N,)."""
        return np.asarray(np.asarray(points) @ self.normal - self.offset)

    @property
    def tilt_rad(self) -> float:
        """Angle of the normal from +Z (rad)."""
        return math.acos(min(1.0, float(self.normal[2])))


def fit_plane(
    points: np.ndarray,
    threshold_m: float,
    *,
    max_tilt_rad: float = 0.35,
    iterations: int = 200,
    seed: int = 0,
) -> Plane:
    """The near-horizontal plane holding most points (RANSAC, then least squares on its inliers).

    Args:
        points: The cloud (m), shape (N, 3).
        threshold_m: Inlier distance (m), a few range-noise sigmas.
        max_tilt_rad: Planes tilted more from horizontal are rejected (rad).
        iterations: Random triples tried.
        seed: Seed of the sampling (the same cloud and seed give the same plane).

    Raises:
        PerceptionError: Fewer than 3 points, or no near-horizontal plane.
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 3:
        raise PerceptionError("scan", len(p), "fewer than 3 points: no grid plane")
    rng = np.random.default_rng(seed)
    tri = p[rng.integers(0, len(p), size=(iterations, 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-12
    n = n[ok] / norm[ok, None]
    n *= np.sign(n[:, 2:3] + 1e-300)
    b = np.sum(n * tri[ok, 0], axis=1)
    flat = n[:, 2] >= math.cos(max_tilt_rad)
    if not np.any(flat):
        raise PerceptionError("scan", len(p), "no near-horizontal plane among the sampled points")
    n, b = n[flat], b[flat]
    counts = (np.abs(p @ n.T - b) < threshold_m).sum(axis=0)
    best = int(np.argmax(counts))
    mask = np.abs(p @ n[best] - b[best]) < threshold_m
    q = p[mask]
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    normal = vt[2] * (1.0 if vt[2, 2] > 0 else -1.0)
    if normal[2] < math.cos(max_tilt_rad):
        normal = n[best]
    offset = float(normal @ c)
    d = q @ normal - offset
    return Plane(normal, offset, int(mask.sum()), float(np.sqrt(np.mean(d * d))))
