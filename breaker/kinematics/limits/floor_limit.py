"""Virtual floor: the tool tip is never commanded below a height."""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits.limit import Limit
from breaker.model import Boom


class FloorLimit(Limit):
    """``z + J_z dq >= z_min`` for the tool tip (m, base frame).

    Set :attr:`active` False (or lower :attr:`z_min`) for a contact approach.

    Args:
        z_min: Lowest tool tip height (m), e.g. the grid top plus a margin.
        reach: An upper bound on the distance from any joint axis to the tool tip (m); with
            it, a step whose linearised margin exceeds ``0.5 reach (sum |dq_i|)^2`` is known
            to hold without evaluating its end point. :func:`tool_reach` computes one.

    Raises:
        TaskError: ``z_min`` is not finite.
    """

    def __init__(self, z_min: float, reach: float | None = None):
        if not math.isfinite(z_min):
            raise TaskError("z_min", z_min, "a finite height (m)")
        if reach is not None and not (math.isfinite(reach) and reach > 0.0):
            raise TaskError("reach", reach, "a positive length (m)")
        self.z_min = float(z_min)
        self.reach = reach

    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """One row ``-J_z dq <= z - z_min``."""
        return Constraint(
            -configuration.J_tool[2:3], np.array([configuration.tool_position[2] - self.z_min])
        )

    def linearization_bound(self, step_l1: float) -> float | None:
        """``0.5 reach step_l1^2`` (m): the second derivatives of a point on a chain of
        revolute joints are bounded by its distance from the axes; None without ``reach``."""
        if self.reach is None:
            return None
        return 0.5 * self.reach * step_l1 * step_l1

    def gradient_bound(self) -> float | None:
        """``reach`` (m/rad): a revolute joint moves the tool tip at most at its distance from
        the joint's axis; None without ``reach``."""
        return self.reach

    def margin(self, end: Configuration) -> np.ndarray:
        """Exact ``z - z_min`` at ``end`` (m)."""
        return np.array([end.tool_position[2] - self.z_min])


def tool_reach(boom: Boom) -> float:
    """An upper bound on the distance from any joint axis to the tool tip (m).

    The sum of the distances between consecutive joint origins from the first joint to the
    tool frame (triangle inequality), which holds in every configuration.
    """
    model = boom.model
    frame = model.frames[boom.tool_frame]
    total = float(np.linalg.norm(frame.placement.translation))
    j = frame.parentJoint
    while j > 1:
        total += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = model.parents[j]
    return total
