"""When the feed force's integral action may run: the force's own progress over one blow period.

Against a rock the force is the integral of the valves' flow into the oil columns, so a force
short of its reference with the spools at the URDF's overlap edge (a real overlap wider than the
URDF's: no flow) stays short for ever under the admittance alone; integral action on the force
error takes that back. Integrating while the force is already on its way (the spool through the
real overlap, the columns filling) only winds the reference past what the flow needs: released,
the integrator overshoots by the columns' stiffness times the reference's excess (measured: x88
campaign row 24, 35 kN feed, 82 kN peak). :class:`FeedGate` lets the integrator run only while
the force does not close its error by itself within ``rise_s``: the error over ``rise_s`` is
larger than the rate at which the force estimate approaches its reference.

The rate is the force's change over one blow period (``<breaker:hammer blow_frequency>``): a
periodic blow force adds nothing to a difference taken one period apart, whatever the estimate's
low-pass leaves of it.

:func:`design_feed` is the feed's other side: the largest feed whose break release
(:func:`~breaker.control.stability.break_release`) keeps the tool inside a bound.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from breaker.control.stability import break_release
from breaker.errors import InvalidParameter
from breaker.model import Boom


class FeedGate:
    """The force's approach rate over one blow period and the integral action's gate.

    Args:
        dt: Control period (s).
        blow_frequency: The hammer's blows per second (Hz).
        rise_s: The integrator runs only while the force would not close its error by itself
            within this long at its present rate (s).

    Raises:
        InvalidParameter: A value is not finite and positive.
    """

    def __init__(self, dt: float, blow_frequency: float, rise_s: float):
        for name, value in (("dt", dt), ("blow_frequency", blow_frequency), ("rise_s", rise_s)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise InvalidParameter(name, value, "finite and positive")
        self.dt = float(dt)
        self.rise_s = float(rise_s)
        #: Samples per blow period (at least one).
        self.period = max(1, round(1.0 / (float(blow_frequency) * self.dt)))
        self._f: deque[float] = deque(maxlen=self.period + 1)

    def reset(self) -> None:
        """Forget the force history (a new contact)."""
        self._f.clear()

    def update(self, force: float) -> None:
        """Add one sample of the force estimate (N)."""
        self._f.append(float(force))

    @property
    def rate(self) -> float:
        """The force's rate over the last blow period (N/s); 0 until a period is filled."""
        if len(self._f) <= self.period:
            return 0.0
        return (self._f[-1] - self._f[0]) / (self.period * self.dt)

    @property
    def mean(self) -> float:
        """The force's mean over the last blow period (N; over what there is before)."""
        last = list(self._f)[-self.period:]
        return sum(last) / len(last) if last else 0.0

    def integrate(self, force_ref: float) -> bool:
        """Whether the integrator may run with the reference ``force_ref`` (N): the force's mean
        over the last blow period does not reach it within ``rise_s`` at :attr:`rate`."""
        if not self._f:
            return False
        short = force_ref - self.mean  # > 0: the force is below its reference
        approach = self.rate if short > 0.0 else -self.rate
        return approach * self.rise_s < abs(short)


@dataclass(frozen=True)
class FeedDesign:
    """The largest feed force whose undamped break release keeps the tool within a bound.

    Released at a break, the oil columns swing the tool by ``swing_per_n`` times the feed
    (:func:`~breaker.control.stability.break_release`: the swing is linear in the force); no
    loop acts within the first trough, so the swing is the max-error budget's to carry.

    Attributes:
        feed_n: The designed feed (N): ``bound_m / max swing_per_n``, at least the hammer's
            ``min_feed_force`` and at most the requested feed.
        limited_by: The cell whose release sets it (the largest swing per newton), or None when
            the requested feed already fits.
        swing_per_n: That cell's undamped swing per newton of feed (m/N).
        below_minimum: The bound would need a feed below the hammer's minimum (``feed_n`` is then
            that minimum and the bound is not met).
    """

    feed_n: float
    limited_by: int | None
    swing_per_n: float
    below_minimum: bool


def design_feed(boom: Boom, poses: Mapping[int, np.ndarray], requested_n: float, bound_m: float) -> FeedDesign:
    """The largest feed up to ``requested_n`` (N) whose undamped release swings the tool by at
    most ``bound_m`` (m) at every pose in ``poses`` (cell number -> joint positions, rad), and at
    least the hammer's ``<breaker:hammer min_feed_force>``.

    Raises:
        InvalidParameter: ``requested_n`` or ``bound_m`` is not finite and positive, or no pose.
        ModelError: The URDF lacks the hydraulic elements.
    """
    for name, value in (("requested_n", requested_n), ("bound_m", bound_m)):
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidParameter(name, value, "finite and positive")
    if not poses:
        raise InvalidParameter("poses", {}, "at least one cell's joint positions")
    per_n = {cell: break_release(boom, np.asarray(q, float), 1.0).swing_m for cell, q in poses.items()}
    cell = max(per_n, key=lambda c: per_n[c])
    largest = bound_m / per_n[cell]
    minimum = float(boom.hydraulics.hammer.min_feed_force)
    if largest >= requested_n:
        return FeedDesign(float(requested_n), None, per_n[cell], False)
    return FeedDesign(max(largest, minimum), cell, per_n[cell], largest < minimum)
