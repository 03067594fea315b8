"""Parking strokes at rest: no limit cycle on a valve whose overlap is not exactly known.

At rest a closed-centre valve whose compensation is off by ``d`` of spool travel is a dead zone
(``d`` < 0: no flow until something winds the spool through ``|d|``) or a relay (``d`` > 0: any
demand opens the real valve by ``d``, the stroke moves at the speed that opening gives whatever
the error). A position loop with an integral limit-cycles on either: on the dead zone the
integral winds up while the stroke stands and kicks it past the reference when the valve opens
(the stored demand is a speed), on the relay it reverses only after the integral has unwound,
and gear play or static friction add the same delay. A learnt overlap is never exact to the
``|d|`` of a few thousandths that this needs.

:class:`StrokePark` makes the rest loop immune to either sign of ``d``:

- *park*: a stroke within its band ``b`` of the reference gets a neutral spool (the shut valve
  holds it; a closed-centre valve holds a load without flow) until its error leaves
  ``release * b`` (hysteresis against encoder counts and gear play). A relay stroke enters the
  band and stops there: it cannot cross to the other side unless it coasts ``(release + 1) b``.
- *sweep* instead of the integral: a stroke outside its band that does not come closer (its error
  shrank by less than ``b / 2`` over the last ``window`` cycles) has its spool pushed further
  towards the error at ``sweep_rate`` (fraction of travel per s) up to ``sweep_limit``: it crosses
  an uncompensated dead zone of any width within the limit in ``|d| / sweep_rate``, and the push
  stops growing as soon as the stroke moves, so it moves at the speed of a spool just past the
  real edge (no stored speed to kick it past the reference). The push is dropped when the stroke
  parks or its error changes sign (the other side's overlap is another one).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from breaker.errors import InvalidParameter


class StrokePark:
    """The park and sweep state of ``n`` strokes.

    Args:
        n: Number of strokes.
        dt: Control period (s).
        release: A parked stroke drives again outside this many bands (> 1).
        window: Cycles over which a stroke must come closer by half a band to count as moving.
        sweep_rate: Growth of the push of a stroke that stands outside its band (fraction of spool
            travel per s, >= 0).
        sweep_limit: Largest push (fraction of spool travel, in [0, 1)).

    Attributes:
        parked: Per stroke, parked now.
        push: Per stroke, the signed spool push of the sweep (fraction of travel).
    """

    def __init__(self, n: int, dt: float, release: float = 2.0, window: int = 10, sweep_rate: float = 0.0,
                 sweep_limit: float = 0.0):
        if not (isinstance(release, int | float) and math.isfinite(release) and release > 1.0):
            raise InvalidParameter("release", release, "finite and above 1")
        if not (isinstance(window, int) and window >= 1):
            raise InvalidParameter("window", window, "a whole number of cycles >= 1")
        if not (isinstance(sweep_rate, int | float) and math.isfinite(sweep_rate) and sweep_rate >= 0.0):
            raise InvalidParameter("sweep_rate", sweep_rate, "finite and non-negative (per s)")
        if not (isinstance(sweep_limit, int | float) and 0.0 <= sweep_limit < 1.0):
            raise InvalidParameter("sweep_limit", sweep_limit, "in [0, 1) (fraction of spool travel)")
        self.dt = float(dt)
        self.release = float(release)
        self.sweep_rate = float(sweep_rate)
        self.sweep_limit = float(sweep_limit)
        self.parked = np.zeros(n, dtype=bool)
        self.push = np.zeros(n)
        self._past: deque[np.ndarray] = deque(maxlen=window)
        self.active = False

    def clear(self) -> None:
        """Nothing parked, no push, the motion history forgotten (outside the rest phases)."""
        self.unpark()
        self._past.clear()
        self.active = False

    def unpark(self) -> None:
        """Nothing parked and no push (the motion history kept): the loop drives again."""
        self.parked[:] = False
        self.push[:] = 0.0

    def standing(self, error: np.ndarray, band: np.ndarray) -> np.ndarray:
        """Per stroke, whether it stands off its reference: outside its band (m, rad) and its
        error (m, rad) shrank by less than half a band over the last ``window`` cycles (the
        motion history is updated: call once a cycle)."""
        mag = np.abs(np.asarray(error, float))
        b = np.asarray(band, float)
        full = len(self._past) == self._past.maxlen
        closer = (self._past[0] - mag >= 0.5 * b) if full else np.ones(len(mag), dtype=bool)
        self._past.append(mag)
        out: np.ndarray = ~closer & (mag > b)
        self.active = True
        return out

    def step(self, error: np.ndarray, band: np.ndarray, groups: tuple[tuple[int, ...], ...] = ()) -> None:
        """One cycle with the strokes' errors (m, rad) and bands (m, rad; 0: never parked).
        ``groups``: strokes fed by one valve section, parked only together."""
        e = np.asarray(error, float)
        b = np.asarray(band, float)
        mag = np.abs(e)
        parked = np.where(self.parked, mag <= self.release * b, mag < b)
        for group in groups:
            if not all(parked[k] for k in group):
                parked[list(group)] = False
        self.parked[:] = parked
        stands = ~parked & self.standing(e, b)
        push = np.where(parked | (self.push * e < 0.0), 0.0, self.push)
        grown = np.clip(push + np.sign(e) * self.sweep_rate * self.dt, -self.sweep_limit, self.sweep_limit)
        self.push = np.where(stands, grown, push)
        self.active = True

    def apply(self, spool: np.ndarray, limit: float = 1.0) -> np.ndarray:
        """The spool set-points with the parked strokes neutral and the pushes added, within
        ``limit`` (fraction of travel)."""
        out = np.clip(np.asarray(spool, float) + self.push, -limit, limit)
        return np.where(self.parked, 0.0, out)
