"""The approach, in one place: what a target's approach must reach, and the descent to contact.

From the travel point above the cell the tool goes down along Z with the hammer vertical: fast
down to a margin above the expected rock top, then at the site's approach speed, braking so the
nominal never goes below the site's floor height. The impedance is on from the start of the
descent (the floor clamp of the modified reference is :meth:`SequenceContext.x_ref`). Contact is
declared by the detector on the fast low-passed force estimate; reaching the floor without it
ends the target with ``"no_contact"``.
"""

from __future__ import annotations

import math

import numpy as np

from breaker.control.evidence import tool_held
from breaker.control.sequence.context import SequenceContext
from breaker.control.sequence.phase import Phase
from breaker.errors import UnreachableTarget
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model import BoomState

#: Numerical zeros of the descent's end: height above the stop (m) and speed (m/s).
_AT_STOP_M = 1e-9
_STOPPED_M_S = 1e-6


def plan_target(ctx: SequenceContext, target: int | str) -> np.ndarray:
    """Check a target can be served and return the cell's travel point (x, y, z, pitch).

    The points checked: above the cell, the pre-contact height, the floor height below the cell,
    and the straight line from standby to above the cell.

    Raises:
        UnknownName: No such cell.
        UnreachableTarget: A point of the moves or of the approach is out of reach.
    """
    site = ctx.site
    above = site.cell_target(target)
    pts = [above, site.cell_target(target, precontact_z(ctx)), site.cell_target(target, site.floor_z_m)]
    standby = ctx.standby_x[:3]
    for s in np.linspace(0.0, 1.0, ctx.config.plan_check_samples):
        pts.append(standby + s * (above - standby))
    hint = float(ctx.standby_q[0])
    for p in pts:
        try:
            q = ctx.parts.ik.solve(np.asarray(p), VERTICAL_PITCH, hint, True)
        except UnreachableTarget as err:
            raise UnreachableTarget(list(p), f"cell {target}: {err.reason}", err.distance, err.nearest) from None
        hint = float(q[0])
    return np.array([*above, VERTICAL_PITCH])


def precontact_z(ctx: SequenceContext) -> float:
    """Height below which the descent goes at the approach speed (m)."""
    return ctx.site.rock_top_z_m + ctx.config.precontact_margin_m


