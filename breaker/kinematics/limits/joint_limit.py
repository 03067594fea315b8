"""Joint position limits."""

from __future__ import annotations

import numpy as np

from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits.limit import Limit
from breaker.model import Boom


class JointLimit(Limit):
    """``q_lower <= q + dq <= q_upper`` with the URDF's limits (rad).

    Args:
        boom: The boom.
    """

    is_linear = True
    is_box = True

    def __init__(self, boom: Boom):
        self.lower = boom.q_lower
        self.upper = boom.q_upper
        n = boom.nq
        self._G = np.vstack([np.eye(n), -np.eye(n)])
        self._G.setflags(write=False)
        self._bounds = np.concatenate([self.upper, -self.lower])

    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """Rows ``dq <= q_upper - q`` and ``-dq <= q - q_lower``."""
        return Constraint(self._G, self._bounds - self._G.dot(configuration.q))

    def bounds(self, configuration: Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``q_lower - q <= dq <= q_upper - q``."""
        q = configuration.q
        return self.lower - q, self.upper - q
