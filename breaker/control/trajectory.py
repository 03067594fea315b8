"""Quintic polynomial trajectories (thesis 4.1): zero velocity and acceleration at both ends.

A :class:`Quintic` runs between two points of any dimension (Cartesian X, Y, Z, optionally the
pitch; or joint positions). Its duration is given (the thesis' 15 s, 20 s, 10 s) or computed from
the distance and velocity / acceleration limits with :func:`quintic_duration`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.errors import InvalidParameter

#: Peak of ds/dtau for s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (at tau = 1/2).
PEAK_VELOCITY = 15.0 / 8.0
#: Peak of |d2s/dtau2| (at tau = 1/2 -/+ sqrt(3)/6).
PEAK_ACCELERATION = 10.0 * math.sqrt(3.0) / 3.0


def quintic_duration(distance: float, v_max: float, a_max: float, t_min: float = 0.0) -> float:
    """Shortest duration (s) of a quintic over ``distance`` within the limits.

    Args:
        distance: Path length (m or rad), non-negative.
        v_max: Velocity limit (m/s or rad/s).
        a_max: Acceleration limit (m/s^2 or rad/s^2).
        t_min: Lower bound on the duration (s).

    Raises:
        InvalidParameter: A limit is not positive or the distance is negative.
    """
    if not distance >= 0.0:
        raise InvalidParameter("distance", distance, "non-negative")
    if not v_max > 0.0:
        raise InvalidParameter("v_max", v_max, "positive")
    if not a_max > 0.0:
        raise InvalidParameter("a_max", a_max, "positive")
    return max(t_min, PEAK_VELOCITY * distance / v_max, math.sqrt(PEAK_ACCELERATION * distance / a_max))


@dataclass(frozen=True)
class Quintic:
    """A straight-line quintic from ``start`` to ``end`` over ``duration``, starting at ``t0``.

    Attributes:
        start: Start point (m, rad).
        end: End point.
        duration: Time of flight (s), positive.
        t0: Start time (s).
    """

    start: np.ndarray
    end: np.ndarray
    duration: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        start = np.array(self.start, dtype=float)
        end = np.array(self.end, dtype=float)
        if start.shape != end.shape:
            raise InvalidParameter("end", end.shape, f"the shape of start {start.shape}")
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise InvalidParameter("duration", self.duration, "finite and positive (s)")
        start.setflags(write=False)
        end.setflags(write=False)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    @classmethod
    def with_limits(
        cls, start: np.ndarray, end: np.ndarray, v_max: float, a_max: float, t0: float = 0.0, t_min: float = 0.1
    ) -> Quintic:
        """A quintic as fast as the velocity and acceleration limits allow (Euclidean distance)."""
        d = float(np.linalg.norm(np.asarray(end, float) - np.asarray(start, float)))
        return cls(start, end, quintic_duration(d, v_max, a_max, t_min), t0)

    @property
    def t_end(self) -> float:
        """End time (s)."""
        return self.t0 + self.duration

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time ``t`` (clamped to the segment)."""
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        t2 = tau * tau
        t3 = t2 * tau
        s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
        ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / T
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (T * T)
        d = self.end - self.start
        return self.start + s * d, ds * d, dds * d

    def done(self, t: float) -> bool:
        """Whether ``t`` is at or past the end."""
        return t >= self.t_end
