"""Target impedance (thesis 3.1.1 and 3.2.2): design, Tustin discretisation, the per-axis filter.

The admittance ``Z_T^-1(s) = 1 / (m_d s^2 + b_d s + k_d)`` turns a force error (N) into a
position modification (m): ``x_ref = x0 + Z_T^-1 (F_ext - F_ref)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from breaker.errors import InvalidParameter


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    value = float(value)
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (math.isfinite(value) and ok):
        raise InvalidParameter(name, value, "finite and " + ("non-negative" if allow_zero else "positive"))
    return value


@dataclass(frozen=True)
class TargetImpedance:
    """A second-order target impedance along one axis.

    Attributes:
        mass: Desired inertia m_d (kg).
        damping: Desired damping b_d (N s/m).
        stiffness: Desired stiffness k_d (N/m).
    """

    mass: float
    damping: float
    stiffness: float

    def __post_init__(self) -> None:
        _positive("mass", self.mass)
        _positive("damping", self.damping)
        _positive("stiffness", self.stiffness)

    @classmethod
    def design(
        cls,
        stiffness: float,
        natural_frequency: float,
        damping_ratio: float,
        env_stiffness: float = 0.0,
        env_damping: float = 0.0,
    ) -> TargetImpedance:
        """Design from stiffness, natural frequency and damping ratio (thesis 3.2.2).

        ``m_d = (k_d + k_e) / w^2`` and ``b_d + b_e = 2 zeta sqrt(m_d (k_d + k_e))``, so that the
        coupled system (target plus an environment spring-damper) has the requested natural
        frequency and damping. The thesis prints ``m_d = sqrt(...)`` but its numbers use this.

        Args:
            stiffness: k_d (N/m).
            natural_frequency: w_d (rad/s).
            damping_ratio: zeta_d (1).
            env_stiffness: k_e of the expected environment (N/m), 0 for the free target.
            env_damping: b_e of the expected environment (N s/m).

        Raises:
            InvalidParameter: A value is not positive, or the environment damping alone exceeds
                the requested damping.
        """
        k = _positive("stiffness", stiffness)
        w = _positive("natural_frequency", natural_frequency)
        zeta = _positive("damping_ratio", damping_ratio)
        k_e = _positive("env_stiffness", env_stiffness, allow_zero=True)
        b_e = _positive("env_damping", env_damping, allow_zero=True)
        m = (k + k_e) / w**2
        b = 2.0 * zeta * math.sqrt(m * (k + k_e)) - b_e
        if b <= 0.0:
            raise InvalidParameter("env_damping", b_e, f"below the total damping {b + b_e:.4g} N s/m")
        return cls(m, b, k)

    @property
    def natural_frequency(self) -> float:
        """sqrt(k_d / m_d) (rad/s)."""
        return math.sqrt(self.stiffness / self.mass)

    @property
    def damping_ratio(self) -> float:
        """b_d / (2 sqrt(m_d k_d))."""
        return self.damping / (2.0 * math.sqrt(self.mass * self.stiffness))

    def admittance(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous admittance ``1 / (m_d s^2 + b_d s + k_d)`` as (numerator, denominator)."""
        return np.array([1.0]), np.array([self.mass, self.damping, self.stiffness])

    def discretize(self, dt: float, method: str = "bilinear") -> DiscreteAdmittance:
        """The admittance as a discrete IIR filter (scipy.signal.cont2discrete, Tustin by default).

        Args:
            dt: Sample period (s).
            method: Any method of :func:`scipy.signal.cont2discrete`.

        Raises:
            InvalidParameter: ``dt`` is not positive.
        """
        dt = _positive("dt", dt)
        num, den = self.admittance()
        numd, dend, _ = signal.cont2discrete((num, den), dt, method=method)
        numd = np.atleast_1d(np.squeeze(numd))
        return DiscreteAdmittance(tuple(float(x) for x in numd), tuple(float(x) for x in dend), dt)

    def step_response(self, t_end: float | None = None, n: int = 20001) -> tuple[np.ndarray, np.ndarray]:
        """Unit-force step response of the continuous admittance: times (s), positions (m)."""
        if t_end is None:
            slow = min(abs(np.roots(self.admittance()[1]).real))
            t_end = 12.0 / slow
        t = np.linspace(0.0, t_end, n)
        t, y = signal.step(signal.lti(*self.admittance()), T=t)
        return t, y

    def settling_time(self, band: float = 0.02) -> float:
        """Time after which the step response stays within ``band`` of its final value (s).

        Computed from the step response, not a rule of thumb.
        """
        t, y = self.step_response()
        final = 1.0 / self.stiffness
        outside = np.flatnonzero(np.abs(y - final) > band * final)
        if outside.size == 0:
            return 0.0
        i = int(outside[-1])
        if i + 1 >= t.size:
            return float(t[-1])
        # interpolate the crossing of the band edge
        e0, e1 = abs(y[i] - final) - band * final, abs(y[i + 1] - final) - band * final
        return float(t[i] + (t[i + 1] - t[i]) * e0 / (e0 - e1))


