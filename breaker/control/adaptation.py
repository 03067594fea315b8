"""Online adaptation of the valve deadband compensation from how the strokes answer the spools.

The compensation (:mod:`breaker.control.deadband`) adds the URDF's overlap to every spool
command; a real valve's overlap differs (wear, temperature, another spool), and a wider one leaves
a static error, a narrower one makes the loop hunt across the deadband. During free motion the
valve's own answer tells the overlap: over a window in which the spool kept one side open, the
stroke moved ``dc`` in ``T``, so the valve passed ``Q = A dc / T``; the model's orifice law at the
measured meter-in drop turns that flow into the opening ``x`` beyond the overlap it needs, and a
spool ``u`` that gives the opening ``x`` means an overlap

    ``o = (|u| - x) / (1 - x)``             (from ``|u| = o + (1 - o) x``).

The flow gain enters through ``x``; near the deadband (small ``x``) a flow-gain error moves the
sample little (``do = -(1 - o) dx`` with ``dx = x dg / g``), so only windows with a small opening
count. A window without motion says only that the overlap is at least ``|u|``: it raises an
estimate below ``|u|`` and is ignored otherwise. The estimate follows the samples slowly (a
first-order update with time constant ``time_constant_s`` of accepted windows), bounded to
``bound`` either side of the URDF's overlap, and every move of more than ``log_step`` is logged.
The compensation takes the estimate only once it differs from the URDF's overlap by more than
``significance`` (the estimate's own scatter on a valve that matches its URDF): a valve as its
URDF says is compensated exactly as without the adaptation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.control.deadband import DeadbandCompensation
from breaker.errors import InvalidParameter


@dataclass(frozen=True)
class AdaptationSettings:
    """How the overlap estimate learns.

    Attributes:
        window_s: Length of one observation window (s).
        hold_s: The spool must have kept its side this long before a window starts (s): the
            valve and the oil column answer a spool reversal with a transient.
        time_constant_s: Time constant of the estimate's update, in accepted windows' time (s).
        bound: Largest deviation of the estimate from the URDF's overlap (fraction of travel).
        max_opening: Windows whose measured opening beyond the overlap is larger than this are
            not used (the flow gain would dominate the sample) (1).
        still_fraction: A stroke speed below this fraction of the full-opening speed is no
            motion (encoder quantisation, friction creep) (1).
        min_dp_pa: Windows with a meter-in pressure drop below this are not used (Pa).
        log_step: A change of the estimate larger than this since the last logged value is
            logged (fraction of travel).
        significance: The compensation uses the estimate once it is further than this from the
            URDF's overlap, the URDF's value before (fraction of travel).

    Raises:
        InvalidParameter: A setting out of range (its name is the field).
    """

    window_s: float = 0.1
    hold_s: float = 0.1
    time_constant_s: float = 3.0
    bound: float = 0.08
    max_opening: float = 0.25
    still_fraction: float = 0.005
    min_dp_pa: float = 1.0e6
    log_step: float = 0.01
    significance: float = 0.01

    def __post_init__(self) -> None:
        for name in ("window_s", "time_constant_s", "min_dp_pa", "log_step"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if not (isinstance(self.hold_s, int | float) and math.isfinite(self.hold_s) and self.hold_s >= 0.0):
            raise InvalidParameter("hold_s", self.hold_s, "finite and non-negative (s)")
        if not (isinstance(self.significance, int | float) and 0.0 <= self.significance < self.bound):
            raise InvalidParameter("significance", self.significance, f"in [0, bound = {self.bound:g})")
        for name in ("bound", "max_opening", "still_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < v < 1.0):
                raise InvalidParameter(name, v, "in (0, 1)")


class OverlapAdaptation:
    """Per actuator and direction, the effective overlap of the valve, estimated online and written
    into the deadband compensation it adapts.

    Args:
        valves: The compensation to adapt (its URDF overlaps are the prior and the centre of the
            bound).
        dt: Sample period (s).
        settings: How the estimate learns.

    Attributes:
        overlap_pos: Current estimate of each valve's overlap on the positive side.
        overlap_neg: Same on the negative side.
        samples: Accepted windows per actuator and side, shape (n, 2) (positive, negative).
        events: Logged changes: (time s, actuator index, side +1/-1, old, new).
    """

    def __init__(self, valves: DeadbandCompensation, dt: float, settings: AdaptationSettings | None = None):
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
            raise InvalidParameter("dt", dt, "finite and positive (s)")
        self.valves = valves
        self.dt = float(dt)
        self.settings = settings or AdaptationSettings()
        s = self.settings
        n = len(valves.valves)
        self.prior_pos = np.array([v.overlap_pos for v in valves.valves])
        self.prior_neg = np.array([v.overlap_neg for v in valves.valves])
        self.overlap_pos = self.prior_pos.copy()
        self.overlap_neg = self.prior_neg.copy()
        self._logged_pos = self.prior_pos.copy()
        self._logged_neg = self.prior_neg.copy()
        self._window = max(1, round(s.window_s / self.dt))
        self._hold = round(s.hold_s / self.dt)
        self._vmax = np.minimum(*valves.max_velocity())
        self.samples = np.zeros((n, 2), dtype=int)
        self.events: list[tuple[float, int, int, float, float]] = []
        self._side = np.zeros(n)  # the side the spool keeps open (+1, -1) or 0
        self._since = np.zeros(n, dtype=int)  # cycles on that side
        self._c0 = np.zeros(n)
        self._u_sum = np.zeros(n)
        self._dp_sum = np.zeros(n)
        self._count = np.zeros(n, dtype=int)

    def compensated(self, k: int) -> tuple[float, float]:
        """The overlaps actuator ``k``'s compensation uses (positive, negative side): each
        estimate once significant, else the URDF's."""
        sig = self.settings.significance
        out = []
        for est, prior in ((self.overlap_pos[k], self.prior_pos[k]), (self.overlap_neg[k], self.prior_neg[k])):
            out.append(float(est) if abs(est - prior) > sig else float(prior))
        return out[0], out[1]

    def reset_windows(self) -> None:
        """Forget the open windows (the estimates stay): call when the adaptation pauses."""
        self._side[:] = 0.0
        self._since[:] = 0
        self._count[:] = 0

    def update(self, t: float, strokes: np.ndarray, spool: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> None:
        """One cycle of free motion: measured strokes (m, rad), the spool commanded at the previous
        cycle (the one the strokes answered), and the measured chamber pressures (Pa)."""
        v = self.valves
        # plain floats: this runs every control cycle, and numpy scalar indexing costs more
        c = np.asarray(strokes, float).tolist()
        u = np.asarray(spool, float).tolist()
        p1, p2 = np.asarray(p1, float).tolist(), np.asarray(p2, float).tolist()
        for k in range(len(u)):
            side = 1.0 if u[k] > 0.0 else (-1.0 if u[k] < 0.0 else 0.0)
            if side != self._side[k]:
                self._side[k], self._since[k], self._count[k] = side, 0, 0
            self._since[k] += 1
            if side == 0.0 or self._since[k] <= self._hold:
                continue
            if self._count[k] == 0:
                self._c0[k], self._u_sum[k], self._dp_sum[k] = c[k], 0.0, 0.0
            else:
                self._u_sum[k] += abs(float(u[k]))
                p_in = float(p1[k] if side > 0.0 else p2[k])
                self._dp_sum[k] += v.supply_pa - p_in
            self._count[k] += 1
            if self._count[k] > self._window:
                n = self._window
                self._sample(t, k, side, (c[k] - self._c0[k]) / (n * self.dt), self._u_sum[k] / n, self._dp_sum[k] / n)
                self._c0[k], self._u_sum[k], self._dp_sum[k], self._count[k] = c[k], 0.0, 0.0, 1

    def _sample(self, t: float, k: int, side: float, speed: float, u_abs: float, dp: float) -> None:
        """One window of actuator ``k`` with side ``side`` open: its mean stroke speed, mean
        spool magnitude and mean meter-in drop."""
        s, spec = self.settings, self.valves.valves[k]
        if dp < s.min_dp_pa:
            return
        pos = side > 0.0
        area = spec.area_in_pos if pos else spec.area_in_neg
        gain = spec.flow_gain_pos if pos else spec.flow_gain_neg
        flow = side * speed * area  # positive along the open side
        still = abs(speed) < s.still_fraction * float(self._vmax[k])
        x = 0.0 if still or flow <= 0.0 else flow / (gain * spec.nominal_flow_m3_s * math.sqrt(dp / spec.nominal_dp_pa))
        if x > s.max_opening:
            return
        est = self.overlap_pos if pos else self.overlap_neg
        if x == 0.0 and u_abs <= est[k]:
            return  # inside the estimated deadband and no flow: no news
        sample = (u_abs - x) / (1.0 - x)
        prior = (self.prior_pos if pos else self.prior_neg)[k]
        step = min(s.window_s / s.time_constant_s, 1.0)
        lo, hi = max(prior - s.bound, 0.0), min(prior + s.bound, 0.95)
        est[k] = min(max(est[k] + step * (sample - est[k]), lo), hi)
        self.samples[k, 0 if pos else 1] += 1
        self.valves.set_overlap(k, *self.compensated(k))
        logged = self._logged_pos if pos else self._logged_neg
        if abs(est[k] - logged[k]) > s.log_step:
            self.events.append((float(t), k, 1 if pos else -1, float(logged[k]), float(est[k])))
            logged[k] = est[k]
