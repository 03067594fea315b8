"""The boom as an occluder of the depth sensor's view.

The sensor looks at the grid past the boom: links between the sensor and the grid hide what lies
behind them, and their own surface comes back in the scan. :class:`BoomOcclusion` gives the
boom's links at a posture as convex hulls (the boom's collision geometry,
:meth:`~breaker.kinematics.collision.CollisionModel.boom_points`): the simulated sensor renders
them, the autopilot removes the points on them from a scan before perception (they are no rock),
and measures the grid area they hide from the sensor. A scan that shows nothing too big does not
clear the grid while the boom hides an area that could hold a rock too big to pass (at least
the opening squared: such a rock's two smaller extents both exceed the opening): what the boom
hides is unknown.
"""

from __future__ import annotations

import numpy as np

from breaker.kinematics.collision import CollisionModel
from breaker.model import Boom
from breaker.model.site import Site
from breaker.perception import PointCloud
from breaker.plants.sim import ConvexRock

#: Grid sample points per side for the hidden-grid count.
GRID_SAMPLES = 12
#: Scan points closer than this to a link's hull are the link's (m): range noise and the hull's
#: inscribed cylinders.
ON_BOOM_M = 0.05


class BoomOcclusion:
    """The boom's links as occluders of a depth sensor at ``site.sensor_position_m``.

    Args:
        boom: The boom (its collision geometry).
        site: The site (the grid outline, the sensor's position).
    """

    def __init__(self, boom: Boom, site: Site):
        self.model = CollisionModel(boom, site, self_collision=False)
        self.sensor_m = np.asarray(site.sensor_position_m, dtype=float)
        c, s = np.cos(site.grid_yaw_rad), np.sin(site.grid_yaw_rad)
        u = (np.arange(GRID_SAMPLES) + 0.5) / GRID_SAMPLES - 0.5
        grid_u, grid_v = np.meshgrid(u * site.rows * site.cell_pitch_m, u * site.columns * site.cell_pitch_m)
        gu, gv = grid_u.ravel(), grid_v.ravel()
        self.sample_area_m2 = site.rows * site.cell_pitch_m * site.columns * site.cell_pitch_m / GRID_SAMPLES**2
        self.opening_m = site.opening_m
        self.grid_points = np.column_stack([
            site.grid_center_m[0] + c * gu - s * gv, site.grid_center_m[1] + s * gu + c * gv,
            np.full(gu.size, site.grid_top_z_m),
        ])

    def hulls(self, q: np.ndarray) -> list[ConvexRock]:
        """The links at ``q`` (rad) as convex hulls (base frame)."""
        return [ConvexRock.from_points(p) for p in self.model.boom_points(q)]

    def without_boom(self, cloud: PointCloud, hulls: list[ConvexRock]) -> PointCloud:
        """The scan without its points on the links (within :data:`ON_BOOM_M` of a hull), as if
        their rays had not been sent (the returned fraction is the scene's)."""
        pts = cloud.points
        keep = np.ones(len(pts), dtype=bool)
        for h in hulls:
            if len(pts):
                keep &= h.signed_distance(pts) > ON_BOOM_M
        if keep.all():
            return cloud
        return PointCloud(pts[keep], cloud.rays - int((~keep).sum()), cloud.time_s, cloud.sensor_position_m)

    def hidden(self, hulls: list[ConvexRock]) -> int:
        """Grid sample points (of ``GRID_SAMPLES**2``) the links hide from the sensor."""
        d = self.grid_points - self.sensor_m
        r = np.linalg.norm(d, axis=1)
        u = d / r[:, None]
        o = np.broadcast_to(self.sensor_m, u.shape)
        blocked = np.zeros(len(u), dtype=bool)
        for h in hulls:
            blocked |= h.ray_cast(o, u) < r
        return int(blocked.sum())

    def may_hide_a_rock(self, hulls: list[ConvexRock]) -> tuple[bool, float]:
        """Whether the links hide a grid area (m^2, the second value) that could hold a rock too
        big to pass (>= the opening squared)."""
        area = self.hidden(hulls) * self.sample_area_m2
        return area >= self.opening_m**2, area
