"""The phase handlers and their table: what each phase does on entry and at each cycle.

Every :class:`~breaker.control.sequence.phase.Phase` has one handler in :data:`PHASES`. A handler
declares the phases it may lead to (``successors``); ``enter(ctx, t)`` runs once when the phase
becomes current, ``step(ctx, t, state)`` runs at every later cycle of it and returns the next
phase or None to stay. Entering the safe hold is the sequence's doing (operator stop, faults)
from any phase; leaving it is the hold handler's (on the operator's resume).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from breaker.control.sequence.approach import Approach, plan_target
from breaker.control.sequence.context import SequenceContext, log
from breaker.control.sequence.free_air import check_gravity, fix_tare
from breaker.control.sequence.hammer import Hammer
from breaker.control.sequence.phase import Phase
from breaker.control.sequence.result import TargetResult
from breaker.control.sequence.retract import Retract
from breaker.control.slip import SlipWatch
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model import BoomState


class PhaseHandler(Protocol):
    """What one phase does."""

    @property
    def phase(self) -> Phase:
        """The phase handled."""
        ...

    @property
    def successors(self) -> tuple[Phase, ...]:
        """The phases ``step`` may return."""
        ...

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """The phase becomes current at time ``t`` (s)."""
        ...

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """One cycle in the phase; the next phase, or None to stay."""
        ...


class _Still:
    """A phase entered without any action of its own."""

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Nothing to do."""


class Rest(_Still):
    """Folded, valves neutral; unfolds when a target is queued."""

    phase = Phase.REST
    successors = (Phase.UNFOLD,)

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Unfold once a target is queued."""
        return Phase.UNFOLD if ctx.requests.pending else None


class _JointMove:
    """A joint-space move to a pose (the move is planned on entry)."""

    phase: Phase
    successors: tuple[Phase, ...]

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Follow the move; at its end, the successor."""
        return self.successors[0] if ctx.follow_joint(t) else None


class Unfold(_JointMove):
    """From rest to standby in joint space."""

    phase = Phase.UNFOLD
    successors = (Phase.STANDBY,)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Plan the move from where the boom is to standby."""
        ctx.joint_move(t, ctx.cycle_state().q, ctx.standby_q)


class Fold(_JointMove):
    """From standby to rest in joint space."""

    phase = Phase.FOLD
    successors = (Phase.REST,)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Plan the move from the joint reference to rest."""
        ctx.joint_move(t, ctx.refs.q_ref, ctx.rest_q)


class Standby(_Still):
    """At the standby pose: serve the next target, or fold."""

    phase = Phase.STANDBY
    successors = (Phase.MOVE, Phase.FOLD)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Hold still; a finished target records the time; fold after the last if configured."""
        ctx.refs.qd_ref = np.zeros(ctx.boom.nq)
        ctx.refs.cart_traj = None
        res = ctx.result
        if res is not None and res.standby_at is None and res.outcome is not None:
            res.standby_at = t
        if not ctx.requests.pending and ctx.config.fold_after and ctx.results:
            ctx.requests.fold = True
        ctx.parts.gravity.start()
        ctx.work.gravity_checked = False

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """The next queued target, else a requested fold; waiting, re-check the model's gravity."""
        ctx.hold_still()
        check_gravity(ctx, t)
        if ctx.requests.pending:
            return Phase.MOVE
        if ctx.requests.fold:
            ctx.requests.fold = False
            return Phase.FOLD
        return None


class MoveAbove:
    """The Cartesian move from standby to the travel point above the next target's cell."""

    phase = Phase.MOVE
    successors = (Phase.SETTLE,)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Take the next queued target and plan the move above its cell."""
        target = ctx.requests.pending.pop(0)
        ctx.target = target
        ctx.result = TargetResult(target, t)
        ctx.results.append(ctx.result)
        ctx.work.cell_x = plan_target(ctx, target)
        ctx.work.reapproaches = 0
        ctx.work.air_contacts = 0
        ctx.work.slack_contact = None
        ctx.parts.detector.reset()
        ctx.parts.tare.start()
        ctx.parts.noise.start()
        ctx.work.slip = SlipWatch()
        ctx.cartesian_move(t, ctx.work.cell_x, fixed_time=True)
        ctx.event(f"target {target}: moving above the cell")

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Follow the move; settle at its end."""
        ctx.follow_cartesian(t, state)
        return Phase.SETTLE if ctx.cartesian_done(t) else None


