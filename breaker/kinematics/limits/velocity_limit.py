"""Joint velocity limits."""

from __future__ import annotations

import numpy as np

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits.limit import Limit
from breaker.model import Boom


class VelocityLimit(Limit):
    """``|dq| <= scale * v_max * dt`` with the URDF's joint velocity limits (rad/s).

    Args:
        boom: The boom.
        scale: Fraction of the URDF velocity limits to allow, in (0, 1].

    Raises:
        TaskError: ``scale`` is out of range.
    """

    is_rate_limit = True
    is_box = True

    def __init__(self, boom: Boom, scale: float = 1.0):
        if not 0.0 < scale <= 1.0:
            raise TaskError("scale", scale, "a number in (0, 1]")
        self.v_max = scale * boom.v_max
        n = boom.nq
        self._G = np.vstack([np.eye(n), -np.eye(n)])
        self._G.setflags(write=False)
        self._cache = Constraint(self._G, np.concatenate([self.v_max, self.v_max]))
        self._dt = 1.0
        self._box = (-self.v_max, self.v_max)
        self._box_dt = 1.0

    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """Rows ``dq <= v_max dt`` and ``-dq <= v_max dt``."""
        if dt != self._dt:
            h = np.concatenate([self.v_max, self.v_max]) * dt
            h.setflags(write=False)
            self._cache, self._dt = Constraint(self._G, h), dt
        return self._cache

    def bounds(self, configuration: Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``-v_max dt <= dq <= v_max dt``."""
        if dt != self._box_dt:
            hi = self.v_max * dt
            hi.setflags(write=False)
            self._box, self._box_dt = (-hi, hi), dt
        return self._box
