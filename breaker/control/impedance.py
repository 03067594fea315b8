"""Target impedance (thesis 3.1.1 and 3.2.2): design, Tustin discretisation, the per-axis filter.

The admittance ``Z_T^-1(s) = 1 / (m_d s^2 + b_d s + k_d)`` turns a force error (N) into a
position modification (m): ``x_ref = x0 + Z_T^-1 (F_ext - F_ref)``.

Against a stiff rock (``k_e >> k_d``) that admittance alone leaves the force short of its
reference by ``k_d`` times whatever the position loop does not deliver (a spool held in the valve
overlap under load, a sagging column): 2 mm at ``k_d = 1e6`` N/m is 2 kN. An axis may therefore
carry integral action on the force error, ``A(s) = (1 + w_i / s) Z_T^-1(s)``
(:func:`integral_admittance`), whose steady state is the force reference exactly for any constant
position error and any rock stiffness; its state is bounded (anti-windup) and runs only when
the caller asks (:meth:`ImpedanceFilter.step`'s ``integrate``).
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


def integral_admittance(impedance: TargetImpedance, integral_frequency: float) -> tuple[np.ndarray, np.ndarray]:
    """``(1 + w_i / s) / (m_d s^2 + b_d s + k_d)`` as (numerator, denominator), highest power first.

    Args:
        impedance: The target impedance.
        integral_frequency: ``w_i`` (rad/s); 0 gives the plain admittance.

    Raises:
        InvalidParameter: ``integral_frequency`` is negative.
    """
    wi = _positive("integral_frequency", integral_frequency, allow_zero=True)
    if wi == 0.0:
        return impedance.admittance()
    return np.array([1.0, wi]), np.array([impedance.mass, impedance.damping, impedance.stiffness, 0.0])


def integral_coupled_poles(impedance: TargetImpedance, integral_frequency: float, env_stiffness: float) -> np.ndarray:
    """Poles (1/s) of ``A(s)`` (:func:`integral_admittance`) closed around a spring ``k_e`` (N/m)
    through an ideal position loop: roots of ``s (m s^2 + b s + k_d) + k_e (s + w_i)``.

    Routh: stable for every ``k_e >= 0`` exactly when ``w_i < b_d / m_d`` (the cubic's
    ``b (k_d + k_e) > m k_e w_i``).
    """
    k_e = _positive("env_stiffness", env_stiffness, allow_zero=True)
    wi = _positive("integral_frequency", integral_frequency, allow_zero=True)
    m, b, k = impedance.mass, impedance.damping, impedance.stiffness
    return np.roots([m, b, k + k_e, k_e * wi])


class ImpedanceFilter:
    """Per-axis discrete admittances, run once per control cycle.

    Each axis is either compliant (a :class:`TargetImpedance`) or stiff (``None``: no position
    modification). The filter is a direct-form-II-transposed IIR per axis. A compliant axis may
    carry integral action on the force error (``integral``: ``w_i`` in rad/s, see
    :func:`integral_admittance`): a trapezoidal integrator ``I = w_i int e dt`` (N), bounded by
    ``integral_limit`` (N), adds to the error the admittance filters, so its steady state is
    the force reference.

    Args:
        axes: One target impedance (or None for a stiff axis) per Cartesian axis.
        dt: Control period (s).
        method: Discretisation method of :func:`scipy.signal.cont2discrete`.
        integral: ``w_i`` per axis (rad/s), 0 for none; None for none on any axis.
        integral_limit: Bound of each axis' integrator (N); None for unbounded.

    Raises:
        InvalidParameter: A ``w_i`` is negative or not below the axis' ``b_d / m_d`` (unstable
            against a stiff spring), or the limit is not positive.
    """

    def __init__(
        self,
        axes: Sequence[TargetImpedance | None],
        dt: float,
        method: str = "bilinear",
        integral: Sequence[float] | None = None,
        integral_limit: float | None = None,
    ):
        self.axes = tuple(axes)
        self.dt = _positive("dt", dt)
        n = len(self.axes)
        wi = np.zeros(n) if integral is None else np.array([float(w) for w in integral])
        if wi.shape != (n,):
            raise InvalidParameter("integral", list(wi), f"one frequency per axis ({n})")
        for w, imp in zip(wi.tolist(), self.axes, strict=True):
            _positive("integral", w, allow_zero=True)
            if imp is None and w > 0.0:
                raise InvalidParameter("integral", w, "0 on a stiff axis")
            if imp is not None and w >= imp.damping / imp.mass:
                raise InvalidParameter("integral", w, f"below b_d / m_d = {imp.damping / imp.mass:.4g} rad/s")
        self.integral = wi
        self.integral_limit = math.inf if integral_limit is None else _positive("integral_limit", integral_limit)
        self._i = np.zeros(n)
        self._e_prev = np.zeros(n)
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
        """Clear the state, the integrators' too (and optionally start from a steady ``output``, m)."""
        self._s[:] = 0.0
        self._i[:] = 0.0
        self._e_prev[:] = 0.0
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

    @property
    def integral_state(self) -> np.ndarray:
        """The integrators' output ``w_i int e dt`` per axis (N)."""
        return self._i.copy()

    def step(self, force_error: np.ndarray, integrate: bool = False) -> np.ndarray:
        """Advance one sample.

        Args:
            force_error: F_ext - F_ref per axis (N).
            integrate: Run the integrators this sample (else they hold their state).

        Returns:
            The position modification x_mod per axis (m).
        """
        u = np.where(self._active, force_error, 0.0)
        if integrate:
            lim = self.integral_limit
            self._i = np.clip(self._i + 0.5 * self.dt * self.integral * (u + self._e_prev), -lim, lim)
        self._e_prev = u
        u = u + self._i
        b, a, s = self._b, self._a, self._s
        y = b[:, 0] * u + s[:, 0]
        s[:, 0] = b[:, 1] * u - a[:, 1] * y + s[:, 1]
        s[:, 1] = b[:, 2] * u - a[:, 2] * y
        self.output = y
        return y