class Settle(_Still):
    """Dwell above the cell until settled; the static error is taken at the end.

    The dwell lasts ``settle_s``, and longer (up to ``settle_max_s``) while the measured tool
    error is above ``settle_tolerance_m`` and the actuator loop's integral term works it off. The
    tare is the mean over the last ``tare_window_s`` of the dwell, however long it was.
    """

    phase = Phase.SETTLE
    successors = (Phase.APPROACH,)

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Hold the travel point until settled, then approach."""
        ctx.follow_cartesian(t, state)
        cfg, tare = ctx.config, ctx.parts.tare
        tare.add(ctx.parts.estimator.raw)
        ctx.parts.noise.add(np.array([ctx.detection_force]))
        dwell = t - ctx.phase_t0
        if dwell < cfg.settle_s:
            return None
        error = float(np.linalg.norm(ctx.refs.x0[:3] - state.tool_position))
        if error > cfg.settle_tolerance_m and dwell < cfg.settle_max_s:
            return None
        fix_tare(ctx)
        if ctx.result is not None:
            ctx.result.settled_at = t
            ctx.result.static_error_m = float(np.linalg.norm(ctx.refs.x0[:3] - state.tool_position))
        return Phase.APPROACH


class Stop(_Still):
    """Hammer off at once; dwell where the tool met the rock before retracting. After a break the
    catch (:mod:`breaker.control.sequence.catch`) feeds the oil columns' deflection forward
    from the cycle that saw the break."""

    phase = Phase.STOP
    successors = (Phase.RETRACT,)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Hammer off, the impedance off, the nominal frozen at the tool (above the cell)."""
        state = ctx.cycle_state()
        refs = ctx.refs
        ctx.hammer_on = False
        ctx.force_ref = 0.0
        refs.impedance_on = False
        ctx.parts.impedance.reset()
        # the nominal back where the tool met the rock (not where it fell to by the detection);
        # after a slip, where the tool is (going back over the rock's flank could hit it)
        slip = ctx.work.slip
        xy = state.tool_position[:2] if slip.slid else slip.approach_point(ctx.work.cell_x)[:2]
        refs.x0 = np.array([*xy, max(float(state.tool_position[2]), ctx.work.contact_z), VERTICAL_PITCH])
        refs.xd0 = np.zeros(4)
        refs.cart_traj = None
        ctx.event(f"hammer off: {ctx.work.stop_reason}")
        catch = ctx.work.catch
        if catch.active:
            d = catch.travel
            ctx.event(f"catch: the columns' deflection {d[0] * 1e3:+.1f} {d[1] * 1e3:+.1f} {d[2] * 1e3:+.1f} mm "
                      f"{d[3] * 1e3:+.1f} mrad fed forward in {1e3 / catch.rate:.0f} ms")
        # the references of this very cycle: the catch starts in the cycle that saw the break
        self.step(ctx, t, state)

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Hold for the stop dwell, then retract. After a break the catch feeds the columns'
        deflection forward at full valve opening (at most ``catch_max_s``), then holds."""
        cfg, catch = ctx.config, ctx.work.catch
        ctx.refs.xd0 = catch.velocity(cfg.dt, t - ctx.phase_t0, cfg.catch_max_s)
        ctx.follow_cartesian(t, state)
        if t - ctx.phase_t0 < cfg.stop_s:
            return None
        catch.clear()
        return Phase.RETRACT


class Return:
    """Back to standby: a Cartesian move after a target, a joint-space one out of the hold."""

    phase = Phase.RETURN
    successors = (Phase.STANDBY,)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Plan the move to standby (out of the hold: from where the boom is, and follow it at once)."""
        if ctx.requests.resuming:
            ctx.requests.resuming = False
            ctx.joint_move(t, ctx.cycle_state().q, ctx.standby_q)
            ctx.event("resume from hold")
            ctx.follow_joint(t)
        else:
            ctx.cartesian_move(t, ctx.standby_x, fixed_time=True)

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Follow the move; standby at its end."""
        if ctx.refs.joint_traj is not None:
            return Phase.STANDBY if ctx.follow_joint(t) else None
        ctx.follow_cartesian(t, state)
        return Phase.STANDBY if ctx.cartesian_done(t) else None


class Hold:
    """The safe hold: valves neutral, hammer off, queue cleared; left only on resume."""

    phase = Phase.HOLD
    successors = (Phase.RETURN,)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Hammer, force reference and impedance off; the actuator controller reset."""
        ctx.hammer_on = False
        ctx.force_ref = 0.0
        ctx.refs.impedance_on = False
        ctx.parts.actuator.reset()
        ctx.requests.pending.clear()
        reason = ctx.work.hold_reason
        ctx.event(f"safe hold: {reason}")
        log.warning("safe hold: %s", reason)

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Return to standby once the operator resumes and the plant reports no fault."""
        if ctx.requests.resume and ctx.plant_fault is None:
            ctx.requests.resume = False
            ctx.requests.resuming = True
            return Phase.RETURN
        return None


#: The handler of every phase.
PHASES: Mapping[Phase, PhaseHandler] = {
    h.phase: h
    for h in (
        Rest(), Unfold(), Standby(), MoveAbove(), Settle(), Approach(), Hammer(), Stop(), Retract(), Return(),
        Fold(), Hold(),
    )
}


#: The phases in which the actuator loop's integral term integrates (it holds its value in the
#: others, and is never reset between phases): the settle above the cell and the descent, where
#: the static error matters. Not while hammering: against the rock the stroke error is the
#: impedance's doing, and integrating it raised the feed force error from 9 to 16 % (nominal
#: x88_540r, target 35).
INTEGRATING: frozenset[Phase] = frozenset({Phase.SETTLE, Phase.APPROACH})


#: The phases in which the rest loop may park its strokes (``SequenceConfig.settle_park_fraction``,
#: :mod:`breaker.control.sequence.settle`): the dwell above the cell, where the reference holds.
PARKING: frozenset[Phase] = frozenset({Phase.SETTLE})


#: The phases in which the valves' overlap adaptation learns (:mod:`breaker.control.adaptation`):
#: the moves, where only the valves and the boom's own load answer the spools. Not in contact
#: (a rock holding the tool with the spool open would read as a wide overlap), nor at standby
#: or in the stop (still, with the spool inside the deadband: nothing to learn).
ADAPTING: frozenset[Phase] = frozenset({
    Phase.UNFOLD, Phase.MOVE, Phase.SETTLE, Phase.APPROACH, Phase.RETRACT, Phase.RETURN, Phase.FOLD,
})


#: The phases with the tool on the rock: the valves' compensation takes the contact's values
#: (:meth:`breaker.control.adaptation.OverlapAdaptation.set_contact`).
IN_CONTACT: frozenset[Phase] = frozenset({Phase.HAMMER})


def valve_learning(ctx: SequenceContext) -> tuple[bool, bool]:
    """Whether the overlap adaptation learns this cycle, and whether the tool is in contact: from
    the approach's first force rise (:attr:`SequenceWork.contact_began`) to the end of the
    hammering, the rock and not the valve holds the tool.

    The approach keeps learning after the first force rise (the adaptation's ``contact_freeze``
    stops it, opt-in): the overlap learnt at the contact's onset is what the force loop holds
    the feed with. Stopping it there by default (last session, unmeasured on the campaign) turned
    x88 default-envelope runs 10 and 24 (seed 0) from broken into ``no_contact`` / ``slipped``."""
    contact = ctx.phase in IN_CONTACT or (ctx.phase is Phase.APPROACH and ctx.work.contact_began)
    return ctx.phase in ADAPTING, contact


def enter(ctx: SequenceContext, t: float, phase: Phase) -> None:
    """Make ``phase`` current at ``t`` (s) and run its entry."""
    ctx.set_phase(t, phase)
    PHASES[phase].enter(ctx, t)

