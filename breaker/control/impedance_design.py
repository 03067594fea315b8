"""The Z impedance designed against the position loop and the rock's stiffness range.

The admittance, the position loop it commands and the rock form one loop: with the loop
``G_P = K / (tau s^2 + s + K)`` along Z (:func:`breaker.control.stability.task_gain`), the oil
columns' compliance ``c_h`` at the tool, the force low-pass ``T_f`` and a rock spring ``k_e``,
the coupled characteristic polynomial is (:func:`breaker.control.stability.coupled_poles`)

    (tau s^2 + s + K)(m_d s^2 + b_d s + k_d)(T_f s + 1)
        + k_e [K + c_h (tau s^2 + s)(m_d s^2 + b_d s + k_d)(T_f s + 1)].

On stiff rock (``k_e c_h >> 1``) it is a force loop of gain ``K / (c_h k_d)`` through the
filter ``tau`` and the admittance: even an instant admittance leaves the damping ratio at most
``1 / (2 sqrt(tau K / (c_h k_d)))``, so ``k_d`` bounds what ``m_d`` and ``b_d`` can do.
The design keeps the thesis' parametrisation (:meth:`TargetImpedance.design`: a natural
frequency and a damping ratio against the expected series stiffness) and picks the pair whose
coupled poles' smallest damping ratio over the rock's stiffness range is largest, the natural
frequency at most :attr:`ImpedanceRules.max_frequency_dt` / dt; with ``raise_stiffness`` the
smallest ``k_d`` (from the configured one up) that reaches the required damping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.control.impedance import TargetImpedance
from breaker.control.stability import Environment, InnerLoop, coupled_poles, damping_ratio
from breaker.errors import InvalidParameter


@dataclass(frozen=True)
class ImpedanceRules:
    """The method's settings.

    Attributes:
        damping_ratio: Required smallest damping ratio of the coupled poles (1).
        stiffness_range: The rock's stiffness range as factors on the expected stiffness (1, 1):
            the campaigns' 1e7..6e7 N/m around 3e7 N/m.
        max_frequency_dt: Largest admittance natural frequency times the control period (1).
        raise_stiffness: Raise k_d (up to ``max_stiffness_factor`` times) when the required damping
            is out of reach at the configured k_d.
        max_stiffness_factor: Bound of that raise (1).
        samples: Rock stiffnesses checked over the range.
    """

    damping_ratio: float = 0.6
    stiffness_range: tuple[float, float] = (1.0 / 3.0, 2.0)
    max_frequency_dt: float = 0.25
    raise_stiffness: bool = False
    max_stiffness_factor: float = 4.0
    samples: int = 9

    def __post_init__(self) -> None:
        if not 0.0 < self.damping_ratio <= 1.0:
            raise InvalidParameter("damping_ratio", self.damping_ratio, "in (0, 1]")
        lo, hi = self.stiffness_range
        if not (0.0 < lo <= 1.0 <= hi and math.isfinite(hi)):
            raise InvalidParameter("stiffness_range", self.stiffness_range, "0 < low <= 1 <= high, finite")
        if not 0.0 < self.max_frequency_dt <= 1.0:
            raise InvalidParameter("max_frequency_dt", self.max_frequency_dt, "in (0, 1]")
        if not (math.isfinite(self.max_stiffness_factor) and self.max_stiffness_factor >= 1.0):
            raise InvalidParameter("max_stiffness_factor", self.max_stiffness_factor, "finite and >= 1")
        if self.samples < 2:
            raise InvalidParameter("samples", self.samples, "at least 2")


@dataclass(frozen=True)
class ImpedanceDesign:
    """A designed Z impedance and its coupled poles' damping.

    Attributes:
        impedance: m_d, b_d, k_d.
        natural_frequency: The design's natural frequency against the expected series stiffness (rad/s).
        design_damping: The design's damping ratio against it (1).
        damping_ratio: Smallest damping ratio of the coupled poles over the rock range (1).
        slowest_decay: Smallest ``-Re p`` of the coupled poles over the range (1/s).
        rock: The rock stiffnesses checked (N/m).
        bound: The stiff-rock bound ``1 / (2 sqrt(tau K / (c_h k_d)))`` (inf without c_h).
    """

    impedance: TargetImpedance
    natural_frequency: float
    design_damping: float
    damping_ratio: float
    slowest_decay: float
    rock: tuple[float, ...]
    bound: float


def coupled_damping(impedance: TargetImpedance, inner: InnerLoop, rock: np.ndarray, env_damping: float = 0.0) -> tuple[float, float]:
    """Smallest damping ratio (1) and decay rate (1/s) of the coupled poles over the rock springs."""
    zeta, decay = math.inf, math.inf
    for k in rock:
        p = coupled_poles(impedance, Environment(0.0, env_damping, float(k)), inner)
        zeta = min(zeta, damping_ratio(p))
        decay = min(decay, float(np.min(-p.real)))
    return zeta, decay


def design_impedance(
    inner: InnerLoop,
    stiffness: float,
    env_stiffness: float,
    dt: float,
    env_damping: float = 0.0,
    rules: ImpedanceRules | None = None,
) -> ImpedanceDesign:
    """Design the Z impedance for ``inner`` against rock around ``env_stiffness`` (N/m).

    Args:
        inner: The position loop along Z (gain, filter, oil-column compliance, force lag).
        stiffness: The configured k_d (N/m).
        env_stiffness: The expected rock stiffness (N/m).
        dt: Control period (s).
        env_damping: Environment damping (N s/m).
        rules: Settings.

    Raises:
        InvalidParameter: A value is not positive.
    """
    r = ImpedanceRules() if rules is None else rules
    for name, v in (("stiffness", stiffness), ("env_stiffness", env_stiffness), ("dt", dt)):
        if not (math.isfinite(v) and v > 0.0):
            raise InvalidParameter(name, v, "finite and positive")
    rock = env_stiffness * np.geomspace(r.stiffness_range[0], r.stiffness_range[1], r.samples)
    k_series = 1.0 / (1.0 / env_stiffness + inner.compliance)
    w_max = r.max_frequency_dt / dt
    freqs = np.geomspace(w_max / 40.0, w_max, 25)
    zetas = np.geomspace(0.3, 3.0, 21)
    kds = [stiffness] if not r.raise_stiffness else list(stiffness * np.geomspace(1.0, r.max_stiffness_factor, 13))
    best: ImpedanceDesign | None = None
    for kd in kds:
        for w in freqs:
            for zd in zetas:
                try:
                    z = TargetImpedance.design(kd, float(w), float(zd), k_series, env_damping)
                except InvalidParameter:
                    continue
                zeta, decay = coupled_damping(z, inner, rock, env_damping)
                if best is None or zeta > best.damping_ratio + 1e-9:
                    c = inner.compliance
                    bound = math.inf if c == 0.0 else 1.0 / (2.0 * math.sqrt(inner.tau * inner.gain / (c * kd)))
                    best = ImpedanceDesign(z, float(w), float(zd), zeta, decay, tuple(float(k) for k in rock), bound)
        if best is not None and best.damping_ratio >= r.damping_ratio:
            break
    if best is None:
        raise InvalidParameter("env_damping", env_damping, "below every designed total damping")
    return best
