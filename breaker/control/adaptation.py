"""Online adaptation of the valve deadband compensation from how the strokes answer the spools.

The compensation (:mod:`breaker.control.deadband`) adds the URDF's overlap to every spool
command and divides the flow by the URDF's flow gain of the side that opens; a real valve differs
(wear, temperature, another spool or metering notch), and a wider overlap or a smaller flow gain
leaves the stroke behind a moving reference, a narrower or a larger one makes it run ahead.
During free motion the valve's own answer tells both: over a window in which the spool kept one
side open, the stroke moved ``dc`` in ``T``, so the valve passed ``Q = A dc / T``; the model's
orifice law at the measured meter-in drop turns that flow into the normalised flow
``y = Q / (Q_n sqrt(dp / dp_n)) = g x``, the opening ``x`` beyond the overlap times the side's
flow gain ``g``. The valve's line ``y = g (|u| - o) / (1 - o)`` then gives, per window,

    ``o = (|u| - x) / (1 - x)`` with ``x = y / g``          (the overlap, at the gain estimate)
    ``g = y / x_c`` with ``x_c = (|u| - o) / (1 - o)``     (the gain, at the overlap estimate)

An overlap sample moves little with a gain error where the opening is small
(``do = -(1 - o) dx`` with ``dx = x dg / g``) and a gain sample little with an overlap error where
it is large (``dg / g = -(1 - x_c) do / ((1 - o) x_c)``), so windows whose flow shows an opening below
``gain_min_opening`` (at the gain estimate) feed the overlap and the wider ones the gain (when the
spool opens at least half that beyond the overlap estimate; else the overlap): on an exact valve model the pair converges to the truth (the
product of the two sensitivities is below one when the openings differ). A window without motion
says only that the overlap is at least ``|u|``: it raises an estimate below ``|u|`` (at least with the
weight ``still_step``, off by default) and is ignored otherwise. Each estimate follows its samples slowly (a first-order update with time constant
``time_constant_s`` of accepted windows; the first windows weigh as much as ``prior_windows`` of
the URDF's value, so a plant far from its URDF is learnt within its first move), bounded to
``bound`` either side of the URDF's overlap and within ``gain_ratio_bound`` of its flow gain, and
every move of more than ``log_step`` (overlap) or ``gain_log_step`` (relative gain) is logged. The
compensation takes an estimate only once it differs from the URDF's by more than ``significance``
(overlap) or ``gain_significance`` (relative gain), the estimates' own scatter on a valve that
matches its URDF: a valve as its URDF says is compensated exactly as without the adaptation.

In contact the strokes answer the rock, not only the valves: a tool held by a rock with its spool
open reads as a wide overlap. The caller says when contact begins (:meth:`OverlapAdaptation.set_contact`,
the first rise of the force, before the detector declares it): with ``contact_freeze`` the windows
accepted within ``contact_lookback_s`` before are undone (the force rises after the tool already
met the rock) and learning stops until free motion resumes; the compensation takes the URDF's flow gains
(``contact_urdf_gains``) and, with ``contact_urdf_overlaps``, its overlaps for the contact: the
force loop was tuned on them, and gains learnt in free motion (meter-out governed, overrunning
loads) do not describe a valve pressing against a rock.
"""

from __future__ import annotations

