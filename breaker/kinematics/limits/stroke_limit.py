"""Cylinder stroke limits through the actuator Jacobian."""

from __future__ import annotations

import math

import numpy as np

from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits.limit import Limit
from breaker.model import Boom, Cylinder


class StrokeLimit(Limit):
    """``c_min <= c + J_c dq <= c_max`` for every cylinder (m).

    Motors are left to :class:`JointLimit` (their shaft range is the joint range times the
    gear ratio). The linearisation is exact to first order; the solver checks the exact strokes
    at the step's end and cuts the step back if needed.

    Args:
        boom: The boom.
    """

    def __init__(self, boom: Boom):
        self.rows = np.array(
            [k for k, a in enumerate(boom.actuators) if isinstance(a, Cylinder)], dtype=int
        )
        self.lower = boom.c_lower[self.rows]
        self.upper = boom.c_upper[self.rows]
        # [S; -S] picks the cylinder rows of (c, J_c) with both signs in one product
        pick = np.zeros((self.rows.size, len(boom.actuators)))
        pick[np.arange(self.rows.size), self.rows] = 1.0
        self._pick = np.vstack([pick, -pick])
        self._bounds = np.concatenate([self.upper, -self.lower])
        # For a cylinder spanning one joint (law of cosines) |c''| <= 2 a b / c, and
        # c >= sqrt((a - b)^2 + dz^2) everywhere, so a step dq_i is linear to within
        # (a b / c_floor) dq_i^2 <= (a b / c_floor) (sum |dq|)^2
        curv = []
        for a in boom.actuators:
            if isinstance(a, Cylinder):
                t = a.triangle
                c_floor = 0.0 if t is None else t.length_range[0]
                curv.append(math.inf if t is None or c_floor < 1e-6 else t.ab / c_floor)
        self._curvature = max(curv, default=0.0)

    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """Rows ``J_c dq <= c_max - c`` and ``-J_c dq <= c - c_min``."""
        pick = self._pick
        return Constraint(pick.dot(configuration.J_c), self._bounds - pick.dot(configuration.strokes))

    def linearization_bound(self, step_l1: float) -> float | None:
        """``max (a b / c_floor) * step_l1^2`` (m); None if a cylinder spans several joints."""
        if math.isinf(self._curvature):
            return None
        return self._curvature * step_l1 * step_l1

    def gradient_bound(self) -> float | None:
        """``max a b / c_floor`` (m/rad): ``|dc/dq| = a b |sin| / c`` for a cylinder spanning one
        joint; None if a cylinder spans several joints."""
        if math.isinf(self._curvature):
            return None
        return self._curvature

    def margin(self, end: Configuration) -> np.ndarray:
        """Exact ``c_max - c`` and ``c - c_min`` at ``end`` (m)."""
        out: np.ndarray = self._bounds - self._pick.dot(end.strokes)
        return out
