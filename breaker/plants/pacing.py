"""Real-time pacing: hold a loop to the plant's clock at a chosen speed, without drift."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from breaker.errors import InvalidParameter


class Pacer:
    """Deadline-based pacing of a control loop against the plant's clock.

    Plant time ``t`` is due at wall time ``wall0 + (t - t0) / speed``, both anchored at
    :meth:`start`. Each deadline is computed from the anchor, never from the previous wake-up,
    so sleeping late does not accumulate (no drift). A cycle that ends after its deadline is an
    overrun; one that falls more than ``max_lag_s`` behind re-anchors instead of trying to
    catch up in a burst. A speed of 0 (or below) runs as fast as possible: no sleep, only a
    yield to other threads, and the anchor follows along so a later positive speed starts
    from now.

    Args:
        speed: Plant seconds per wall second, or a callable asked once per cycle (a speed that
            changes, e.g. fast while the boom works and real time while it is idle).
        max_lag_s: Wall time behind schedule after which the pacer gives up catching up (s).
        clock: Monotonic wall clock (s).
        sleep: Sleeps the given wall time (s).

    Raises:
        InvalidParameter: A negative or non-finite fixed speed, or a non-positive lag.
    """

    def __init__(
        self,
        speed: float | Callable[[], float] = 1.0,
        *,
        max_lag_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ):
        if not callable(speed) and not (math.isfinite(speed) and speed >= 0.0):
            raise InvalidParameter("speed", speed, "a finite number >= 0 (0: as fast as possible)")
        if not max_lag_s > 0.0:
            raise InvalidParameter("max_lag_s", max_lag_s, "positive (s)")
        self._speed = speed
        self.max_lag_s = float(max_lag_s)
        self._clock = clock
        self._sleep = sleep
        self._t0: float | None = None
        self._wall0 = 0.0
        self._last_speed: float | None = None
        self.cycles = 0
        self.overruns = 0
        self.resyncs = 0

    @property
    def speed(self) -> float:
        """The speed now (plant s per wall s)."""
        return float(self._speed() if callable(self._speed) else self._speed)

    def start(self, plant_time: float) -> None:
        """Anchor the schedule: ``plant_time`` (s) is due now."""
        self._t0 = float(plant_time)
        self._wall0 = self._clock()
        self._last_speed = self.speed

    def wait(self, plant_time: float) -> None:
        """Sleep until ``plant_time`` (s, on the plant's clock) is due; count an overrun if late.

        The first call (without :meth:`start`) only anchors the schedule.
        """
        speed = self.speed
        previous, self._last_speed = self._last_speed, speed
        rescaled = previous is not None and previous > 0.0 and speed != previous
        if self._t0 is None or speed <= 0.0 or rescaled:
            # not anchored, as fast as possible, or a new speed: due now, start over from here
            # (after running as fast as possible the anchor is the previous cycle: keep it)
            first = self._t0 is None
            self._t0, self._wall0 = float(plant_time), self._clock()
            if not first:
                self.cycles += 1
            if speed <= 0.0:
                self._sleep(0.0)  # let other threads (a web server) run
            return
        self.cycles += 1
        ahead = (plant_time - self._t0) / speed - (self._clock() - self._wall0)
        if ahead > 0.0:
            self._sleep(ahead)
            return
        self.overruns += 1
        if ahead < -self.max_lag_s:  # fell far behind (a slow cycle): do not try to catch up
            self.resyncs += 1
            self._t0, self._wall0 = float(plant_time), self._clock()
