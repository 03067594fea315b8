"""The actuator position controller: filtered P + velocity feedforward + deadband compensation.

Per actuator: ``v = K / (tau s + 1) (c_ref - c) + k_ff c_dot_ref + K_i int (c_ref - c) dt`` (stroke
units per s), then the valve's inverse overlap model turns ``v`` into a spool set-point,
saturated. The integral term (off unless ``integral_gain`` > 0) runs only while the caller says so
(``integrate``) and holds its value otherwise (no reset between phases: the hand-over is
bumpless), its output clamped per actuator to ``integral_limit``: it works off the static error an
overlap larger than the compensation assumes leaves (a small demand that stays in the deadband).

A second, faster adaptation (``motion_adaptation``, off unless given) learns only during the large
moves (the caller's ``motion``) and compensates only there, with a compensation of its own: the
valves' flow gains and the overlaps a moving reference proves, learnt within the first move, so
a wrist whose valve is slower than its URDF does not lag the move. The settle, the descent and the
contact keep the slow adaptation's compensation (``adaptation``): the contact and slip evidence
and the force loop see the valves as before. The integral term is the rest loop's (the overlap
the slow compensation leaves uncovered): in the large moves it waits, held.

In the settle the caller may give a park band per stroke (``park_band``): the strokes within it
get a neutral spool, the others a sweep instead of the integral
(:mod:`breaker.control.deadband_park`), so that an overlap learnt a little too wide or too narrow
cannot limit-cycle the stroke at rest.
"""

from __future__ import annotations

import numpy as np

from breaker.control.adaptation import OverlapAdaptation
from breaker.control.deadband import DeadbandCompensation
from breaker.control.deadband_park import StrokePark
from breaker.control.filtered_p import FilteredP, FilteredPGains
from breaker.control.pressure_feedback import PressureFeedback
from breaker.errors import InvalidParameter
from breaker.model import BoomState


