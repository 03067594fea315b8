"""The break's early evidence and the catch after it.

When a rock gives way under the feed force the oil columns that held it expand and the tool falls
along the columns' modes, its lowest point about half a period later
(:func:`~breaker.control.stability.break_release`: 85-135 ms on the shipped booms). Two things
set how deep: how soon the break is seen, and how soon flow lifts the cylinders after it.

* :class:`ReleaseWatch`: the pressures answer the release at once, the filtered force estimates
  some 30-40 ms later. The watch differentiates the *unfiltered* force estimate (the pressures
  through the model, less the tare) over two control periods; a release is that estimate below
  ``break_force_fraction`` of the feed and falling faster than ``break_rate_per_s`` feed forces
  per second. It is evidence of the force side only: the sequence breaks only with the tool's
  motion evidence as well (below the lowest height the rock held it at), so neither a blow's
  ripple (its rate is a fraction of the release's) nor a bounce (the tool above that height)
  makes a break.
* The catch: released, the columns' mean position moves by ``-F C[:, z]`` from where they held
  the tool (:func:`stored_compression`: mostly down, but sideways and in pitch as well);
  cylinders moved by exactly ``+F C[:, z]`` would hold the tool where it met the rock with
  nothing left to swing. The stop after a break feeds that travel forward as fast as the valves
  give at full opening (:func:`catch_rate`, the slowest actuator deciding), bounded by
  ``catch_max_s``; no more (twice as much did not make the first trough shallower, it threw the
  tool 3 cm up past its reference, x88_540r cell 31).
"""

from __future__ import annotations

import math

import numpy as np

from breaker.control.deadband import DeadbandCompensation
from breaker.control.stability import tool_compliance
from breaker.errors import InvalidParameter
from breaker.model import Boom, BoomState


class ReleaseWatch:
    """The rate of the unfiltered vertical force estimate, and whether it shows a release.

    Args:
        dt: Control period (s).
    """

    def __init__(self, dt: float):
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidParameter("dt", dt, "finite and positive (s)")
        self.dt = float(dt)
        self._history: list[float] = []
        self.rate = 0.0

    def reset(self) -> None:
        """Forget the history (the next two samples give zero rate)."""
        self._history.clear()
        self.rate = 0.0

    def update(self, force_z: float) -> float:
        """One unfiltered estimate (N, up); returns its rate over the last two periods (N/s)."""
        h = self._history
        h.append(float(force_z))
        if len(h) > 3:
            del h[0]
        self.rate = (h[-1] - h[0]) / ((len(h) - 1) * self.dt) if len(h) == 3 else 0.0
        return self.rate

    def released(self, force_z: float, feed_n: float, force_fraction: float, rate_per_s: float) -> bool:
        """Whether the latest estimate ``force_z`` (N) shows the feed ``feed_n`` (N) released:
        below ``force_fraction`` of it and falling faster than ``rate_per_s`` times it per second."""
        return force_z < force_fraction * feed_n and self.rate < -rate_per_s * feed_n


def stored_compression(boom: Boom, q: np.ndarray, force: float) -> np.ndarray:
    """The oil columns' deflection ``F C[:, z]`` (m, m, m, rad in x, y, z, pitch) holding the
    upward tool force ``force`` (N) at ``q``: released, the tool's mean position moves by minus
    it (:func:`~breaker.control.stability.tool_compliance`; a boom's column compliance couples Z
    with X, Y and pitch, on the shipped booms by as much as 0.6-1.2 times the Z part)."""
    return np.asarray(max(force, 0.0) * tool_compliance(boom, np.asarray(q, float))[:, 2], float)


def catch_rate(state: BoomState, valves: DeadbandCompensation, travel: np.ndarray, J_task_inv: np.ndarray) -> float:
    """How fast (1/s: fractions of ``travel`` per second) the valves at full opening move the
    tool along ``travel`` (x, y, z, pitch) at ``state``'s posture, the slowest actuator deciding:
    each actuator needs the stroke rate ``J_c W travel`` per unit rate, ``W`` the cycle's right
    inverse of the task Jacobian (``J_task^-1`` on a four-joint boom, shape (n, 4))."""
    rate = state.J_c @ (J_task_inv @ np.asarray(travel, float))
    pos, neg = valves.max_velocity()
    limit = np.where(rate >= 0.0, np.abs(pos), np.abs(neg))
    need = np.abs(rate)
    used = need > 1e-15
    if not used.any():
        return 0.0
    return float(np.min(limit[used] / need[used]))


class Catch:
    """The travel the stop after a break feeds forward, and how much of it is left.

    :meth:`start` takes the travel (x, y, z, pitch; m, rad) and its rate (fractions per second);
    each :meth:`velocity` feeds one control period of it, none once it is fed or ``max_s`` has
    passed since the start.
    """

    def __init__(self) -> None:
        self.travel = np.zeros(4)
        self.rate = 0.0
        self.left = 0.0

    @property
    def active(self) -> bool:
        """Whether part of the travel is still to feed."""
        return self.left > 0.0

    def start(self, travel: np.ndarray, rate: float) -> None:
        """Feed ``travel`` (m, rad) at ``rate`` (1/s); nothing for a zero rate."""
        self.travel = np.asarray(travel, float).copy()
        self.rate = float(rate)
        self.left = 1.0 if self.rate > 0.0 else 0.0

    def clear(self) -> None:
        """Nothing more to feed."""
        self.left = 0.0

    def velocity(self, dt: float, elapsed: float, max_s: float) -> np.ndarray:
        """The feedforward of the next period ``dt`` (s) (m/s, rad/s), ``elapsed`` (s) after the start."""
        if self.left <= 0.0 or elapsed >= max_s:
            self.left = 0.0
            return np.zeros(4)
        step = min(self.rate * dt, self.left)
        self.left -= step
        return self.travel * (step / dt)


def early_break(
    drop_m: float, down_speed_m_s: float, released: bool, give_m: float, speed_limit_m_s: float
) -> bool:
    """The early break: the force estimate shows the release (:meth:`ReleaseWatch.released`)
    with the tool going down faster than ``speed_limit_m_s`` (m/s) and further below the height
    the rock held it at than the rock gives, ``give_m`` (m). A tool coming back down fast from a
    bounce meets the rock at that height: the speed alone does not do here."""
    return released and drop_m > give_m and down_speed_m_s > speed_limit_m_s
