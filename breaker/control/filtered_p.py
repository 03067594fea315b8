"""Filtered proportional control K / (tau s + 1) per channel (thesis 4.2, Table 4.1)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from breaker.errors import InvalidParameter, ModelError
from breaker.model import Boom

#: Thesis Table 4.1 (theta1..theta4): gains and filter time constants, the method's defaults.
THESIS_GAIN = (0.5, 0.7, 0.7, 0.6)
THESIS_TAU = (0.2228, 0.2228, 0.2228, 0.2228)


@dataclass(frozen=True)
class FilteredPGains:
    """Gains of a filtered P controller, one per actuator.

    The controller turns a stroke error (m for cylinders, rad for motors) into an actuator
    velocity demand (m/s, rad/s), so ``gain`` is a loop gain in 1/s whatever the actuator.

    Attributes:
        gain: K per actuator (1/s), positive.
        tau: Filter time constant per actuator (s), positive; the thesis' rule of thumb is
            2..3 over the lowest hydraulic natural frequency.
    """

    gain: tuple[float, ...] = THESIS_GAIN
    tau: tuple[float, ...] = THESIS_TAU

    def __post_init__(self) -> None:
        gain = tuple(float(k) for k in self.gain)
        tau = tuple(float(t) for t in self.tau)
        if len(gain) != len(tau):
            raise InvalidParameter("tau", tau, f"one per gain ({len(gain)} values)")
        for k in gain:
            if not (np.isfinite(k) and k > 0.0):
                raise InvalidParameter("gain", gain, "finite and positive (1/s)")
        for t in tau:
            if not (np.isfinite(t) and t > 0.0):
                raise InvalidParameter("tau", tau, "finite and positive (s)")
        object.__setattr__(self, "gain", gain)
        object.__setattr__(self, "tau", tau)

    @classmethod
    def uniform(cls, n: int, gain: float, tau: float) -> FilteredPGains:
        """The same gain and time constant on ``n`` actuators."""
        return cls((gain,) * n, (tau,) * n)

    @classmethod
    def for_actuators(cls, n: int, gain: Sequence[float] | None = None, tau: Sequence[float] | None = None) -> FilteredPGains:
        """Gains for ``n`` actuators; defaults to thesis Table 4.1 when it has ``n`` entries.

        Raises:
            InvalidParameter: The defaults do not fit ``n`` and none were given.
        """
        g = THESIS_GAIN if gain is None else tuple(gain)
        t = THESIS_TAU if tau is None else tuple(tau)
        if len(g) != n or len(t) != n:
            raise InvalidParameter("gain/tau", (g, t), f"{n} values each (one per actuator)")
        return cls(tuple(g), tuple(t))


def gains_from_boom(boom: Boom, scale: float = 1.0) -> FilteredPGains:
    """Per-actuator gains from the boom's URDF, designed from it where it gives none.

    An actuator may carry ``<breaker:position_control gain="..." tau="..."/>`` (1/s, s), as
    ``breaker tune --write`` puts there; an actuator without it takes the gain designed by
    :func:`breaker.control.gain_design.design_gains` and its time constant. Every gain, the
    URDF's or the designed one, is multiplied by ``scale``; the time constants are not.

    Raises:
        InvalidParameter: ``scale`` is not finite and positive.
        ModelError: An attribute is not a positive number, or the gains must be designed and
            the URDF lacks the hydraulic elements.
    """
    if not (np.isfinite(scale) and scale > 0.0):
        raise InvalidParameter("gain_scale", scale, "finite and positive (1)")
    designed: FilteredPGains | None = None
    gains: list[float] = []
    taus: list[float] = []
    for k, spec in enumerate(boom.description.actuators):
        el = spec.extra.get("position_control", {})
        values = []
        for attr in ("gain", "tau"):
            raw = el.get(attr)
            if raw is None:
                if designed is None:
                    from breaker.control.gain_design import design_gains  # it builds on this module

                    designed = design_gains(boom).gains
                values.append(designed.gain[k] if attr == "gain" else designed.tau[k])
                continue
            try:
                v = float(raw)
            except ValueError as err:
                raise ModelError(f"actuator '{spec.name}' breaker:position_control", raw, f"{attr} must be a number") from err
            if not (np.isfinite(v) and v > 0.0):
                raise ModelError(f"actuator '{spec.name}' breaker:position_control", raw, f"{attr} must be positive")
            values.append(v)
        gains.append(scale * values[0])
        taus.append(values[1])
    return FilteredPGains(tuple(gains), tuple(taus))


class FilteredP:
    """Discrete ``K / (tau s + 1)`` per channel (scipy.signal.cont2discrete).

    Args:
        gains: Gains and time constants.
        dt: Control period (s).
        method: Discretisation method (``"bilinear"`` = Tustin, ``"zoh"``, ...).
    """

    def __init__(self, gains: FilteredPGains, dt: float, method: str = "bilinear"):
        if not dt > 0.0:
            raise InvalidParameter("dt", dt, "positive (s)")
        self.gains = gains
        self.dt = float(dt)
        n = len(gains.gain)
        self._b0 = np.zeros(n)
        self._b1 = np.zeros(n)
        self._a1 = np.zeros(n)
        for i, (k, tau) in enumerate(zip(gains.gain, gains.tau, strict=True)):
            num, den, _ = signal.cont2discrete(([k], [tau, 1.0]), dt, method=method)
            num = np.atleast_1d(np.squeeze(num))
            num = np.concatenate([np.zeros(2 - num.size), num])
            self._b0[i], self._b1[i] = num[0] / den[0], num[1] / den[0]
            self._a1[i] = den[1] / den[0]
        self._u = np.zeros(n)
        self.output = np.zeros(n)

    def reset(self) -> None:
        """Zero the state."""
        self._u[:] = 0.0
        self.output = np.zeros_like(self._u)

    def step(self, error: np.ndarray) -> np.ndarray:
        """One sample: error in, filtered P output out (same units times 1/s)."""
        e = np.asarray(error, float)
        y: np.ndarray = self._b0 * e + self._b1 * self._u - self._a1 * self.output
        self._u = e.copy()
        self.output = y
        return y
