"""The autopilot's collision avoidance: the boom kept a distance from the grid frame and the pile.

The obstacles are what the autopilot knows: the grid frame from the site and each rock of the
latest scan as the convex hull of its seen surface and that surface's shadows on the grid plane,
straight down and along the sensor's rays (:func:`~breaker.perception.rocks.shadow`): the unseen
underside and far flank filled down to the grid, so a convex rock seen in the open lies inside
its hull (the planner's obstacle is never smaller than the rock). The sequence's QP IK gets a
:class:`~breaker.kinematics.collision.CollisionLimit` (the configured distance plus an allowance
for tracking and perception errors), switched on in free travel (the move above the target and
the return to standby) and off near the rock (settle, approach, hammering, retract), where the
tool meets the rock by design.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.control.sequence import BreakingSequence, Phase, PoseSolver, SequenceConfig
from breaker.control.sequence.assembly import default_ik
from breaker.kinematics import QpIK
from breaker.kinematics.collision import CollisionLimit, CollisionModel
from breaker.model import Boom
from breaker.model.site import Site
from breaker.perception import RockDetection
from breaker.perception.plane import Plane
from breaker.perception.rocks import shadow

#: Phases of free travel, in which the collision limit is on.
TRAVEL = (Phase.MOVE, Phase.RETURN)
#: The velocity damper's influence distance beyond the kept distance (m).
DAMPER_RANGE_M = 0.3
#: Most surface points of one rock kept for its hull (an even subsample).
HULL_POINTS = 400


def rock_hulls(rocks: Sequence[RockDetection], grid_z: float, sensor_m: np.ndarray | None = None) -> list[np.ndarray]:
    """Each seen rock as points: its surface and the surface's shadows on the grid plane (m),
    straight down and, with the sensor's position ``sensor_m`` (m), along its rays."""
    plane = Plane(np.array([0.0, 0.0, 1.0]), grid_z, 0, 0.0)
    out = []
    for r in rocks:
        p = r.surface_m
        if len(p) > HULL_POINTS:
            p = p[:: math.ceil(len(p) / HULL_POINTS)]
        if len(p) >= 3:
            parts = [p, np.column_stack([p[:, :2], np.full(len(p), grid_z)])]
            along = None if sensor_m is None else shadow(p, plane, np.asarray(sensor_m, float))
            out.append(np.vstack(parts if along is None else [*parts, along]))
    return out


class TravelGuard:
    """A collision limit in the sequence's QP IK, on during free travel.

    Args:
        boom: The controller's boom.
        site: The real site (its grid frame is an obstacle).
        rocks: The latest scan's rocks.
        distance_m: The least distance to keep (m).
        allowance_m: Added to it in the IK: tracking and perception errors (m).

    The travel height over a target is raised to clear the highest seen rock by the distance and
    the allowance (:meth:`travel_clearance`): the limit in the QP is a local guard (a QP step
    cannot plan a way over an obstacle), the travel height the plan.
    """

    def __init__(self, boom: Boom, site: Site, rocks: Sequence[RockDetection], distance_m: float, allowance_m: float):
        sensor = np.asarray(site.sensor_position_m, float) if site.has_sensor else None
        self.model = CollisionModel(boom, site, rock_hulls(rocks, site.grid_top_z_m, sensor))
        keep = distance_m + allowance_m
        self.limit = CollisionLimit(self.model, keep, damper=(keep + DAMPER_RANGE_M, site.travel_speed_m_s))
        self.boom = boom
        self.highest_m = max((float(r.top_m[2]) for r in rocks), default=site.grid_top_z_m)
        self.keep_m = keep

    def travel_clearance(self, site: Site, target_top_m: float) -> float:
        """The clearance of a point site over a target at ``target_top_m`` (m): the site's, or
        more to pass over the highest seen rock with the distance kept and the same margin again."""
        return max(site.clearance_m, self.highest_m + 2.0 * self.keep_m - target_top_m)

    def ik(self, psite: Site, config: SequenceConfig) -> PoseSolver:
        """The default IK of a point site with the collision limit in its QP."""
        solver = default_ik(self.boom, psite, config)
        if isinstance(solver, QpPoseSolver):
            floor = solver.qp.floor
            solver.qp = QpIK.vertical(
                self.boom, floor_z=None if floor is None else floor.z_min, q_posture=solver.q_start,
                extra_limits=[self.limit],
            )
        return solver

    def follow(self, seq: BreakingSequence) -> None:
        """Switch the limit for the next cycle by the sequence's phase."""
        self.limit.active = seq.phase in TRAVEL