@dataclass(frozen=True)
class DiscreteAdmittance:
    """A discrete transfer function ``num(z) / den(z)`` (highest power first, den[0] = 1).

    Attributes:
        num: Numerator coefficients.
        den: Denominator coefficients.
        dt: Sample period (s).
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    dt: float

    def dc_gain(self) -> float:
        """Static gain (m/N)."""
        return sum(self.num) / sum(self.den)


class ImpedanceFilter:
    """Per-axis discrete admittances, run once per control cycle.

    Each axis is either compliant (a :class:`TargetImpedance`) or stiff (``None``: no position
    modification). The filter is a direct-form-II-transposed IIR per axis.

    Args:
        axes: One target impedance (or None for a stiff axis) per Cartesian axis.
        dt: Control period (s).
        method: Discretisation method of :func:`scipy.signal.cont2discrete`.
    """

    def __init__(self, axes: Sequence[TargetImpedance | None], dt: float, method: str = "bilinear"):
        self.axes = tuple(axes)
        self.dt = _positive("dt", dt)
        n = len(self.axes)
        self._b = np.zeros((n, 3))
        self._a = np.zeros((n, 3))
        self._active = np.zeros(n, dtype=bool)
        self.discrete: list[DiscreteAdmittance | None] = []
        for i, imp in enumerate(self.axes):
            if imp is None:
                self.discrete.append(None)
                continue
            d = imp.discretize(dt, method)
            self.discrete.append(d)
            b = np.zeros(3)
            b[3 - len(d.num):] = d.num
            self._b[i] = b
            self._a[i] = d.den
            self._active[i] = True
        self._s = np.zeros((n, 2))
        self._k = np.array([1.0 if imp is None else imp.stiffness for imp in self.axes])
        self.output = np.zeros(n)

    def reset(self, output: np.ndarray | None = None) -> None:
        """Clear the state (and optionally start from a steady ``output``, m)."""
        self._s[:] = 0.0
        self.output = np.zeros(len(self.axes))
        if output is not None:
            out = np.asarray(output, float)
            # steady state of DF-II-T for constant input u with y = out: u = k_d out
            for i in np.flatnonzero(self._active):
                b, a = self._b[i], self._a[i]
                u = out[i] * self._k[i]
                self._s[i, 1] = b[2] * u - a[2] * out[i]
                self._s[i, 0] = b[1] * u - a[1] * out[i] + self._s[i, 1]
            self.output = np.where(self._active, out, 0.0)

    def step(self, force_error: np.ndarray) -> np.ndarray:
        """Advance one sample.

        Args:
            force_error: F_ext - F_ref per axis (N).

        Returns:
            The position modification x_mod per axis (m).
        """
        u = np.where(self._active, force_error, 0.0)
        b, a, s = self._b, self._a, self._s
        y = b[:, 0] * u + s[:, 0]
        s[:, 0] = b[:, 1] * u - a[:, 1] * y + s[:, 1]
        s[:, 1] = b[:, 2] * u - a[:, 2] * y
        self.output = y
        return y
