"""The hammer phase: the feed force on the rock, the hammer run on evidence, the break.

:class:`Hammer` is one handler of :data:`~breaker.control.sequence.phases.PHASES`; it lives apart
because the force regulation, the hammer gate, the slip watch and the break evidence meet here.
"""

from __future__ import annotations

import math

import numpy as np

from breaker.control.evidence import tool_falling
from breaker.control.feed import FeedGate
from breaker.control.sequence.approach import raise_threshold
from breaker.control.sequence.catch import ReleaseWatch, catch_rate, early_break, stored_compression
from breaker.control.sequence.context import SequenceContext
from breaker.control.sequence.phase import Phase
from breaker.control.slip import SlipLimits
from breaker.control.stability import tool_compliance
from breaker.model import BoomState


def _ramp_fed(ctx: SequenceContext) -> bool:
    """Whether the ramp's flow is fed (``feed_feedforward_fraction`` or ``feed_ramp_feedback``);
    with neither, the ramp runs through the admittance as before."""
    return ctx.config.feed_feedforward_fraction > 0.0 or ctx.config.feed_ramp_feedback > 0.0


def relief_sides(state: BoomState, j_task_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per actuator, whether its positive / negative stroke direction relieves a downward feed
    force at ``state``: the stroke rates ``J_c W (0, 0, -1, 0)`` move the tool down (``W`` the
    task Jacobian's right inverse, shape (n, 4)), the opposite sides lift it. An actuator that
    hardly moves the tool down (below a tenth of the largest rate) has neither."""
    press = state.J_c @ (j_task_inv @ np.array([0.0, 0.0, -1.0, 0.0]))
    pressing = np.abs(press) >= 0.1 * float(np.max(np.abs(press)))
    return pressing & (press < 0.0), pressing & (press > 0.0)


def _fade_relief(ctx: SequenceContext, state: BoomState, hold: bool) -> None:
    """Fade the overlap compensation on the side of each valve that would relieve the feed
    force (``feed_overlap_fade``, :func:`relief_sides`) while ``hold``: a demand that turns that
    way under load (the ramp's end, a blow) leaves the spool inside the overlap instead of at the
    URDF's edge, which on a valve whose real overlap is narrower is an opening that lets the feed
    go. The pressing side keeps the whole compensation, and so does the relief side without
    ``hold`` (the force above the feed band: relief is wanted). The whole compensation comes
    back with the next phase (:meth:`SequenceContext.set_phase`)."""
    fade = ctx.config.feed_overlap_fade
    if fade <= 0.0:
        return
    pos, neg = relief_sides(state, ctx.refs.J_task_inv)
    if not hold:
        pos = neg = np.zeros_like(pos)
    ctx.parts.valves.set_fade(np.where(pos, fade, 0.0).tolist(), np.where(neg, fade, 0.0).tolist())
    ctx.work.relief_held = hold


class Hammer:
    """Contact: the force reference ramps to the feed force with the hammer off; the hammer runs
    only while the rock holds the feed, until the break.

    The hammer never runs without that evidence (:meth:`_gate`): the force estimate above
    ``hammer_on_fraction`` of the feed force for ``hammer_on_hold_s`` on end. A tool that keeps
    going down under the rising force reference met no rock (the contact is withdrawn, the descent
    resumes); a force that does not build up within ``feed_timeout_s`` ends the target as
    ``"no_feed"``. While hammering, a force that falls below ``hammer_pause_fraction`` of the feed
    with the tool not going through the rock is a lift-off: the hammer pauses until the gate
    passes again. A break is the force drop with the tool going below the lowest height the rock
    held it at under load.
    """

    phase = Phase.HAMMER
    successors = (Phase.STOP, Phase.APPROACH)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """The nominal stops where the rock is; the force reference starts its ramp."""
        state = ctx.cycle_state()
        refs, work = ctx.refs, ctx.work
        ctx.hammer_on = False
        work.claim_pending = ctx.result is not None and ctx.result.contact_at is None
        if ctx.result is not None and ctx.result.contact_at is None:
            ctx.result.contact_at = t
            # the same height as a contact withdrawn for a force that did not build up (the tool
            # held where it stood: the regulation backed off the rock): that detection was the rock
            slack = work.slack_contact
            if slack is not None and abs(slack[1] - float(state.tool_position[2])) <= ctx.config.reapproach_drop_m:
                ctx.result.contact_at = slack[0]
        refs.x0 = refs.x0.copy()
        refs.x0[2] = work.contact_z = work.held_z = float(state.tool_position[2])
        refs.xd0 = np.zeros(4)
        work.descent_v = 0.0
        work.contact_t0 = work.hammer_t0 = t
        work.gate_t0 = None
        work.ramp_from = max(float(ctx.force[2]), 0.0)
        work.feed_compliance = float(tool_compliance(ctx.boom, state.q)[2, 2])
        cfg = ctx.config
        _fade_relief(ctx, state, True)
        work.slip_limits = SlipLimits(cfg.slip_lateral_m, cfg.slip_lost_s, cfg.slip_tilt_ratio, cfg.slip_tilt_s,
                                      cfg.contact_on_fraction * ctx.site.feed_force_n, cfg.slip_recent_m, cfg.slip_window_s)
        if _ramp_fed(ctx):
            # the admittance starts from the tool where it met the rock: what it made of the
            # impact in the approach (a reference above the tool) would pull the tool off the rock
            ctx.parts.impedance.reset()
            ctx.refs.x_mod_prev = 0.0
        work.feed_established = False
        rise = cfg.feed_integral_rise_s
        work.feed_gate = None if rise is None else FeedGate(cfg.dt, ctx.boom.hydraulics.hammer.blow_frequency, rise)
        work.hammer_started = False
        work.gate_reached = False
        work.rise_t, work.rise_z = t, work.contact_z
        work.slip.start(state.tool_position)
        work.release = ReleaseWatch(ctx.config.dt)
        work.catch.clear()
        ctx.event(f"contact at z = {state.tool_position[2]:.3f} m: feed force ramp, hammer off")

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Regulate the feed force; run the hammer on evidence; a force drop with the tool going
        through is a break, the time limit a failure."""
        cfg, work = ctx.config, ctx.work
        feed = ctx.site.feed_force_n
        u = min((t - work.contact_t0) / cfg.force_ramp_s, 1.0)
        s = u * u * (3.0 - 2.0 * u)
        ctx.force_ref = work.ramp_from + s * (feed - work.ramp_from)
        # the force rises only as fast as the valves compress the oil columns and the rock gives:
        # through the ramp that flow at the ramp's rate is fed forward, a downward reference
        # velocity, with the nominal on the tool (however far this rock gives under the rising
        # load) and the admittance at rest, so the position loop takes nothing back. From the
        # ramp's end the nominal holds and the admittance regulates, with integral action (its
        # steady state: the estimate at the feed, whatever the position loop leaves under load)
        # while the estimate is within the feed band (``feed_established_fraction``): not through
        # a slow rise (it would wind up and overshoot), a lift-off, a slide-off or the break (it
        # would wind the reference down)
        if u < 1.0 and _ramp_fed(ctx):
            rate = 6.0 * u * (1.0 - u) * (feed - work.ramp_from) / cfg.force_ramp_s
            ctx.refs.x0[2] = float(state.tool_position[2])
            # with the force error fed back at the ramp's own pace (an impact above the ramp, an
            # estimate that lagged it at contact, oil stiffer than the URDF's: taken back)
            error = ctx.force_ref - float(ctx.force[2])
            demand = cfg.feed_feedforward_fraction * rate + cfg.feed_ramp_feedback / cfg.force_ramp_s * error
            ctx.refs.xd0[2] = -demand * (work.feed_compliance + 1.0 / cfg.environment_stiffness)
            ctx.solve(ctx.x_ref(), ctx.refs.xd0, state)
        else:  # (without the ramp's flow, main's admittance through the ramp)
            ctx.refs.xd0[2] = 0.0
            band = 1.0 - cfg.feed_established_fraction if cfg.feed_integral_band is None else cfg.feed_integral_band
            near = u >= 1.0 and abs(float(ctx.force[2]) - ctx.force_ref) <= band * feed
            gate = ctx.work.feed_gate
            if gate is not None:
                gate.update(float(ctx.force[2]))
                near = near and gate.integrate(ctx.force_ref)
            ctx.impedance_reference(state, ctx.force_ref, integrate=near)
        fz = float(ctx.force[2])
        z = float(state.tool_position[2])
        # the relief side opens only with the force above the feed band, closes again below the feed
        if (work.relief_held and fz > (1.0 + cfg.feed_relief_band) * feed) or (not work.relief_held and fz < feed):
            _fade_relief(ctx, state, not work.relief_held)
        raw = float(ctx.parts.estimator.raw[2] - ctx.parts.tare.offset[2])
        work.release.update(raw)
        if fz >= cfg.hammer_on_fraction * feed and -ctx.tool_vz < cfg.break_speed_m_s:
            # the rock holds the tool here under load (not a tool already falling through it while
            # the filtered estimate still reads the load)
            work.held_z = min(work.held_z, z)
        if not work.hammer_started:
            return self._press(ctx, t, fz, work.contact_z - z)
        fast = ctx.detection_force
        res = ctx.result
        if res is not None:
            res.hammer_time_s = t - work.hammer_t0
            if work.feed_established:
                res.add_feed_sample(fz)
        if not work.feed_established and fz >= cfg.feed_established_fraction * feed:
            work.feed_established = True
        # a break: the fast force falls below the contact release threshold (once the feed force
        # was established, below a fraction of it) while the tool goes through the rock: below
        # the lowest height the rock held it at, by a margin or fast (a tool coming back down
        # from a lift-off is above that height)
        limit = cfg.contact_off_fraction * feed if work.feed_established else ctx.parts.detector.off_threshold
        drop = work.held_z - z
        speed_limit = cfg.break_speed_m_s if work.feed_established and drop > 0.0 else math.inf
        falling = tool_falling(drop, -ctx.tool_vz, cfg.break_drop_m, speed_limit)
        # the early evidence: the unfiltered estimate falling fast (the pressures answer the
        # release at once, the filtered estimates 30-40 ms later), the tool going through what
        # the rock gives under the feed and a blow (the expected rock stiffness)
        give = (feed + ctx.boom.hydraulics.hammer.percussive_force) / cfg.environment_stiffness
        released = work.release.released(raw, feed, cfg.break_force_fraction, cfg.break_rate_per_s)
        # only with the rock pushing straight up: on a flank (a sideways push) a slide-off looks
        # the same in 20 ms, and the slip watch needs the longer path to tell them apart
        square = math.hypot(float(ctx.force[0]), float(ctx.force[1])) < cfg.slip_tilt_ratio * max(fz, 0.0)
        early = work.feed_established and square and early_break(drop, -ctx.tool_vz, released, give, cfg.break_speed_m_s)
        lost = fast < limit or early
        pushing = fast >= (cfg.feed_established_fraction * feed if work.feed_established else ctx.parts.detector.on_threshold)
        assert work.slip_limits is not None, "the hammer phase was entered"
        slipped = work.slip.update(t, state.tool_position, ctx.force, pushing, lost, falling, work.slip_limits,
                                   lifted=-drop > cfg.break_drop_m)
        if slipped is not None:
            return self._slipped(ctx, slipped)
        if (fast < limit and falling) or early:
            if res is not None:
                res.broken_at = t
            travel = cfg.catch_travel_ratio * stored_compression(ctx.boom, state.q, feed)
            work.catch.start(travel, cfg.catch_speed_fraction * catch_rate(state, ctx.parts.valves, travel, ctx.refs.J_task_inv))
            return self._stop(ctx, "broken", "the force dropped: rock broken")
        limit_s = ctx.site.hammer_time_limit_s
        if t - work.hammer_t0 >= limit_s:
            return self._stop(ctx, "no_break", f"no break within {limit_s:g} s")
        if ctx.hammer_on and fast < cfg.hammer_pause_fraction * feed:
            ctx.hammer_on = False
            work.gate_t0 = None
            ctx.event(f"force {fast:.0f} N: the tool lifted off, hammer paused")
        elif not ctx.hammer_on and self._gate(ctx, t, fz):
            ctx.hammer_on = True
            ctx.event(f"feed force {fz:.0f} N held again: hammer on")
        return None

    @staticmethod
    def _gate(ctx: SequenceContext, t: float, fz: float) -> bool:
        """Whether the rock has held the force above the hammer-on level long enough: the larger
        of ``hammer_on_fraction`` of the feed and ``hammer_on_percussion_ratio`` times the
        hammer's percussive force amplitude (its URDF ``<breaker:hammer percussive_force>``)."""
        cfg, work = ctx.config, ctx.work
        # the held force must outweigh the blows too, or each one lifts the tool off the rock
        percussion = cfg.hammer_on_percussion_ratio * ctx.boom.hydraulics.hammer.percussive_force
        if fz < max(cfg.hammer_on_fraction * ctx.site.feed_force_n, percussion):
            work.gate_t0 = None
            return False
        work.gate_reached = True
        if work.gate_t0 is None:
            work.gate_t0 = t
        return t - work.gate_t0 >= cfg.hammer_on_hold_s - 1e-9

    def _press(self, ctx: SequenceContext, t: float, fz: float, drop: float) -> Phase | None:
        """Before the hammer has run: start it, resume the descent, or give up."""
        cfg, work = ctx.config, ctx.work
        res = ctx.result
        # the contact is claimed where the force rose for good: a detection in free air just above
        # the rock (a sticking boom's force peak) is followed by the ramp creeping the tool down
        # onto it, the estimate falling back below the threshold in between
        if fz < ctx.parts.detector.on_threshold:
            work.rise_t = None
        elif work.rise_t is None:
            work.rise_t, work.rise_z = t, work.contact_z - drop
        timed_out = t - work.contact_t0 >= cfg.feed_timeout_s
        # at the feed timeout, a force that never reached the hammer-on level and has fallen below
        # the contact release: nothing pushes back (a stuck boom whose spools sit in the
        # deadband while the reference went on down), not a rock that would not take the feed
        slack = timed_out and not work.gate_reached and fz < ctx.parts.detector.off_threshold
        # well after the ramp, a force never back above the contact threshold: free air
        slack = slack or (not work.gate_reached and work.rise_t is None
                          and t - work.contact_t0 >= cfg.force_ramp_s + cfg.air_check_s)
        if drop > cfg.reapproach_drop_m or slack:
            # the rising force reference pushed the tool down: nothing holds it, no rock here.
            # Before the force ever reached the hammer-on level it was an air contact (the
            # estimate rose in free air): counted apart, against its own bound
            air = not work.gate_reached
            why = (f"{drop * 1e3:.0f} mm below the contact" if drop > cfg.reapproach_drop_m
                   else f"{fz:.0f} N after {t - work.contact_t0:.1f} s")
            text = f"no rock held the tool ({why}): {'air ' if air else ''}contact withdrawn"
            if air:
                work.air_contacts += 1
                count, limit = work.air_contacts, cfg.max_air_contacts
                raise_threshold(ctx)
            else:
                work.reapproaches += 1
                count, limit = work.reapproaches, cfg.max_reapproaches
            work.slack_contact = None if drop > cfg.reapproach_drop_m else (work.contact_t0, work.contact_z)
            if res is not None:
                (res.air_contacts if air else res.withdrawn_contacts).append(work.contact_t0)
                if work.claim_pending:  # this contact set it; an earlier one that stood keeps it
                    res.contact_at = None
            if count > limit:
                return self._stop(ctx, "no_hold", text + f" {count} times")
            ctx.event(text + ", approach resumed")
            ctx.parts.detector.reset()
            ctx.refs.x0 = ctx.refs.x0.copy()
            ctx.refs.x0[2] = work.contact_z - drop  # the descent resumes from where the tool is
            return Phase.APPROACH
        if self._gate(ctx, t, fz):
            # claimed later only when the tool went down between: further than the rock gives under
            # the feed and a blow (detected just above the rock); else the detection stands
            give = (ctx.site.feed_force_n + ctx.boom.hydraulics.hammer.percussive_force) / cfg.environment_stiffness
            if (res is not None and work.claim_pending and work.rise_t is not None and work.rise_t > work.contact_t0
                    and work.contact_z - work.rise_z > give):
                res.contact_at = work.rise_t
                ctx.event(f"contact claimed at {work.rise_t:.2f} s: the force rose for good "
                          f"{work.rise_t - work.contact_t0:.2f} s after the detection")
            work.claim_pending = False
            ctx.hammer_on = True
            work.hammer_started = True
            work.hammer_t0 = t
            ctx.event(f"feed force {fz:.0f} N held at z = {work.contact_z - drop:.3f} m: hammer on")
            return None
        if timed_out:
            return self._stop(ctx, "no_feed", f"feed force not established within {cfg.feed_timeout_s:g} s: hammer never on")
        return None

    @staticmethod
    def _slipped(ctx: SequenceContext, reason: str) -> Phase:
        """Hammer off; re-approach (a bounded number of times) or end the target ``"slipped"``."""
        cfg, slip = ctx.config, ctx.work.slip
        if ctx.result is not None:
            ctx.result.slips = slip.slips
        # the last retry's slide read as a break (the tool fell with the force): one more descent
        # looks whether the rock is still there (none down to the floor: broken, approach.py)
        retries = cfg.slip_retries + (1 if slip.break_like_t is not None and slip.slips == cfg.slip_retries + 1 else 0)
        if slip.plan_retry(retries, cfg.slip_shift_m, 0.5 * ctx.site.cell_pitch_m):
            ctx.work.stop_reason = f"slip: {reason}; re-approach {slip.slips} of {retries}"
            return Phase.STOP
        return Hammer._stop(ctx, "slipped", f"slip: {reason} ({slip.slips} times)")

    @staticmethod
    def _stop(ctx: SequenceContext, outcome: str, reason: str) -> Phase:
        ctx.finish_target(outcome, reason)
        ctx.work.stop_reason = reason
        return Phase.STOP
