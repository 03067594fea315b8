"""Contact and break evidence a wrong model cannot fake.

A pressure-based force estimate (:mod:`breaker.control.force_estimator`) is only as good as the
model behind it: a hammer lighter or heavier than its URDF, link masses or pressure sensor
offsets shift it by a constant in free air, which reads as contact (or hides it). This module
holds the three pieces the sequence combines against that:

* :class:`ForceTare`: the free-air baseline of the estimate, averaged while the boom is settled
  above the cell, subtracted from every later estimate of that target; its spread over the same
  window is the estimate's noise level, which sizes the contact threshold;
* :class:`VerticalSpeed`: the measured vertical tool speed (finite difference of the measured
  tool height, low-passed);
* :func:`tool_stopped` and :func:`tool_falling`: the motion evidence. Contact needs the force
  rise *and* the tool stopping (its measured descent well below the commanded one, and not going
  up either: a boom hunting across its valve overlap turns round with a force peak); a break
  needs the force drop *and* the tool going down;
* :func:`contact_threshold`: the force that declares contact, from the measured noise level;
* :class:`FreeAirBaseline`: the slow drift of the estimate while the tool descends freely (a
  model whose masses differ from the plant's is off by an amount that changes with the posture):
  the detector sees the estimate less it, and the tare takes it at the contact.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from breaker.errors import InvalidParameter


class ForceTare:
    """The free-air baseline of a force estimate, taken as the mean over a window of samples.

    Between :meth:`start` and :meth:`fix` the :meth:`add` samples enter the mean (the last
    ``window`` of them when a window is given: a sliding window whose end need not be known in
    advance); :meth:`fix` makes the mean the offset that :meth:`apply` subtracts and the standard
    deviation the :attr:`spread`. Without a fixed tare the offset and the spread are zero (the
    estimate passes unchanged).

    Args:
        size: Number of components of the estimate.
        window: Samples averaged at most (the latest); None for all since :meth:`start`.
    """

    def __init__(self, size: int = 4, window: int | None = None):
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise InvalidParameter("size", size, "an integer >= 1")
        if window is not None and (isinstance(window, bool) or not isinstance(window, int) or window < 1):
            raise InvalidParameter("window", window, "None or an integer >= 1")
        self.offset = np.zeros(size)
        self.spread = np.zeros(size)
        self.window = window
        self._samples: deque[np.ndarray] = deque(maxlen=window)

    @property
    def samples(self) -> int:
        """Samples in the window being averaged."""
        return len(self._samples)

    def clear(self) -> None:
        """No offset, no spread, no window."""
        self.offset = np.zeros_like(self.offset)
        self.spread = np.zeros_like(self.spread)
        self.start()

    def start(self) -> None:
        """Open a new averaging window (the current offset stays applied until :meth:`fix`)."""
        self._samples.clear()

    def add(self, force: np.ndarray) -> None:
        """One free-air sample of the untared estimate (N, N m)."""
        self._samples.append(np.asarray(force, float).copy())

    def fix(self) -> np.ndarray:
        """Make the window's mean the offset (and its standard deviation the spread) and return
        the offset (N, N m); no samples keep the old ones."""
        if self._samples:
            window = np.array(self._samples)
            self.offset = np.mean(window, axis=0)
            self.spread = np.std(window, axis=0)
        return self.offset.copy()

    def apply(self, force: np.ndarray) -> np.ndarray:
        """The estimate minus its free-air baseline (N, N m)."""
        return np.asarray(force, float) - self.offset

    def shift(self, delta: np.ndarray) -> None:
        """Add ``delta`` (N, N m) to the offset: a free-air drift measured since the tare."""
        self.offset = self.offset + np.asarray(delta, float)


class FreeAirBaseline:
    """A slow first-order follower of a (tared) force estimate, fed only while the tool is known
    to be in free air: what the estimate reads with nothing touching the tool at the current
    posture. A contact raises the estimate within tens of milliseconds; a wrong model's posture-
    dependent offset drifts over the whole descent, far slower than ``time_constant_s``.

    Args:
        dt: Sample period (s).
        time_constant_s: Time constant of the follower (s).

    Raises:
        InvalidParameter: A period or time constant that is not finite and positive.
    """

    def __init__(self, dt: float, time_constant_s: float):
        for name, v in (("dt", dt), ("time_constant_s", time_constant_s)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive (s)")
        self._a = 1.0 - math.exp(-float(dt) / float(time_constant_s))
        self.value = 0.0

    def reset(self, value: float = 0.0) -> None:
        """Start again from ``value`` (N)."""
        self.value = float(value)

    def update(self, force: float) -> float:
        """One free-air sample (N); returns the baseline (N)."""
        self.value += self._a * (float(force) - self.value)
        return self.value


class VerticalSpeed:
    """Measured vertical tool speed: finite difference of the measured height, first-order low-pass.

    Args:
        dt: Sample period (s).
        cutoff_hz: Low-pass corner (Hz), below Nyquist.
    """

    def __init__(self, dt: float, cutoff_hz: float):
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
            raise InvalidParameter("dt", dt, "finite and positive (s)")
        if not (isinstance(cutoff_hz, int | float) and 0.0 < cutoff_hz < 0.5 / dt):
            raise InvalidParameter("cutoff_hz", cutoff_hz, f"positive and below Nyquist {0.5 / dt:g} Hz")
        self.dt = float(dt)
        w = 2.0 * math.pi * cutoff_hz
        k = 2.0 / (w * dt)
        self._alpha, self._beta = 1.0 / (1.0 + k), (k - 1.0) / (k + 1.0)
        self._z: float | None = None
        self._raw_prev = 0.0
        self.speed = 0.0

    def reset(self) -> None:
        """Forget the previous height (the next sample gives zero speed)."""
        self._z = None
        self._raw_prev = 0.0
        self.speed = 0.0

    def update(self, z: float) -> float:
        """One measured height (m); returns the filtered speed (m/s, positive up)."""
        raw = 0.0 if self._z is None else (float(z) - self._z) / self.dt
        self._z = float(z)
        self.speed = self._beta * self.speed + self._alpha * (raw + self._raw_prev)
        self._raw_prev = raw
        return self.speed


def tool_stopped(measured_down_m_s: float, commanded_down_m_s: float, ratio: float) -> bool:
    """Whether the tool has stopped against something: commanded down, measured well below it.

    Args:
        measured_down_m_s: Measured descent speed (m/s, positive down).
        commanded_down_m_s: Commanded descent speed (m/s, positive down).
        ratio: The tool counts as stopped below this fraction of the commanded speed (1).
    """
    return commanded_down_m_s > 0.0 and measured_down_m_s < ratio * commanded_down_m_s


def tool_held(measured_down_m_s: float, commanded_down_m_s: float, ratio: float) -> bool:
    """Whether the tool is held still while commanded down: its measured speed, up or down, below
    a fraction of the commanded descent (a tool going up is not stopped by a rock under it).

    Args:
        measured_down_m_s: Measured descent speed (m/s, positive down).
        commanded_down_m_s: Commanded descent speed (m/s, positive down).
        ratio: The tool counts as held below this fraction of the commanded speed (1).
    """
    return commanded_down_m_s > 0.0 and abs(measured_down_m_s) < ratio * commanded_down_m_s


def contact_threshold(floor_n: float, spread_n: float, spread_factor: float) -> float:
    """The force that declares contact (N): the larger of a floor and a multiple of the free-air
    noise level of the estimate (its standard deviation while settled), so that noise alone
    crosses it with a Gaussian tail probability of ``spread_factor`` sigmas per sample.

    Args:
        floor_n: Smallest threshold (N), positive.
        spread_n: Measured standard deviation of the estimate in free air (N), non-negative.
        spread_factor: Multiple of the spread (1), non-negative.

    Raises:
        InvalidParameter: A negative or non-finite argument, or a floor that is not positive.
    """
    if not (math.isfinite(floor_n) and floor_n > 0.0):
        raise InvalidParameter("floor_n", floor_n, "finite and positive (N)")
    for name, v in (("spread_n", spread_n), ("spread_factor", spread_factor)):
        if not (math.isfinite(v) and v >= 0.0):
            raise InvalidParameter(name, v, "finite and non-negative")
    return max(float(floor_n), float(spread_factor) * float(spread_n))


def tool_falling(drop_m: float, down_speed_m_s: float, drop_limit_m: float, speed_limit_m_s: float) -> bool:
    """Whether the tool goes down (the rock gave way): dropped or moving down beyond the limits.

    Args:
        drop_m: How far the tool is below where it met the rock (m, positive down).
        down_speed_m_s: Measured descent speed (m/s, positive down).
        drop_limit_m: A larger drop is downward motion (m).
        speed_limit_m_s: A faster descent is downward motion (m/s).
    """
    return drop_m > drop_limit_m or down_speed_m_s > speed_limit_m_s
