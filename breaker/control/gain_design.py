"""Position-loop gains designed from a boom's URDF (thesis 4.2, Linjama's rules), with margins.

For each actuator the oil columns and the inertia they carry form a spring-mass resonance,
``omega_h = sqrt(k_h / m)`` with ``k_h = B (A1^2 / V1 + A2^2 / V2)`` (chamber volumes at the
stroke) and ``m`` the inertia reflected to the actuator, ``(J_c^-T M J_c^-1)_kk`` (the other
actuators held). It is lowest somewhere in the joint box, so the box is sampled. Then:

* the filter time constant is thesis Eq. 4.1's rule ``tau = (2..3) / omega_h,min`` with the
  boom's lowest frequency (one time constant for all channels, as in Table 4.1);
* each channel's gain K is the largest that keeps a gain margin over its own loop
  ``K / (s (tau s + 1)) * H_h(s) * H_v(s) * exp(-s T_d)`` (the resonance at that actuator's
  lowest frequency, with the hydraulic damping ``zeta_h`` of its viscous friction but never
  below :attr:`DesignRules.damping_floor`; the valve's second-order spool; the control
  period's delay), and a phase margin, both printed by ``breaker tune``;
* the speeds follow from the valve's flow at the supply pressure's drop, shared by the pump
  (each actuator alone gets at most the pump's flow), over the piston areas, and the
  accelerations from the supply pressure's force over the reflected inertia.

The valve's flow gain varies with the load pressure, but the deadband compensation divides
the demanded flow by the measured metering-edge drop (the orifice law), so the loop gain the
filter sees stays K; the flow gains over the box set the speed limits instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from breaker.control.filtered_p import FilteredPGains
from breaker.control.stability import hydraulic_stiffness
from breaker.errors import InvalidParameter
from breaker.kinematics.closed_form import halton
from breaker.model import Boom
from breaker.model.actuator import reflected_inertia


@dataclass(frozen=True)
class DesignRules:
    """The method's settings (not the boom's numbers).

    Attributes:
        filter_factor: tau = filter_factor / omega_h,min (thesis: 2..3).
        gain_margin: Required gain margin of every channel's loop (1; 4 = 12 dB).
        phase_margin_deg: Required phase margin (deg).
        damping_floor: Smallest hydraulic damping ratio assumed (1): the valve's flow-pressure
            coefficient and seal friction damp the resonance, the URDF's viscous term alone
            under-states it.
        dt: Control period (s); the loop delay is 1.5 periods (hold plus computation).
        samples: Joint-box samples for the lowest frequencies.
    """

    filter_factor: float = 2.0
    gain_margin: float = 4.0
    phase_margin_deg: float = 60.0
    damping_floor: float = 0.05
    dt: float = 0.01
    samples: int = 256

    def __post_init__(self) -> None:
        for name in ("filter_factor", "gain_margin", "phase_margin_deg", "damping_floor", "dt"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if not 2.0 <= self.filter_factor <= 3.0:
            raise InvalidParameter("filter_factor", self.filter_factor, "in [2, 3] (thesis Eq. 4.1)")
        if self.samples < 8:
            raise InvalidParameter("samples", self.samples, "at least 8")


@dataclass(frozen=True)
class ChannelDesign:
    """The design of one actuator's loop.

    Attributes:
        actuator: Its name.
        omega_h_min: Lowest hydraulic natural frequency over the box (rad/s).
        q_at_min: Joint angles where it is lowest (rad).
        mass: Reflected inertia there (kg; kg m^2 for a motor shaft).
        zeta_h: Hydraulic damping ratio used (1).
        gain: Designed K (1/s).
        tau: Filter time constant (s).
        gain_margin: Achieved gain margin (1).
        phase_margin_deg: Achieved phase margin (deg).
        crossover: Gain crossover frequency (rad/s).
        speed_max: Largest stroke speed, extending and retracting (m/s; rad/s of a motor shaft).
        accel_max: Largest stroke acceleration at the supply pressure (m/s^2; rad/s^2).
    """

    actuator: str
    omega_h_min: float
    q_at_min: tuple[float, ...]
    mass: float
    zeta_h: float
    gain: float
    tau: float
    gain_margin: float
    phase_margin_deg: float
    crossover: float
    speed_max: tuple[float, float]
    accel_max: float


@dataclass(frozen=True)
class GainDesign:
    """The designed gains of a boom.

    Attributes:
        boom: The boom's name.
        channels: One design per actuator (actuator order).
        rules: The settings used.
    """

    boom: str
    channels: tuple[ChannelDesign, ...]
    rules: DesignRules

    @property
    def omega_h_min(self) -> float:
        """The boom's lowest hydraulic natural frequency (rad/s)."""
        return min(c.omega_h_min for c in self.channels)

    @property
    def gains(self) -> FilteredPGains:
        """The gains for the actuator controller."""
        return FilteredPGains(tuple(c.gain for c in self.channels), tuple(c.tau for c in self.channels))


def _loop(s: np.ndarray, gain: float, tau: float, w_h: float, z_h: float, w_v: float, z_v: float, delay: float) -> np.ndarray:
    """Open-loop frequency response of one channel at complex frequencies ``s``."""
    out: np.ndarray = (
        gain
        * np.exp(-s * delay)
        / (s * (tau * s + 1.0))
        * w_h**2 / (s**2 + 2.0 * z_h * w_h * s + w_h**2)
        * w_v**2 / (s**2 + 2.0 * z_v * w_v * s + w_v**2)
    )
    return out