class ActuatorController:
    """Closed-loop stroke control of every actuator.

    Args:
        gains: Filtered-P gains (1/s) and time constants (s), one per actuator.
        valves: The deadband compensation (inverse valve model, saturation).
        dt: Control period (s).
        feedforward: Velocity feedforward weight (0 = pure feedback, 1 = full).
        method: Discretisation method of the filter.
        integral_gain: Integral gain K_i on the stroke error (1/s^2); 0 for none.
        integral_limit: Largest magnitude of the integral term (stroke units per s), one value
            or one per actuator.
        pressure_feedback: Active damping of the oil columns added to the velocity demand
            (:mod:`breaker.control.pressure_feedback`); None for none.
        adaptation: Online estimate of the valves' overlaps that adapts ``valves``
            (:mod:`breaker.control.adaptation`), fed while the caller says so (``adapt``);
            None for none.
        motion_adaptation: An adaptation with a compensation of its own (its ``valves``, not
            ``valves``), fed and used only on the cycles the caller marks ``motion``; None for
            none.
        park_release, park_window, sweep_rate, sweep_limit: The rest loop's park and sweep
            (:class:`~breaker.control.deadband_park.StrokePark`), on the cycles given a
            ``park_band``.
    """

    def __init__(
        self,
        gains: FilteredPGains,
        valves: DeadbandCompensation,
        dt: float,
        feedforward: float = 1.0,
        method: str = "bilinear",
        integral_gain: float = 0.0,
        integral_limit: float | np.ndarray = 0.0,
        pressure_feedback: PressureFeedback | None = None,
        adaptation: OverlapAdaptation | None = None,
        motion_adaptation: OverlapAdaptation | None = None,
        park_release: float = 2.0,
        park_window: int = 10,
        sweep_rate: float = 0.0,
        sweep_limit: float = 0.0,
    ):
        if len(gains.gain) != len(valves.valves):
            raise InvalidParameter("gains", gains.gain, f"one per valve ({len(valves.valves)})")
        if not 0.0 <= feedforward <= 2.0:
            raise InvalidParameter("feedforward", feedforward, "in [0, 2]")
        if not (np.isfinite(integral_gain) and integral_gain >= 0.0):
            raise InvalidParameter("integral_gain", integral_gain, "finite and non-negative (1/s^2)")
        limit = np.asarray(integral_limit, float)
        if limit.ndim == 0:
            limit = np.full(len(gains.gain), float(limit))
        if limit.shape != (len(gains.gain),) or not (np.isfinite(limit).all() and (limit >= 0.0).all()):
            raise InvalidParameter("integral_limit", integral_limit, "finite and non-negative (per s), one or one per actuator")
        self.filter = FilteredP(gains, dt, method)
        self.dt = float(dt)
        self.integral_gain = float(integral_gain)
        self.integral_limit = limit
        self.integral = np.zeros(len(gains.gain))
        self.valves = valves
        self.feedforward = float(feedforward)
        self.velocity_demand = np.zeros(len(gains.gain))
        self.spool = np.zeros(len(gains.gain))
        self.pressure_feedback = pressure_feedback
        self.adaptation = adaptation
        shared = motion_adaptation is not None and (
            motion_adaptation.valves is valves or (adaptation is not None and motion_adaptation.valves is adaptation.valves)
        )
        if shared:
            raise InvalidParameter("motion_adaptation", "shares a compensation", "a compensation of its own")
        self.motion_adaptation = motion_adaptation
        self._adapting = False
        self._motion_adapting = False
        self._ref = np.zeros(len(gains.gain))
        #: The rest loop's park and sweep (:mod:`breaker.control.deadband_park`), on the cycles
        #: given a ``park_band``.
        self.park = StrokePark(len(gains.gain), dt, park_release, park_window, sweep_rate, sweep_limit)

    def reset(self) -> None:
        """Zero the filter state."""
        self.filter.reset()
        self.park.clear()
        self.integral[:] = 0.0
        self.velocity_demand[:] = 0.0
        self.spool[:] = 0.0
        if self.pressure_feedback is not None:
            self.pressure_feedback.reset()

    def reset_integral(self) -> None:
        """Zero the integral term only."""
        self.integral[:] = 0.0

    def step(
        self,
        stroke_error: np.ndarray,
        stroke_velocity_ref: np.ndarray,
        p1: np.ndarray | None = None,
        p2: np.ndarray | None = None,
        integrate: bool = False,
        state: BoomState | None = None,
        adapt: bool = False,
        t: float = 0.0,
        contact: bool = False,
        motion: bool = False,
        park_band: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control cycle.

        Args:
            stroke_error: c_ref - c per actuator (m, rad).
            stroke_velocity_ref: c_dot_ref per actuator (m/s, rad/s).
            p1: Measured piston-side pressures (Pa).
            p2: Measured rod-side pressures (Pa).
            integrate: Update the integral term this cycle (else it holds its value).
            state: This cycle's model update; with the pressures it schedules the pressure
                feedback (none without) and gives the adaptation the measured strokes.
            adapt: Feed the overlap adaptation this cycle (free motion: the strokes answer the
                spools, nothing else holds them).
            t: The cycle's time (s), for the adaptation's log.
            contact: The tool is in contact (from the first force rise): the adaptation undoes
                its last windows at the start and compensates with the contact's values
                (:meth:`OverlapAdaptation.set_contact`); with its ``contact_freeze``, ``adapt`` is
                ignored while it holds.
            motion: A large move (the tool travels between poses, nothing but the valves and the
                boom's own load answers the spools): the motion adaptation learns (with
                ``adapt``) and its compensation gives the spools.
            park_band: Per stroke, the rest loop's band (m, rad; 0 for never parked): a stroke
                within it is parked, one standing outside it swept (:mod:`breaker.control.deadband_park`);
                the integral is held meanwhile, and dropped where it pushes against its stroke's
                error (it wound up on the other side's overlap). None: the normal loop (nothing
                parked, no push).

        Returns:
            Spool set-points (fraction of travel).
        """
        e = np.asarray(stroke_error, float)
        ad = self.adaptation
        if ad is not None:
            if contact != ad.in_contact:
                ad.set_contact(t, contact)
            adapt = adapt and not (contact and ad.settings.contact_freeze)
            if adapt and self._adapting and state is not None and p1 is not None and p2 is not None:
                ad.update(t, state.strokes, self.spool, p1, p2, self._ref)  # the strokes answer last cycle's spool
            elif not adapt and self._adapting:
                ad.reset_windows()
            self._adapting = adapt
        ma = self.motion_adaptation
        moving = ma is not None and motion
        if ma is not None:
            learn = adapt and motion and not contact
            if learn and self._motion_adapting and state is not None and p1 is not None and p2 is not None:
                ma.update(t, state.strokes, self.spool, p1, p2, self._ref)
            elif not learn and self._motion_adapting:
                ma.reset_windows()
            self._motion_adapting = learn
        self._ref = np.asarray(stroke_velocity_ref, float)  # the spool set now answers this reference
        park = self.park
        if park_band is not None:
            park.step(e, park_band, self.valves.shared)
            # the sweep does the integral's work at rest (it is held); an integral against the
            # error wound up on the other side's overlap
            self.integral = np.where(self.integral * e < 0.0, 0.0, self.integral)
        else:
            if park.active:
                park.clear()
            if integrate and self.integral_gain > 0.0:
                lim = self.integral_limit
                self.integral = np.clip(self.integral + self.integral_gain * e * self.dt, -lim, lim)
        # the integral is the rest loop's (the slow compensation's uncovered overlap): a large move
        # has the motion adaptation's compensation, and the integral waits for the next rest
        v = self.filter.step(e) + self.feedforward * np.asarray(stroke_velocity_ref, float)
        if not moving:
            v = v + self.integral
        if self.pressure_feedback is not None and state is not None and p1 is not None and p2 is not None:
            v = v + self.pressure_feedback.step(state, p1, p2)
        self.velocity_demand = v
        comp = ma.valves if moving and ma is not None else self.valves
        self.spool = comp.spool(v, p1, p2)
        if park_band is not None:
            self.spool = park.apply(self.spool, comp.spool_limit)
            for group in self.valves.shared:  # one valve section, one spool
                self.spool[list(group)] = float(np.mean(self.spool[list(group)]))
        return self.spool
