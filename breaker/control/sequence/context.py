"""What the phase handlers work on: the sequence's state and the means to set references.

A :class:`SequenceContext` is handed to every phase handler. It holds the parts (IK, actuator
controller, estimator, detector, impedance), the operator's requests, the references of this
cycle and the current target's data, and offers the operations phases share: follow a planned
move, plan one, solve the IK, filter the reference through the impedance, log an event. Handlers
never call back into :class:`~breaker.control.sequence.BreakingSequence`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from breaker.control.feed import FeedGate
from breaker.control.sequence.assembly import SequenceParts
from breaker.control.sequence.catch import Catch, ReleaseWatch
from breaker.control.sequence.config import SequenceConfig
from breaker.control.sequence.motion import cartesian_duration, joint_duration
from breaker.control.sequence.phase import Phase
from breaker.control.sequence.result import TargetResult
from breaker.control.slip import SlipLimits, SlipWatch
from breaker.control.trajectory import Quintic
from breaker.errors import UnreachableTarget
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model import Boom, BoomState
from breaker.model.site import Site

log = logging.getLogger("breaker.control.sequence")


@dataclass
class Requests:
    """The operator's requests, served by the phases at the next cycles.

    Attributes:
        pending: Target cells queued, in order.
        fold: Fold to rest once at standby.
        stop: Reason of a requested safe hold, or None.
        resume: Leave the safe hold at the next cycle without a plant fault.
        resuming: The return to standby being entered comes from the safe hold.
    """

    pending: list[int] = field(default_factory=list)
    fold: bool = False
    stop: str | None = None
    resume: bool = False
    resuming: bool = False


@dataclass
class References:
    """This cycle's references and the planned moves they come from.

    Attributes:
        q_ref: Joint position reference (rad).
        qd_ref: Joint velocity reference (rad/s).
        x0: Nominal tool reference: x, y, z (m), pitch (rad).
        xd0: Its rate (m/s, rad/s).
        joint_traj: The joint-space move being followed, or None.
        cart_traj: The Cartesian move being followed, or None.
        impedance_on: The impedance filter modifies the Z reference.
        x_mod_prev: The impedance's previous Z modification (m), for its rate.
        J_task_inv: Inverse of this cycle's task Jacobian.
    """

    q_ref: np.ndarray
    qd_ref: np.ndarray
    x0: np.ndarray
    J_task_inv: np.ndarray
    xd0: np.ndarray = field(default_factory=lambda: np.zeros(4))
    joint_traj: Quintic | None = None
    cart_traj: Quintic | None = None
    impedance_on: bool = False
    x_mod_prev: float = 0.0


@dataclass
class Work:
    """The current target's data across its phases.

    Attributes:
        cell_x: The cell's travel point above it: x, y, z (m), pitch (rad).
        descent_v: Current descent speed of the approach (m/s, positive down).
        z_stop: Lowest nominal height of the approach (m).
        contact_t0: Time contact was detected (s).
        hammer_t0: Time the hammer started (s).
        hammer_started: The hammer has run (the rock held the feed force).
        gate_t0: Since when the force estimate is above the hammer-on level (s), or None.
        held_z: Lowest measured tool height with the force above the hammer-on level (m).
        reapproaches: Contacts withdrawn for this target after the force had reached the
            hammer-on level (the descent resumed).
        air_contacts: Contacts withdrawn before it ever did (rises of the estimate in free air).
        gate_reached: Since the last contact, the force estimate reached the hammer-on level.
        held_samples: Consecutive approach cycles with the tool held still (contact evidence).
        moving_t: Last time the tool followed the commanded descent (s).
        stuck_said: The stuck boom of this descent has been logged.
        gravity_checked: The gravity check of this standby visit is done.
        adaptation_logged: Entries of the overlap adaptation's log already made events.
        gain_adaptation_logged: Entries of the flow-gain adaptation's log already made events.
        contact_began: In this descent the force estimate rose above the detector's release
            level (before the detector declares contact): the valves' adaptation stops learning.
        ramp_from: Force the reference ramps from at contact (N).
        feed_established: The feed force has been reached once.
        contact_z: Measured tool height at the detected contact (m): the nominal of the hammering.
        stop_reason: Why the hammer stopped (for the stop phase's event).
        hold_reason: Why the sequence went to the safe hold.
        slip: The target's slip evidence and re-approaches.
        release: The rate of the unfiltered force estimate while hammering (the break's early
            evidence).
        catch: What the stop after a break feeds forward (the oil columns' deflection).
        feed_compliance: The oil columns' vertical compliance at the tool where it met the rock
            (m/N): the flow the feed force's ramp needs is its rate times this.
        rise_t: Since the detected contact, the last time the force estimate rose through the
            contact threshold and stayed above it (s), or None while it is below; ``rise_z``
            the measured tool height then (m).
        claim_pending: The detected contact is the target's first claim, made at ``rise_t`` once
            the rock held the feed (a detection in free air just above the rock is not claimed).
        slack_contact: The last contact of this target withdrawn because the force did not build
            up with the tool not going down (time s, tool height m), or None: a contact declared
            again at that height was the rock from the first detection (:mod:`~breaker.control.sequence.hammer`).
        slip_limits: The slip evidence's thresholds (``SequenceConfig.slip_*`` and the feed
            force), built once when the hammer phase starts; None before.
        relief_held: The hammer phase holds the valves' relieving sides inside the overlap
            (``SequenceConfig.feed_overlap_fade``).
        feed_gate: The feed force's progress, which gates its integral action
            (``SequenceConfig.feed_integral_rise_s``); None without.
    """

    cell_x: np.ndarray = field(default_factory=lambda: np.zeros(4))
    descent_v: float = 0.0
    z_stop: float = 0.0
    contact_t0: float = 0.0
    hammer_t0: float = 0.0
    hammer_started: bool = False
    gate_t0: float | None = None
    held_z: float = 0.0
    reapproaches: int = 0
    air_contacts: int = 0
    gate_reached: bool = False
    held_samples: int = 0
    moving_t: float = 0.0
    stuck_said: bool = False
    gravity_checked: bool = False
    adaptation_logged: int = 0
    gain_adaptation_logged: int = 0
    contact_began: bool = False
    ramp_from: float = 0.0
    feed_established: bool = False
    contact_z: float = 0.0
    rise_t: float | None = None
    rise_z: float = 0.0
    claim_pending: bool = False
    stop_reason: str = ""
    hold_reason: str = ""
    slip: SlipWatch = field(default_factory=SlipWatch)
    release: ReleaseWatch = field(default_factory=lambda: ReleaseWatch(0.01))
    catch: Catch = field(default_factory=Catch)
    feed_compliance: float = 0.0
    slack_contact: tuple[float, float] | None = None
    slip_limits: SlipLimits | None = None
    relief_held: bool = False
    feed_gate: FeedGate | None = None


class SequenceContext:
    """The sequence's state and shared operations, handed to the phase handlers.

    Args:
        boom: The boom model.
        site: The site.
        config: Method settings.
        parts: The assembled parts.
    """

    def __init__(self, boom: Boom, site: Site, config: SequenceConfig, parts: SequenceParts):
        self.boom = boom
        self.site = site
        self.config = config
        self.parts = parts
        self.standby_q = np.array(site.standby_q, float)
        self.rest_q = np.array(site.rest_q, float)
        s = boom.state(self.standby_q)
        self.standby_x = np.array([*s.tool_position, s.pitch])
        self.q_lo = boom.q_lower - config.joint_limit_margin_rad
        self.q_hi = boom.q_upper + config.joint_limit_margin_rad
        self._q_bounds = list(zip(self.q_lo.tolist(), self.q_hi.tolist(), strict=True))  # (per cycle, on floats)
        # ---- what front ends read
        self.phase = Phase.REST
        self.phase_t0 = 0.0
        self.time = 0.0
        self.hammer_on = False
        self.force = np.zeros(4)
        self.force_ref = 0.0
        self.detection_force = 0.0
        self.tool_vz = 0.0  # measured vertical tool speed (m/s, positive up)
        self.faults: list[str] = []
        self.events: list[tuple[float, str]] = []
        self.target: int | None = None
        self.result: TargetResult | None = None
        self.results: list[TargetResult] = []
        # ---- working state
        self.requests = Requests()
        self.refs = References(
            q_ref=self.rest_q.copy(), qd_ref=np.zeros(boom.nq), x0=self.standby_x.copy(), J_task_inv=np.eye(boom.nq, 4)
        )
        self.work = Work()
        self.state: BoomState | None = None
        self.plant_fault: str | None = None

    # ------------------------------------------------------------------ bookkeeping
    def set_phase(self, t: float, phase: Phase) -> None:
        """Make ``phase`` current from time ``t`` (s); a change is an event. Every phase but the
        hammer's has the valves' whole overlap compensation (the hammer sets its fade on entry)."""
        if phase is not self.phase:
            self.events.append((t, f"phase {phase.value}"))
            n = len(self.parts.valves.valves)
            self.parts.valves.set_fade([0.0] * n, [0.0] * n)
        self.phase = phase
        self.phase_t0 = t

    def event(self, text: str) -> None:
        """Something the operator should see, at the current time."""
        self.events.append((self.time, text))
        log.info("%.2f s: %s", self.time, text)

    def finish_target(self, outcome: str, reason: str) -> None:
        """Give the current target its outcome (the first one given counts)."""
        if self.result is not None and self.result.outcome is None:
            self.result.outcome = outcome
            self.result.reason = reason

    def cycle_state(self) -> BoomState:
        """This cycle's model update."""
        assert self.state is not None, "the sequence has not seen a sample yet"
        return self.state

    # ------------------------------------------------------------------ references
    def x_ref(self) -> np.ndarray:
        """The reference the IK follows: ``x0`` modified along Z by the impedance when it is on."""
        refs = self.refs
        x = refs.x0.copy()
        if refs.impedance_on:
            # the admittance may push the reference down (feed force, a vanished rock), never
            # below the site's floor height
            x[2] = max(x[2] + float(self.parts.impedance.output[2]), min(self.site.floor_z_m, x[2]))
        return x

    def impedance_reference(self, state: BoomState, force_ref: float, integrate: bool = False) -> None:
        """Filter the Z force error through the impedance (its integral action running with
        ``integrate``) and solve the IK for the result."""
        refs = self.refs
        err = np.array([0.0, 0.0, float(self.force[2]) - force_ref])
        x_mod = float(self.parts.impedance.step(err, integrate)[2])
        xd_mod = (x_mod - refs.x_mod_prev) / self.config.dt
        refs.x_mod_prev = x_mod
        xd = refs.xd0.copy()
        xd[2] += xd_mod
        self.solve(self.x_ref(), xd, state)

    def follow_cartesian(self, t: float, state: BoomState) -> None:
        """Sample the Cartesian move (if any) into ``x0`` and solve the IK for it."""
        refs = self.refs
        if refs.cart_traj is not None:
            refs.x0, refs.xd0, _ = refs.cart_traj.sample(t)
        self.solve(refs.x0, refs.xd0, state)

    def cartesian_done(self, t: float) -> bool:
        """Whether a Cartesian move is followed and has ended at ``t`` (s)."""
        traj = self.refs.cart_traj
        return traj is not None and traj.done(t)

    def follow_joint(self, t: float) -> bool:
        """Sample the joint-space move into the joint references; True (and the move dropped)
        once it has ended."""
        refs = self.refs
        assert refs.joint_traj is not None, "no joint-space move planned"
        q, qd, _ = refs.joint_traj.sample(t)
        refs.q_ref, refs.qd_ref = q, qd
        # the nominal follows the tool: the tracking check after a resume, the next move's start
        refs.x0 = np.array([*self.boom.tool_position(q), VERTICAL_PITCH])
        if not refs.joint_traj.done(t):
            return False
        refs.joint_traj = None
        refs.qd_ref = np.zeros_like(qd)
        return True

    def solve(self, x: np.ndarray, xd: np.ndarray, state: BoomState) -> None:
        """Joint references reaching ``x`` (m, rad) at rate ``xd``.

        Raises:
            UnreachableTarget: The solution leaves the joint limits.
        """
        refs = self.refs
        q = self.parts.ik.solve(x[:3], float(x[3]), float(refs.q_ref[0]), False)
        for i, (qi, (lo, hi)) in enumerate(zip(q.tolist(), self._q_bounds, strict=True)):
            if qi < lo or qi > hi:
                raise UnreachableTarget(x[:3].tolist(), f"joint {self.boom.joint_names[i]!r} would leave its limits")
        refs.q_ref = q
        refs.qd_ref = refs.J_task_inv @ xd

    def hold_still(self) -> None:
        """Keep the joint position reference, zero velocity."""
        self.refs.qd_ref = np.zeros(self.boom.nq)

    def reset_ik(self) -> None:
        """Start a tracking IK (one with ``reset``) from the current joint reference."""
        reset = getattr(self.parts.ik, "reset", None)
        if reset is not None:
            reset(self.refs.q_ref)

    # ------------------------------------------------------------------ planned moves
    def cartesian_move(self, t: float, goal: np.ndarray, fixed_time: bool) -> None:
        """Plan a straight Cartesian move from ``x0`` to ``goal`` (m, rad) starting at ``t``;
        with ``fixed_time`` it takes the configured travel time if there is one."""
        refs = self.refs
        start = refs.x0.copy()
        fixed = self.config.travel_time_s if fixed_time else None
        if fixed is not None:
            T = fixed
        else:
            p = self.parts
            T = cartesian_duration(
                self.boom, p.ik, p.valves, self.config, self.site.travel_speed_m_s, start, goal, float(refs.q_ref[0])
            )
        refs.cart_traj = Quintic(start, goal, T, t)
        self.reset_ik()
        refs.joint_traj = None
        refs.x0 = start

    def joint_move(self, t: float, q_from: np.ndarray, q_to: np.ndarray) -> None:
        """Plan a joint-space move from ``q_from`` to ``q_to`` (rad) starting at ``t`` (s)."""
        refs = self.refs
        T = joint_duration(self.boom, self.parts.valves, self.config, q_from, q_to)
        refs.joint_traj = Quintic(np.asarray(q_from, float), np.asarray(q_to, float), T, t)
        refs.cart_traj = None
        refs.x0 = self.standby_x.copy()
        self.event(f"{self.phase.value}: joint move of {T:.1f} s")