import math
from collections import deque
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
        prior_windows: The URDF's value weighs as much as this many windows at the start: the
            update's step is ``max(window_s / time_constant_s, 1 / (prior_windows + n))`` after
            ``n`` accepted windows (1).
        gain_min_opening: Windows whose flow shows an opening of at least this (at the gain
            estimate) feed the flow-gain estimate, the others the overlap (1); ``1`` for no
            flow-gain adaptation. The small openings must stay below it at the plant's gain: a
            plant gain 1.5x the model's with openings of 0.06 puts every window on the gain,
            the overlap is never learnt and the gain settles wrong (0.84). Off by default (with ``prior_windows`` 30 the defaults give
            the overlap-only adaptation of before, demo unchanged): 0.08 with ``prior_windows``
            5 halves the thesis plant's error but the gains learnt in free motion (meter-out
            governed, overrunning loads) then shape the hammer phase's force loop too: ql_twin's
            nominal demo feed-force error 0.097 -> 0.126 (target 11), 0.081 -> 0.117 (15).
        gain_ratio_bound: The flow-gain estimate stays within this factor of the URDF's (> 1).
        gain_significance: The compensation uses the flow-gain estimate once its ratio to the
            URDF's differs from 1 by more than this (1).
        gain_log_step: A relative change of the flow-gain estimate larger than this since the
            last logged value is logged (1).
        still_step: The least weight of a window without motion at a spool beyond the overlap
            estimate (it proves the overlap at least that spool, so it may weigh more than the
            first-order step: the stroke waits for the estimate while the position error grows);
            0 for the first-order step alone. Off by default: 0.5 learnt a wider wrist deadband
            within the first move (mc_compact campaign run 27: max error 8.0 -> 3.3 cm, tilt 2.9 ->
            1.0 deg) but the contact's and the slew gear's stand-stills read as overlap too, and
            it turned 5 of 20 mc_compact breaks into false slips (1) while the learning ran on
            into the contact. Paused from the first force rise (``contact_lookback_s``), weighed
            only while the stroke's reference moves, the URDF's gains in contact: still 2 of 20
            runs incomplete on mc_compact and on x88_540r (one ``no_contact``, one ``slipped``:
            an overlap learnt at the settle's stand-still makes the approach hunt, the force
            estimate peaks, an air contact) and the feed-force error's p95 0.40 -> 0.59
            (mc_compact), so it stays off (1).
        contact_freeze: From the start of contact (:meth:`OverlapAdaptation.set_contact`) learn
            nothing, and undo the windows of the last ``contact_lookback_s``. Off by default: with
            the overlap-only defaults it left the nominal demo unchanged but on the campaign
            (seed 0, first 10 runs) mc_compact lost 2 breaks to ``no_feed`` and the feed-force
            error's p95 went 0.43 -> 0.73 (x88_540r 0.40 -> 0.63): the overlap the old
            learning took from the contact's onset (spool at the deadband's edge against the
            rock) is what the force loop needs.
        contact_lookback_s: When contact begins, the windows accepted within this time before
            are undone (s).
        contact_urdf_gains: In contact the compensation uses the URDF's flow gains (the learnt
            ones again after it).
        contact_urdf_overlaps: In contact the compensation uses the URDF's overlaps too. Off:
            the overlap matters to the force loop (the issue's 0.01 wider valve: 38 % feed-force
            error); on, with the learning on, 8 of 20 mc_compact runs ended incomplete (5 slips).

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
    prior_windows: float = 30.0
    gain_min_opening: float = 1.0
    gain_ratio_bound: float = 2.5
    gain_significance: float = 0.05
    gain_log_step: float = 0.05
    still_step: float = 0.0
    contact_freeze: bool = False
    contact_lookback_s: float = 0.2
    contact_urdf_gains: bool = True
    contact_urdf_overlaps: bool = False

    def __post_init__(self) -> None:
        for name in ("window_s", "time_constant_s", "min_dp_pa", "log_step"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if not (isinstance(self.hold_s, int | float) and math.isfinite(self.hold_s) and self.hold_s >= 0.0):
            raise InvalidParameter("hold_s", self.hold_s, "finite and non-negative (s)")
        if not (isinstance(self.significance, int | float) and 0.0 <= self.significance < self.bound):
            raise InvalidParameter("significance", self.significance, f"in [0, bound = {self.bound:g})")
        if not (isinstance(self.contact_lookback_s, int | float) and math.isfinite(self.contact_lookback_s)
                and self.contact_lookback_s >= 0.0):
            raise InvalidParameter("contact_lookback_s", self.contact_lookback_s, "finite and non-negative (s)")
        for name in ("contact_freeze", "contact_urdf_gains", "contact_urdf_overlaps"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidParameter(name, getattr(self, name), "a bool")
        if not (isinstance(self.still_step, int | float) and 0.0 <= self.still_step <= 1.0):
            raise InvalidParameter("still_step", self.still_step, "in [0, 1]")
        for name in ("bound", "max_opening", "still_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < v < 1.0):
                raise InvalidParameter(name, v, "in (0, 1)")
        if not (isinstance(self.prior_windows, int | float) and math.isfinite(self.prior_windows) and self.prior_windows >= 1.0):
            raise InvalidParameter("prior_windows", self.prior_windows, "finite and at least 1 (windows)")
        if not (isinstance(self.gain_min_opening, int | float) and 0.0 < self.gain_min_opening <= 1.0):
            raise InvalidParameter("gain_min_opening", self.gain_min_opening, "in (0, 1] (1: no flow-gain adaptation)")
        if not (isinstance(self.gain_ratio_bound, int | float) and math.isfinite(self.gain_ratio_bound) and self.gain_ratio_bound > 1.0):
            raise InvalidParameter("gain_ratio_bound", self.gain_ratio_bound, "finite and above 1")
        if not (isinstance(self.gain_significance, int | float) and 0.0 <= self.gain_significance < self.gain_ratio_bound - 1.0):
            raise InvalidParameter("gain_significance", self.gain_significance, f"in [0, gain_ratio_bound - 1 = {self.gain_ratio_bound - 1.0:g})")
        if not (isinstance(self.gain_log_step, int | float) and math.isfinite(self.gain_log_step) and self.gain_log_step > 0.0):
            raise InvalidParameter("gain_log_step", self.gain_log_step, "finite and positive")


class OverlapAdaptation:
    """Per actuator and direction, the effective overlap and flow gain of the valve, estimated
    online and written into the deadband compensation it adapts.

    Args:
        valves: The compensation to adapt (its URDF overlaps and flow gains are the priors and
            the centres of the bounds).
        dt: Sample period (s).
        settings: How the estimates learn.

    Attributes:
        overlap_pos: Current estimate of each valve's overlap on the positive side.
        overlap_neg: Same on the negative side.
        gain_pos: Current estimate of each valve's flow gain on the positive side (relative to
            its nominal flow, as ``ValveSpec.flow_gain_pos``).
        gain_neg: Same on the negative side.
        samples: Accepted overlap windows per actuator and side, shape (n, 2) (positive, negative).
        gain_samples: Accepted flow-gain windows, same shape.
        events: Logged changes of the overlaps: (time s, actuator index, side +1/-1, old, new).
        gain_events: Logged changes of the flow gains, the same tuples.
        in_contact: Contact began (:meth:`set_contact`): the contact's values (no learning with
            ``contact_freeze``).
        undone: Windows undone at the starts of contact, in all.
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
        self.gain_prior_pos = np.array([v.flow_gain_pos for v in valves.valves])
        self.gain_prior_neg = np.array([v.flow_gain_neg for v in valves.valves])
        self.gain_pos = self.gain_prior_pos.copy()
        self.gain_neg = self.gain_prior_neg.copy()
        self._glogged_pos = self.gain_prior_pos.copy()
        self._glogged_neg = self.gain_prior_neg.copy()
        self._window = max(1, round(s.window_s / self.dt))
        self._hold = round(s.hold_s / self.dt)
        self._vmax = np.minimum(*valves.max_velocity())
        self.samples = np.zeros((n, 2), dtype=int)
        self.gain_samples = np.zeros((n, 2), dtype=int)
        self.events: list[tuple[float, int, int, float, float]] = []
        self.gain_events: list[tuple[float, int, int, float, float]] = []
        self._side = np.zeros(n)  # the side the spool keeps open (+1, -1) or 0
        self._since = np.zeros(n, dtype=int)  # cycles on that side
        self._c0 = np.zeros(n)
        self._u_sum = np.zeros(n)
        self._r_sum = np.zeros(n)
        self._dp_sum = np.zeros(n)
        self._count = np.zeros(n, dtype=int)
        self.in_contact = False
        self.undone = 0
        # the accepted windows of the last ``contact_lookback_s``, to undo at a contact:
        # (time s, kind "o"/"g", actuator, side index, the estimate before)
        self._recent: deque[tuple[float, str, int, int, float]] = deque()

    def compensated(self, k: int) -> tuple[float, float]:
        """The overlaps actuator ``k``'s compensation uses (positive, negative side): each
        estimate once significant, else the URDF's."""
        sig = self.settings.significance
        out = []
        for est, prior in ((self.overlap_pos[k], self.prior_pos[k]), (self.overlap_neg[k], self.prior_neg[k])):
            out.append(float(est) if abs(est - prior) > sig else float(prior))
        return out[0], out[1]

    def compensated_gains(self, k: int) -> tuple[float, float]:
        """The flow gains actuator ``k``'s compensation uses (positive, negative side): each
        estimate once its ratio to the URDF's is significant, else the URDF's."""
        sig = self.settings.gain_significance
        out = []
        for est, prior in ((self.gain_pos[k], self.gain_prior_pos[k]), (self.gain_neg[k], self.gain_prior_neg[k])):
            out.append(float(est) if abs(est / prior - 1.0) > sig else float(prior))
        return out[0], out[1]

    def _step(self, n: int) -> float:
        """The update's weight for the ``n``-th accepted window (0-based) of one side."""
        s = self.settings
        return min(max(s.window_s / s.time_constant_s, 1.0 / (s.prior_windows + n + 1.0)), 1.0)

    def reset_windows(self) -> None:
        """Forget the open windows (the estimates stay): call when the adaptation pauses."""
        self._side[:] = 0.0
        self._since[:] = 0
        self._count[:] = 0

    def set_contact(self, t: float, contact: bool) -> None:
        """Contact begins (``contact`` True) or ends at ``t`` (s).

        At its start, with ``contact_freeze``, the windows accepted within ``contact_lookback_s``
        before ``t`` are undone (latest first), the open ones forgotten, and :meth:`update`
        learns nothing until its end; the compensation takes the contact's values (the URDF's
        flow gains with ``contact_urdf_gains``, overlaps with ``contact_urdf_overlaps``), at its
        end the estimates again (each once significant).
        """
        if contact == self.in_contact:
            return
        self.in_contact = contact
        s = self.settings
        if contact and s.contact_freeze:
            self.reset_windows()
            while self._recent and self._recent[-1][0] > t - s.contact_lookback_s:
                _, kind, k, j, old = self._recent.pop()
                if kind == "o":
                    (self.overlap_pos if j == 0 else self.overlap_neg)[k] = old
                    self.samples[k, j] -= 1
                else:
                    (self.gain_pos if j == 0 else self.gain_neg)[k] = old
                    self.gain_samples[k, j] -= 1
                self.undone += 1
            self._recent.clear()
        for k in range(len(self.valves.valves)):
            urdf_o = contact and s.contact_urdf_overlaps
            urdf_g = contact and s.contact_urdf_gains
            o = (float(self.prior_pos[k]), float(self.prior_neg[k])) if urdf_o else self.compensated(k)
            g = (float(self.gain_prior_pos[k]), float(self.gain_prior_neg[k])) if urdf_g else self.compensated_gains(k)
            self.valves.set_overlap(k, *o)
            self.valves.set_flow_gain(k, *g)

    def _remember(self, t: float, kind: str, k: int, j: int, old: float) -> None:
        """Keep an accepted window for :meth:`set_contact` to undo, forgetting the old ones."""
        recent, horizon = self._recent, t - self.settings.contact_lookback_s
        recent.append((t, kind, k, j, old))
        while recent[0][0] <= horizon:
            recent.popleft()

    def update(self, t: float, strokes: np.ndarray, spool: np.ndarray, p1: np.ndarray, p2: np.ndarray,
               reference_speed: np.ndarray | None = None) -> None:
        """One cycle of free motion: measured strokes (m, rad), the spool commanded at the previous
        cycle (the one the strokes answered), and the measured chamber pressures (Pa). Nothing
        in contact (:meth:`set_contact`). ``reference_speed``, the strokes' reference speeds
        (m/s, rad/s): a window without motion weighs ``still_step`` only while its reference
        moves along the open side (held still, friction or a load also hold a stroke with the
        spool open); None for always."""
        if self.in_contact and self.settings.contact_freeze:
            return
        v = self.valves
        # plain floats: this runs every control cycle, and numpy scalar indexing costs more
        c = np.asarray(strokes, float).tolist()
        u = np.asarray(spool, float).tolist()
        p1, p2 = np.asarray(p1, float).tolist(), np.asarray(p2, float).tolist()
        r = None if reference_speed is None else np.asarray(reference_speed, float).tolist()
        for k in range(len(u)):
            side = 1.0 if u[k] > 0.0 else (-1.0 if u[k] < 0.0 else 0.0)
            if side != self._side[k]:
                self._side[k], self._since[k], self._count[k] = side, 0, 0
            self._since[k] += 1
            if side == 0.0 or self._since[k] <= self._hold:
                continue
            if self._count[k] == 0:
                self._c0[k], self._u_sum[k], self._dp_sum[k], self._r_sum[k] = c[k], 0.0, 0.0, 0.0
            else:
                self._u_sum[k] += abs(float(u[k]))
                self._r_sum[k] += side * r[k] if r is not None else math.inf
                p_in = float(p1[k] if side > 0.0 else p2[k])
                self._dp_sum[k] += v.supply_pa - p_in
            self._count[k] += 1
            if self._count[k] > self._window:
                n = self._window
                self._sample(t, k, side, (c[k] - self._c0[k]) / (n * self.dt), self._u_sum[k] / n, self._dp_sum[k] / n,
                             self._r_sum[k] / n)
                self._c0[k], self._u_sum[k], self._dp_sum[k], self._r_sum[k], self._count[k] = c[k], 0.0, 0.0, 0.0, 1

    def _sample(self, t: float, k: int, side: float, speed: float, u_abs: float, dp: float, ref: float) -> None:
        """One window of actuator ``k`` with side ``side`` open: its mean stroke speed, mean
        spool magnitude, mean meter-in drop and mean reference speed along the open side."""
        s, spec = self.settings, self.valves.valves[k]
        if dp < s.min_dp_pa:
            return
        pos = side > 0.0
        j = 0 if pos else 1
        area = spec.area_in_pos if pos else spec.area_in_neg
        est = self.overlap_pos if pos else self.overlap_neg
        gains = self.gain_pos if pos else self.gain_neg
        flow = side * speed * area  # positive along the open side
        still = abs(speed) < s.still_fraction * float(self._vmax[k])
        y = 0.0 if still or flow <= 0.0 else flow / (spec.nominal_flow_m3_s * math.sqrt(dp / spec.nominal_dp_pa))
        x = y / gains[k]  # the opening the flow shows at the gain estimate
        x_cmd = (u_abs - est[k]) / (1.0 - est[k])  # the opening the spool gives at the overlap estimate
        if x >= s.gain_min_opening and x_cmd >= 0.5 * s.gain_min_opening:
            self._gain_sample(t, k, pos, y / x_cmd)
            return  # a wide window is the gain's: it would tie the overlap to the gain's error
        if x > s.max_opening:
            return
        if x == 0.0 and u_abs <= est[k]:
            return  # inside the estimated deadband and no flow: no news
        sample = (u_abs - x) / (1.0 - x)
        prior = (self.prior_pos if pos else self.prior_neg)[k]
        lo, hi = max(prior - s.bound, 0.0), min(prior + s.bound, 0.95)
        step = self._step(int(self.samples[k, j]))
        if x == 0.0 and ref >= s.still_fraction * float(self._vmax[k]):
            step = max(step, s.still_step)  # no motion beyond the estimate, asked to move: the overlap is at least the spool
        self._remember(t, "o", k, j, float(est[k]))
        est[k] = min(max(est[k] + step * (sample - est[k]), lo), hi)
        self.samples[k, j] += 1
        self.valves.set_overlap(k, *self.compensated(k))
        logged = self._logged_pos if pos else self._logged_neg
        if abs(est[k] - logged[k]) > s.log_step:
            self.events.append((float(t), k, 1 if pos else -1, float(logged[k]), float(est[k])))
            logged[k] = est[k]

    def _gain_sample(self, t: float, k: int, pos: bool, sample: float) -> None:
        """A flow-gain sample of actuator ``k``'s side (the normalised flow over the commanded
        opening)."""
        s = self.settings
        j = 0 if pos else 1
        gains = self.gain_pos if pos else self.gain_neg
        prior = float((self.gain_prior_pos if pos else self.gain_prior_neg)[k])
        lo, hi = prior / s.gain_ratio_bound, prior * s.gain_ratio_bound
        self._remember(t, "g", k, j, float(gains[k]))
        gains[k] = min(max(gains[k] + self._step(int(self.gain_samples[k, j])) * (sample - gains[k]), lo), hi)
        self.gain_samples[k, j] += 1
        self.valves.set_flow_gain(k, *self.compensated_gains(k))
        logged = self._glogged_pos if pos else self._glogged_neg
        if abs(gains[k] / logged[k] - 1.0) > s.gain_log_step:
            self.gain_events.append((float(t), k, 1 if pos else -1, float(logged[k]), float(gains[k])))
            logged[k] = gains[k]
