"""Active damping of the oil-column mode: dynamic pressure feedback, designed per boom.

Per actuator the oil columns and the inertia they carry form the resonance
``omega_h = sqrt(k_h / m)`` (:mod:`breaker.control.gain_design`); only seal friction damps it,
so a rock that gives way releases the compression ``F / k_h`` the feed force stored and the tool
swings through about twice that. Feeding the high-passed actuator force back into the velocity
demand, ``v += -g s / (s + w_c) F``, bleeds the columns like a leak across the piston: with an
ideal valve the channel's characteristic polynomial is ``m s^2 + g k_h m s + k_h`` (``w_c -> 0``),
so ``g = 2 zeta / sqrt(k_h m)`` gives the damping ratio ``zeta`` (:func:`ideal_gain`).

A mobile valve's spool (second order, bandwidth ``w_v`` near ``omega_h``) and the loop delay lag
that feedback by 90 deg or more at ``omega_h``: as it stands it would pump energy into the mode.
The feedback therefore carries a lead ``((1 + s / w_a) / (1 + s / w_b))^n`` centred on
``omega_h`` (``w_a = omega_h / sqrt(r)``, ``w_b = omega_h sqrt(r)``), and its gain is the one
that maximises the least damping ratio of the linearised channel (:class:`Channel`: mass, oil
spring, viscous friction, spool, Pade delay, the filtered-P position loop), among gains whose
double is still stable (a gain margin of 2). Everything scales with ``omega_h``, so the design is
a table of the dimensionless gain ``zeta_i = g sqrt(k_h m) / 2`` over the channel's frequencies
in the joint box; at run time the filter is scheduled on the current ``k_h`` and ``m``
(:class:`PressureFeedback`). A channel where no gain adds damping gets none.

Measured (``SequenceConfig.pressure_feedback``, off by default): on the shipped booms the linear
design reaches a least damping ratio of 0.1-0.28 (0.00-0.01 without), but the break's first
trough, 85-130 ms after the release (:func:`~breaker.control.stability.break_release`), is over
before a 40 rad/s spool delivers flow: ``breaker demo`` lunges 2.44/2.50/2.26/3.01/2.52 cm with it
against 2.44/2.47/1.99/3.01/2.52 cm without (the release is seen 30-45 ms after the break). Even
an oracle opening every valve fully upward at the true break instant only took cell 31 from 3.0 to
2.55 cm. Run in every phase it turns the pressure noise into spool chatter across the overlap
(static error 0.3-1 mm -> 9-13 mm), so it is muted except from the release of the established feed
through the stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.control.stability import hydraulic_stiffness
from breaker.errors import InvalidParameter
from breaker.kinematics.closed_form import halton
from breaker.model import Boom, BoomState

P = np.polynomial.polynomial  # coefficients lowest power first


@dataclass(frozen=True)
class FeedbackRules:
    """The method's settings.

    Attributes:
        lead_ratio: ``r`` of each lead section, ``w_b / w_a`` (1; 1 for no lead).
        lead_order: Number of lead sections ``n``.
        corner_ratio: High-pass corner over ``omega_h`` (1).
        max_zeta: Largest ideal damping ratio ``zeta_i`` searched (1).
        gain_margin: The chosen gain times this must still be stable (1).
        grid: Gains tried, geometrically spaced from ``max_zeta / 1000`` to ``max_zeta``.
        frequencies: Points of the per-channel table over the joint box's frequencies.
        samples: Joint-box samples for the frequency range.
    """

    lead_ratio: float = 10.0
    lead_order: int = 2
    corner_ratio: float = 0.25
    max_zeta: float = 1.0
    gain_margin: float = 2.0
    grid: int = 41
    frequencies: int = 9
    samples: int = 64

    def __post_init__(self) -> None:
        for name in ("lead_ratio", "corner_ratio", "max_zeta", "gain_margin"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if self.lead_ratio < 1.0:
            raise InvalidParameter("lead_ratio", self.lead_ratio, ">= 1 (a lead)")
        if self.gain_margin < 1.0:
            raise InvalidParameter("gain_margin", self.gain_margin, ">= 1")
        for name in ("lead_order", "grid", "frequencies", "samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "lead_order" else 2):
                raise InvalidParameter(name, v, "an integer >= 2 (lead_order >= 0)")


def ideal_gain(zeta: float, stiffness: float, mass: float) -> float:
    """``g`` (m/(s N)) giving damping ratio ``zeta`` on an ideal valve: ``2 zeta / sqrt(k_h m)``."""
    return 2.0 * zeta / math.sqrt(stiffness * mass)


@dataclass(frozen=True)
class Channel:
    """One actuator's linearised loop around its oil-column mode.

    Attributes:
        stiffness: Oil-column stiffness k_h (N/m; N m/rad).
        mass: Reflected inertia m (kg; kg m^2).
        viscous: Viscous friction b (N s/m).
        gain: Position-loop K (1/s); 0 for none.
        tau: Its filter time constant (s).
        valve_bandwidth: Spool natural frequency w_v (rad/s); inf for an ideal valve.
        valve_damping: Spool damping ratio (1).
        delay: Loop delay T (s), as a (2, 2) Pade approximant.
    """

    stiffness: float
    mass: float
    viscous: float = 0.0
    gain: float = 0.0
    tau: float = 0.1
    valve_bandwidth: float = math.inf
    valve_damping: float = 0.7
    delay: float = 0.0

    @property
    def omega_h(self) -> float:
        """sqrt(k_h / m) (rad/s)."""
        return math.sqrt(self.stiffness / self.mass)

    def characteristic(self, g: float, rules: FeedbackRules) -> np.ndarray:
        """Closed-loop characteristic polynomial (lowest power first) with feedback gain ``g``.

        ``1 + H_v D (g HP L P_F + C_p P_x) = 0`` with the plant ``P_F = k (m s + b) / (m s^2 +
        b s + k)`` (force per valve velocity), ``P_x = k / (s (m s^2 + b s + k))``.
        """
        k, m, b = self.stiffness, self.mass, self.viscous
        wh = self.omega_h
        wc = rules.corner_ratio * wh
        r = math.sqrt(rules.lead_ratio)
        ln, ld = np.array([1.0]), np.array([1.0])
        for _ in range(rules.lead_order):
            ln = P.polymul(ln, [1.0, r / wh])
            ld = P.polymul(ld, [1.0, 1.0 / (r * wh)])
        if math.isinf(self.valve_bandwidth):
            vn, vd = np.array([1.0]), np.array([1.0])
        else:
            wv = self.valve_bandwidth
            vn, vd = np.array([wv * wv]), np.array([wv * wv, 2.0 * self.valve_damping * wv, 1.0])
        t = self.delay
        dn, dd = np.array([1.0, -t / 2.0, t * t / 12.0]), np.array([1.0, t / 2.0, t * t / 12.0])
        plant = np.array([k, b, m])
        loop = P.polymul(np.array([1.0, self.tau]), P.polymul([0.0, 1.0], plant))
        common = P.polymul(P.polymul(vd, dd), P.polymul(P.polymul([wc, 1.0], loop), ld))
        fb = g * k * P.polymul(ln, P.polymul([0.0, 0.0, 1.0], P.polymul([b, m], [1.0, self.tau])))
        pos = self.gain * k * P.polymul(ld, [wc, 1.0])
        return np.asarray(P.polyadd(common, P.polymul(P.polymul(vn, dn), P.polyadd(fb, pos))))

    def poles(self, g: float, rules: FeedbackRules) -> np.ndarray:
        """Closed-loop poles (1/s)."""
        return np.asarray(P.polyroots(np.trim_zeros(self.characteristic(g, rules), "b")))

    def least_damping(self, g: float, rules: FeedbackRules) -> float:
        """Smallest damping ratio among the poles near the mode (|p| < 3 omega_h); -inf if unstable."""
        p = self.poles(g, rules)
        if np.max(p.real) >= 0.0:
            return -math.inf
        near = p[(np.abs(p) < 3.0 * self.omega_h) & (np.abs(p.imag) > 1e-9)]
        return float(np.min(-near.real / np.abs(near))) if near.size else 1.0

    def design(self, rules: FeedbackRules) -> tuple[float, float, float]:
        """The dimensionless gain ``zeta_i`` maximising the least damping ratio with the margin.

        Returns:
            ``(zeta_i, damping with it, damping without feedback)``.
        """
        sqkm = math.sqrt(self.stiffness * self.mass)
        base = self.least_damping(0.0, rules)
        best = (0.0, base)
        for z in np.geomspace(1e-3 * rules.max_zeta, rules.max_zeta, rules.grid):
            g = 2.0 * z / sqkm
            d = self.least_damping(g, rules)
            if d > best[1] and self.least_damping(rules.gain_margin * g, rules) > -math.inf:
                best = (float(z), d)
        return best[0], best[1], base


@dataclass(frozen=True)
class ChannelTable:
    """One actuator's design: ``zeta_i`` against ``omega_h`` over the joint box.

    Attributes:
        omega: Frequencies (rad/s), increasing.
        zeta_i: Dimensionless gain at each (1).
        damping: Least damping ratio of the linear channel with it (1).
        damping_without: The same without feedback (1).
    """

    omega: tuple[float, ...]
    zeta_i: tuple[float, ...]
    damping: tuple[float, ...]
    damping_without: tuple[float, ...]

    def at(self, omega: float) -> float:
        """``zeta_i`` interpolated at ``omega`` (rad/s), held outside the table."""
        return float(np.interp(omega, self.omega, self.zeta_i))


@dataclass(frozen=True)
class FeedbackDesign:
    """The pressure-feedback design of a boom.

    Attributes:
        boom: Its name.
        channels: One table per actuator.
        rules: The settings used.
        dt: Control period (s).
    """

    boom: str
    channels: tuple[ChannelTable, ...]
    rules: FeedbackRules
    dt: float

    @property
    def active(self) -> bool:
        """Whether any channel gets a gain."""
        return any(max(c.zeta_i) > 0.0 for c in self.channels)


def modal_data(boom: Boom, state: BoomState) -> tuple[np.ndarray, np.ndarray]:
    """Oil-column stiffness (N/m, N m/rad) and reflected inertia (kg, kg m^2) per actuator."""
    jci = np.linalg.inv(state.J_c)
    m = np.diag(jci.T @ state.mass_matrix @ jci).copy()
    return hydraulic_stiffness(boom, state.strokes, boom.hydraulics), m


def design_feedback(boom: Boom, gains: tuple[float, ...], tau: float, dt: float, rules: FeedbackRules | None = None) -> FeedbackDesign:
    """Design the pressure feedback of every actuator of ``boom`` from its URDF.

    Args:
        boom: The boom.
        gains: Position-loop K per actuator (1/s).
        tau: Position-loop filter time constant (s).
        dt: Control period (s); the delay is 1.5 periods.
        rules: The method's settings.
    """
    r = FeedbackRules() if rules is None else rules
    h = boom.hydraulics
    qs = boom.q_lower + halton(r.samples, boom.nq) * (boom.q_upper - boom.q_lower)
    n = len(boom.actuators)
    w_lo, w_hi = np.full(n, np.inf), np.zeros(n)
    m_of = np.zeros(n)
    for q in qs:
        k, m = modal_data(boom, boom.state(q))
        w = np.sqrt(k / m)
        w_lo, w_hi = np.minimum(w_lo, w), np.maximum(w_hi, w)
        m_of = np.maximum(m_of, m)
    tables = []
    for i in range(n):
        ah = h.actuators[i]
        rows = []
        mass = float(m_of[i])
        for w in np.geomspace(w_lo[i], w_hi[i], r.frequencies):
            ch = Channel(
                stiffness=mass * w * w, mass=mass, viscous=ah.friction.viscous, gain=float(gains[i]), tau=tau,
                valve_bandwidth=ah.valve.bandwidth, valve_damping=ah.valve.damping, delay=1.5 * dt,
            )
            rows.append((float(w), *ch.design(r)))
        cols = list(zip(*rows, strict=True))
        tables.append(ChannelTable(tuple(cols[0]), tuple(cols[1]), tuple(cols[2]), tuple(cols[3])))
    return FeedbackDesign(boom.name, tuple(tables), r, dt)


class _Section:
    """First-order section ``(s + a) / (s + b)`` by the bilinear transform, coefficients per call."""

    __slots__ = ("x", "y")

    def __init__(self) -> None:
        self.x = 0.0
        self.y = 0.0

    def step(self, x: float, a: float, b: float, k: float) -> float:
        y = ((k + a) * x + (a - k) * self.x - (b - k) * self.y) / (k + b)
        self.x, self.y = x, y
        return y


class PressureFeedback:
    """The scheduled feedback: actuator forces from the pressures in, velocity corrections out.

    Args:
        boom: The boom (areas, hydraulic stiffness, inertia).
        design: Its :class:`FeedbackDesign`.
    """

    def __init__(self, boom: Boom, design: FeedbackDesign):
        if len(design.channels) != len(boom.actuators):
            raise InvalidParameter("design", len(design.channels), f"one channel per actuator ({len(boom.actuators)})")
        self.boom = boom
        self.design = design
        self._k = 2.0 / design.dt
        n = len(boom.actuators)
        self._sections = [[_Section() for _ in range(1 + design.rules.lead_order)] for _ in range(n)]
        self.output = np.zeros(n)
        self._fresh = True
        self.muted = False

    def reset(self) -> None:
        """Zero the filter states (the next force is the new baseline of the high-pass)."""
        for secs in self._sections:
            for s in secs:
                s.x = s.y = 0.0
        self.output[:] = 0.0
        self._fresh = True

    def step(self, state: BoomState, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """Velocity corrections (m/s, rad/s) for this cycle's pressures (Pa) at ``state``."""
        boom, rules = self.boom, self.design.rules
        force = np.asarray(p1, float) * boom.area_1 - np.asarray(p2, float) * boom.area_2
        kh, m = modal_data(boom, state)
        sr = math.sqrt(rules.lead_ratio)
        k = self._k
        out = self.output
        for i, secs in enumerate(self._sections):
            f = float(force[i])
            if self._fresh:  # start the high-pass at rest on the present force
                secs[0].x = f
                for s in secs[1:]:
                    s.x = s.y = 0.0
            wh = math.sqrt(kh[i] / m[i])
            zi = self.design.channels[i].at(wh)
            y = secs[0].step(f, 0.0, rules.corner_ratio * wh, k)
            for s in secs[1:]:
                y = rules.lead_ratio * s.step(y, wh / sr, wh * sr, k)
            out[i] = -ideal_gain(zi, float(kh[i]), float(m[i])) * y if zi > 0.0 else 0.0
        self._fresh = False
        if self.muted:
            out[:] = 0.0
        return out


_DESIGNS: dict[tuple[object, ...], FeedbackDesign] = {}


def feedback_for(boom: Boom, gains: tuple[float, ...], tau: float, dt: float, rules: FeedbackRules | None = None) -> PressureFeedback | None:
    """The boom's :class:`PressureFeedback` (its design kept per URDF text and loop settings), or
    None when the design gives no channel a gain."""
    r = FeedbackRules() if rules is None else rules
    key = (boom.description.xml, tuple(gains), float(tau), float(dt), r)
    design = _DESIGNS.get(key)
    if design is None:
        design = _DESIGNS[key] = design_feedback(boom, gains, tau, dt, r)
    return PressureFeedback(boom, design) if design.active else None