def margins(gain: float, tau: float, w_h: float, z_h: float, w_v: float, z_v: float, delay: float) -> tuple[float, float, float]:
    """Gain margin (1), phase margin (deg) and gain crossover (rad/s) of one channel's loop.

    The crossings are bracketed on a logarithmic grid and then bisected.
    """
    args = (gain, tau, w_h, z_h, w_v, z_v, delay)
    w = np.logspace(-3, 3.5, 20000)
    L = _loop(1j * w, *args)
    phase = np.unwrap(np.angle(L))

    def phase_at(x: float, i: int) -> float:
        # the grid's unwrapped phase at w[i] fixes the branch; the step to x is small
        p = float(np.angle(_loop(np.array([1j * x]), *args)[0]))
        return p + 2.0 * math.pi * round((float(phase[i]) - p) / (2.0 * math.pi))

    def bisect(f: Callable[[float], float], lo: float, hi: float) -> float:
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if (f(mid) > 0.0) == (f(lo) > 0.0):
                lo = mid
            else:
                hi = mid
        return math.sqrt(lo * hi)

    i180 = np.flatnonzero(phase <= -math.pi)
    gm = math.inf
    if i180.size and i180[0] > 0:
        i = int(i180[0])
        w180 = bisect(lambda x: phase_at(x, i) + math.pi, float(w[i - 1]), float(w[i]))
        gm = 1.0 / float(abs(_loop(np.array([1j * w180]), *args)[0]))
    mag = np.abs(L)
    ic = np.flatnonzero(mag <= 1.0)
    if not ic.size or ic[0] == 0:
        return gm, math.nan, float(w[0] if not ic.size else w[-1])
    i = int(ic[0])
    wc = bisect(lambda x: float(abs(_loop(np.array([1j * x]), *args)[0])) - 1.0, float(w[i - 1]), float(w[i]))
    pm = math.degrees(phase_at(wc, i) + math.pi)
    return gm, pm, wc


def _hydraulic(boom: Boom, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hydraulic stiffness (N/m, N m/rad) and reflected inertia per actuator at ``q``."""
    h = boom.hydraulics
    s = boom.state(q)
    kh = hydraulic_stiffness(boom, s.strokes, h)
    return kh, reflected_inertia(s.J_c, s.mass_matrix, kh, [a.index for a in boom.actuators])


def design_gains(boom: Boom, rules: DesignRules | None = None) -> GainDesign:
    """Design the position-loop gains of ``boom`` from its URDF.

    Raises:
        ModelError: The URDF lacks the hydraulic elements.
    """
    r = DesignRules() if rules is None else rules
    h = boom.hydraulics
    qs = boom.q_lower + halton(r.samples, boom.nq) * (boom.q_upper - boom.q_lower)
    n = len(boom.actuators)
    w_min = np.full(n, np.inf)
    at = np.zeros((n, boom.nq))
    k_at = np.zeros(n)
    m_at = np.zeros(n)
    m_max = np.zeros(n)
    for q in qs:
        kh, m = _hydraulic(boom, q)
        w = np.sqrt(kh / m)
        low = w < w_min
        w_min[low], k_at[low], m_at[low] = w[low], kh[low], m[low]
        at[low] = q
        m_max = np.maximum(m_max, m)
    tau = r.filter_factor / float(w_min.min())
    delay = 1.5 * r.dt
    channels = []
    for k, act in enumerate(boom.actuators):
        ah = h.actuators[k]
        z_h = max(r.damping_floor, ah.friction.viscous / (2.0 * math.sqrt(k_at[k] * m_at[k])))
        w_v, z_v = ah.valve.bandwidth, ah.valve.damping
        args = (tau, float(w_min[k]), z_h, w_v, z_v, delay)
        gm1, _, _ = margins(1.0, *args)
        gain = gm1 / r.gain_margin  # the margin scales as 1 / K
        while margins(gain, *args)[1] < r.phase_margin_deg:
            gain *= 0.95
        gm, pm, wc = margins(gain, *args)
        # speeds: the valve at the supply's drop, at most the pump's flow, over the areas
        kv = ah.valve.nominal_flow / math.sqrt(ah.valve.nominal_pressure_drop)
        q_max = min(kv * math.sqrt(h.supply_pressure - h.tank_pressure), h.pump_flow)
        a1, a2 = float(boom.area_1[k]), float(boom.area_2[k])
        f_max = (h.supply_pressure - h.tank_pressure) * max(a1, a2)
        channels.append(
            ChannelDesign(
                actuator=act.name,
                omega_h_min=float(w_min[k]),
                q_at_min=tuple(float(x) for x in at[k]),
                mass=float(m_at[k]),
                zeta_h=z_h,
                gain=round(gain, 3),
                tau=round(tau, 4),
                gain_margin=gm,
                phase_margin_deg=pm,
                crossover=wc,
                speed_max=(q_max / a1, q_max / a2),
                accel_max=f_max / float(m_max[k]),
            )
        )
    return GainDesign(boom.name, tuple(channels), r)