class Approach:
    """Down along Z from above the cell until contact (to the hammering) or the floor height."""

    phase = Phase.APPROACH
    successors = (Phase.HAMMER, Phase.RETRACT)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Start the descent from where the settle left the nominal, the impedance on."""
        refs, work = ctx.refs, ctx.work
        refs.cart_traj = None
        work.descent_v = 0.0
        work.held_samples = 0
        # not yet seen following the descent: a force rise before the tool has moved at all (the
        # estimate jumping as the valves open at the descent's start, thesis plant re-approaches
        # at the travel height) declares contact only above ``contact_force_fraction`` of the feed
        work.moving_t = -math.inf
        work.stuck_said = False
        work.contact_began = False
        work.z_stop = ctx.site.floor_z_m
        refs.impedance_on = True
        ctx.parts.impedance.reset()
        ctx.force_ref = 0.0
        refs.xd0 = np.zeros(4)
        ctx.reset_ik()
        ctx.event("approach")

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Constant-speed search descent with acceleration limits, down to the floor height."""
        cfg, site, refs, work = ctx.config, ctx.site, ctx.refs, ctx.work
        a = cfg.cartesian_accel_m_s2
        v_max = site.approach_speed_m_s
        z = refs.x0[2]
        remaining = z - work.z_stop
        # fast down to the pre-contact height, then the approach speed
        v_target = v_max
        pre = precontact_z(ctx)
        if z > pre + cfg.precontact_band_m:
            v_target = min(site.travel_speed_m_s, math.sqrt(max(2.0 * a * (z - pre), 0.0)) + v_max)
        v_brake = math.sqrt(max(2.0 * a * max(remaining, 0.0), 0.0))
        v_cmd = min(v_target, v_brake)
        dv = a * cfg.dt
        work.descent_v = min(max(v_cmd, work.descent_v - dv), work.descent_v + dv)
        refs.x0 = refs.x0.copy()
        refs.x0[2] = max(z - work.descent_v * cfg.dt, work.z_stop)
        refs.xd0 = np.array([0.0, 0.0, -work.descent_v, 0.0])
        ctx.impedance_reference(state, 0.0)
        # contact: the force rise and the tool held still while commanded down (a force offset of
        # a wrong model rises without stopping the tool; a boom hunting across its valve overlap
        # turns round with a force peak, going up), over the detector's own number of samples,
        # the rise and the stop together (a tool that stopped first is stuck in free air). The
        # detector sees the estimate less its free-air drift since the tare.
        baseline = ctx.parts.baseline
        detector = ctx.parts.detector
        relative = ctx.detection_force - _drift(ctx)
        rise = detector.update(relative)
        if rise or relative >= detector.off_threshold:
            work.contact_began = True  # the valves' adaptation stops here (phases.valve_learning)
        down = -ctx.tool_vz
        if work.descent_v > 0.0 and down >= cfg.contact_stop_ratio * work.descent_v:
            work.moving_t = t
            if not rise and relative < detector.on_threshold:
                baseline.update(ctx.detection_force)
        held = tool_held(down, work.descent_v, cfg.contact_stop_ratio)
        work.held_samples = work.held_samples + 1 if held else 0
        if rise and work.held_samples >= cfg.contact_on_samples:
            stopped_with_rise = t - work.moving_t <= cfg.contact_moving_s
            if stopped_with_rise or relative >= cfg.contact_force_fraction * site.feed_force_n:
                _retare(ctx)
                return Phase.HAMMER
            if not work.stuck_said:
                work.stuck_said = True
                still = "since the descent began" if math.isinf(work.moving_t) else f"{t - work.moving_t:.1f} s before it"
                ctx.event(f"force estimate {relative:.0f} N with the tool stopped {still}: stuck in free air, "
                          "not a contact (more spool)")
        if refs.x0[2] <= work.z_stop + _AT_STOP_M and work.descent_v < _STOPPED_M_S:
            dropped_t = work.slip.break_like_t
            if dropped_t is not None and ctx.result is not None:
                # the re-approach after a slide-off meets no rock: the rock is gone, the drop
                # that read as a break was one
                ctx.result.broken_at = dropped_t
                ctx.finish_target("broken", f"the re-approach found no rock: the force drop at {dropped_t:.2f} s "
                                            "was the break")
                ctx.event(f"no rock under the re-approach: the drop at {dropped_t:.2f} s was the break")
                return Phase.RETRACT
            ctx.finish_target("no_contact", "reached the floor height without touching a rock")
            return Phase.RETRACT
        return None


def _drift(ctx: SequenceContext) -> float:
    """The free-air drift of the estimate since the tare (N) where significant, else 0."""
    b = ctx.parts.baseline.value
    return b if abs(b) > ctx.config.baseline_significance * ctx.parts.detector.on_threshold else 0.0


def _retare(ctx: SequenceContext) -> None:
    """At contact, the free-air drift of the estimate since the tare joins the tare (the posture
    barely changes from here to the break)."""
    b = _drift(ctx)
    if b == 0.0:
        return
    ctx.parts.tare.shift(np.array([0.0, 0.0, b, 0.0]))
    ctx.parts.detection.shift(b)
    ctx.detection_force = ctx.parts.detection.output
    ctx.force = ctx.force - np.array([0.0, 0.0, b, 0.0])
    ctx.parts.baseline.reset()
    ctx.event(f"free-air drift of the force estimate since the tare: {b:+.0f} N, tared at the contact")


def raise_threshold(ctx: SequenceContext) -> None:
    """After an air contact: the descent's contact threshold times ``air_threshold_growth``, at
    most ``contact_force_fraction`` of the feed (reset by the next settle's sizing)."""
    cfg, detector = ctx.config, ctx.parts.detector
    cap = cfg.contact_force_fraction * ctx.site.feed_force_n
    on = min(detector.on_threshold * cfg.air_threshold_growth, cap)
    if on > detector.on_threshold:
        detector.set_thresholds(on, cfg.contact_release_ratio * on)
        ctx.event(f"contact threshold raised to {on:.0f} N after an air contact")
