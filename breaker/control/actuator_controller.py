"""The actuator position controller: filtered P + velocity feedforward + deadband compensation.

Per actuator: ``v = K / (tau s + 1) (c_ref - c) + k_ff c_dot_ref`` (stroke units per s), then
the valve's inverse overlap model turns ``v`` into a spool set-point, saturated.
"""

from __future__ import annotations

import numpy as np

from breaker.control.deadband import DeadbandCompensation
from breaker.control.filtered_p import FilteredP, FilteredPGains
from breaker.errors import InvalidParameter


class ActuatorController:
    """Closed-loop stroke control of every actuator.

    Args:
        gains: Filtered-P gains (1/s) and time constants (s), one per actuator.
        valves: The deadband compensation (inverse valve model, saturation).
        dt: Control period (s).
        feedforward: Velocity feedforward weight (0 = pure feedback, 1 = full).
        method: Discretisation method of the filter.
    """

    def __init__(
        self,
        gains: FilteredPGains,
        valves: DeadbandCompensation,
        dt: float,
        feedforward: float = 1.0,
        method: str = "bilinear",
    ):
        if len(gains.gain) != len(valves.valves):
            raise InvalidParameter("gains", gains.gain, f"one per valve ({len(valves.valves)})")
        if not 0.0 <= feedforward <= 2.0:
            raise InvalidParameter("feedforward", feedforward, "in [0, 2]")
        self.filter = FilteredP(gains, dt, method)
        self.valves = valves
        self.feedforward = float(feedforward)
        self.velocity_demand = np.zeros(len(gains.gain))
        self.spool = np.zeros(len(gains.gain))

    def reset(self) -> None:
        """Zero the filter state."""
        self.filter.reset()
        self.velocity_demand[:] = 0.0
        self.spool[:] = 0.0

    def step(
        self,
        stroke_error: np.ndarray,
        stroke_velocity_ref: np.ndarray,
        p1: np.ndarray | None = None,
        p2: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control cycle.

        Args:
            stroke_error: c_ref - c per actuator (m, rad).
            stroke_velocity_ref: c_dot_ref per actuator (m/s, rad/s).
            p1: Measured piston-side pressures (Pa).
            p2: Measured rod-side pressures (Pa).

        Returns:
            Spool set-points (fraction of travel).
        """
        v = self.filter.step(stroke_error) + self.feedforward * np.asarray(stroke_velocity_ref, float)
        self.velocity_demand = v
        self.spool = self.valves.spool(v, p1, p2)
        return self.spool
