"""Cylinder speed limits from the pump flow and the piston areas."""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits.limit import Limit
from breaker.model import Boom, Cylinder


class StrokeRateLimit(Limit):
    """``-Q/A_rod dt <= J_c dq <= Q/A_piston dt`` for every cylinder.

    A cylinder fed the whole pump flow ``Q`` extends at ``Q / A_piston`` and retracts at
    ``Q / A_rod`` (m/s).

    Args:
        boom: The boom.
        flow_m3_s: Pump flow available to one cylinder (m^3/s).

    Raises:
        TaskError: ``flow_m3_s`` is not a positive number.
    """

    is_rate_limit = True

    def __init__(self, boom: Boom, flow_m3_s: float):
        if not (math.isfinite(flow_m3_s) and flow_m3_s > 0.0):
            raise TaskError("flow_m3_s", flow_m3_s, "a positive number (m^3/s)")
        cyl = [(k, a) for k, a in enumerate(boom.actuators) if isinstance(a, Cylinder)]
        self.rows = np.array([k for k, _ in cyl], dtype=int)
        self.extend_m_s = np.array([flow_m3_s / a.area_piston for _, a in cyl])
        self.retract_m_s = np.array([flow_m3_s / a.area_rod for _, a in cyl])
        pick = np.zeros((self.rows.size, len(boom.actuators)))
        pick[np.arange(self.rows.size), self.rows] = 1.0
        self._pick = np.vstack([pick, -pick])
        self._rates = np.concatenate([self.extend_m_s, self.retract_m_s])

    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """Rows ``J_c dq <= Q/A_piston dt`` and ``-J_c dq <= Q/A_rod dt``."""
        return Constraint(self._pick.dot(configuration.J_c), self._rates * dt)
