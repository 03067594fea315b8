"""A simulated depth sensor: ray casting the grid's bars and the rocks into a point cloud.

Placed by the site's ``[sensor]`` table (:class:`~breaker.model.site.Site`): optical centre
``position_m``, optical axis through ``look_at_m`` (image "up" is base +Z projected), a pinhole
field of view ``fov_rad`` sampled by ``resolution`` rays, ``rate_hz`` scans per second, Gaussian
range noise ``range_noise_m`` along each ray, and each ray independently lost with
``dropout_probability``; nothing returns beyond ``max_range_m``.

The scene: the grid's bars as their top surfaces (the plane ``grid.top_z_m``; a bar's centre
lines lie on the cell edges, ``grid.bar_width_m`` wide, inside the grid's outline; rays through
the openings see nothing: the crusher below is out of range), and convex rocks
(:meth:`~breaker.plants.sim.convex_rock.ConvexRock.ray_cast`), and occluders in front of them
(the boom's links, as convex hulls: label -2; a real sensor sees the boom too). The bars' sides
are not rendered yet. All rays of a scan are cast at once (numpy).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from breaker.errors import SiteError
from breaker.model.site import Site
from breaker.perception.cloud import PointCloud
from breaker.plants.sim.convex_rock import ConvexRock


@dataclass(frozen=True)
class RayHits:
    """What each ray of a scan hit, before noise and dropout.

    Attributes:
        origins: Ray origin (the sensor), shape (3,) (m).
        directions: Unit ray directions, shape (R, 3).
        ranges: Distance to the first hit (m), inf for none, shape (R,).
        labels: -1 no hit, 0 grid bar, k >= 1 rock ``k - 1``, -2 an occluder, shape (R,).
    """

    origins: np.ndarray
    directions: np.ndarray
    ranges: np.ndarray
    labels: np.ndarray


class DepthSensor:
    """The site's depth sensor.

    Args:
        site: A site with a ``[sensor]`` table and ``grid.bar_width_m``.
        seed: Seed of the noise and dropout generator.

    Raises:
        SiteError: The site places no sensor, or gives no ``grid.bar_width_m``.
    """

    def __init__(self, site: Site, seed: int = 0):
        if not site.has_sensor:
            raise SiteError("sensor", None, "the site places no depth sensor (add a [sensor] table)", site.path)
        if site.grid_bar_width_m is None:
            raise SiteError("grid.bar_width_m", None, "is required by the depth sensor (it sees the bars)", site.path)
        self.site = site
        self.rng = np.random.default_rng(seed)
        self.position = np.asarray(site.sensor_position_m, dtype=float)
        self.directions = _ray_directions(
            self.position, np.asarray(site.sensor_look_at_m, dtype=float), site.sensor_fov_rad, site.sensor_resolution  # type: ignore[arg-type]
        )

    @property
    def period_s(self) -> float:
        """Time between scans (s)."""
        return 1.0 / float(self.site.sensor_rate_hz)  # type: ignore[arg-type]

    def cast(self, rocks: Sequence[ConvexRock], occluders: Sequence[ConvexRock] = ()) -> RayHits:
        """Cast every ray into the grid, ``rocks`` and ``occluders`` (label -2), without noise or dropout."""
        d = self.directions
        o = np.broadcast_to(self.position, d.shape)
        best = self._grid_ranges(d)
        labels = np.where(np.isfinite(best), 0, -1)
        for k, rock in [*enumerate(rocks), *((-3, occ) for occ in occluders)]:
            c = rock.center
            r = float(np.linalg.norm(rock.vertices - c, axis=1).max())
            rel = c - self.position
            along = d @ rel
            near = np.flatnonzero(np.sum(rel * rel) - along**2 <= r * r)  # rays passing its sphere
            t = np.full(len(d), np.inf)
            t[near] = rock.ray_cast(o[near], d[near])
            closer = t < best
            best = np.where(closer, t, best)
            labels = np.where(closer, k + 1, labels)
        far = best > float(self.site.sensor_max_range_m)  # type: ignore[arg-type]
        return RayHits(self.position, d, np.where(far, np.inf, best), np.where(far, -1, labels))

    def scan(self, rocks: Sequence[ConvexRock], time_s: float = 0.0, occluders: Sequence[ConvexRock] = ()) -> PointCloud:
        """One scan: the hits with range noise and dropouts, as a point cloud (base frame)."""
        return self.scan_labelled(rocks, time_s, occluders)[0]

    def scan_labelled(
        self, rocks: Sequence[ConvexRock], time_s: float = 0.0, occluders: Sequence[ConvexRock] = ()
    ) -> tuple[PointCloud, np.ndarray]:
        """One scan and, per returned point, what it hit (0 bar, k >= 1 rock ``k - 1``, -2 an
        occluder): the truth."""
        hits = self.cast(rocks, occluders)
        keep = np.isfinite(hits.ranges)
        keep &= self.rng.random(len(keep)) >= float(self.site.sensor_dropout_probability)  # type: ignore[arg-type]
        noise = self.rng.normal(0.0, float(self.site.sensor_range_noise_m), len(keep))  # type: ignore[arg-type]
        r = np.where(keep, hits.ranges + noise, 0.0)
        pts = self.position + r[keep, None] * hits.directions[keep]
        return PointCloud(pts, len(keep), time_s, self.position), hits.labels[keep]

    def _grid_ranges(self, d: np.ndarray) -> np.ndarray:
        """Range to the top of a bar along each ray (m), inf where the ray meets an opening."""
        s = self.site
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (s.grid_top_z_m - self.position[2]) / d[:, 2]
        t = np.where(t > 0.0, t, np.inf)
        hit = self.position + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        cy, sy = math.cos(s.grid_yaw_rad), math.sin(s.grid_yaw_rad)
        rel = hit[:, :2] - np.asarray(s.grid_center_m)
        u = rel @ np.array([cy, sy]) + 0.5 * s.rows * s.cell_pitch_m  # from the grid's corner
        v = rel @ np.array([-sy, cy]) + 0.5 * s.columns * s.cell_pitch_m
        half = 0.5 * float(s.grid_bar_width_m)  # type: ignore[arg-type]
        p = s.cell_pitch_m
        inside = (u >= -half) & (u <= s.rows * p + half) & (v >= -half) & (v <= s.columns * p + half)
        du = np.abs(u - p * np.round(u / p))
        dv = np.abs(v - p * np.round(v / p))
        on_bar = inside & ((du <= half) | (dv <= half))
        return np.where(on_bar, t, np.inf)


def _ray_directions(pos: np.ndarray, at: np.ndarray, fov: tuple[float, float], res: tuple[int, int]) -> np.ndarray:
    """Unit directions of a pinhole camera's rays, row by row, shape (w * h, 3)."""
    fwd = (at - pos) / np.linalg.norm(at - pos)
    up0 = np.array([0.0, 0.0, 1.0]) if abs(fwd[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    right = np.cross(fwd, up0)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    w, h = res
    a = np.tan(0.5 * fov[0]) * np.linspace(-1.0, 1.0, w)
    b = np.tan(0.5 * fov[1]) * np.linspace(1.0, -1.0, h)
    aa, bb = np.meshgrid(a, b)
    d = fwd + aa.reshape(-1, 1) * right + bb.reshape(-1, 1) * up
    return np.asarray(d / np.linalg.norm(d, axis=1, keepdims=True))
