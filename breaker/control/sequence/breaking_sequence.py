"""The rock-breaking sequence as a controller: the control cycle around the phase table.

Each cycle (:meth:`BreakingSequence.step`): model update (``Boom.state``), contact force estimate
(Eq. 3.3), the current phase's handler (:data:`~breaker.control.sequence.phases.PHASES`) sets
the references (the nominal ``x0`` from its trajectory, the impedance filter
``x_ref = x0 + Z_T^-1 (F_ext - F_ref)`` along Z, IK to joint references), then the actuator
controller (filtered P + velocity feedforward + deadband compensation) gives the spool commands.
Operator stop and any fault go to the safe hold (valves neutral, hammer off).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from breaker.control.deadband import DeadbandCompensation
from breaker.control.sequence.approach import plan_target
from breaker.control.sequence.assembly import PoseSolver, assemble
from breaker.control.sequence.config import SequenceConfig
from breaker.control.sequence.context import SequenceContext
from breaker.control.sequence.free_air import log_adaptation
from breaker.control.sequence.motion import LARGE_MOVES
from breaker.control.sequence.operator import Operator
from breaker.control.sequence.phase import Phase
from breaker.control.sequence.phases import INTEGRATING, PARKING, PHASES, enter, valve_learning
from breaker.control.sequence.result import CycleLog, TargetResult
from breaker.control.sequence.settle import park_band
from breaker.errors import BreakerError, ControlError, UnreachableTarget
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.kinematics.site_poses import resolve_poses
from breaker.model import Boom, BoomState
from breaker.model.boom_state import square_inverse
from breaker.model.site import Site
from breaker.model.task_inverse import task_right_inverse
from breaker.signals import Command, SensorSample


class BreakingSequence:
    """The rock-breaking sequence: a :class:`~breaker.control.controller.Controller` and an
    :class:`~breaker.control.sequence.operator.Operator`.

    rest -> unfold -> standby -> move above the cell -> settle -> approach (down Z, hammer
    vertical) -> contact detected: hammer on, feed force regulated by the impedance loop -> the
    rock breaks (force drops): hammer off at once, stop -> retract -> return to standby -> (next
    target) or fold -> rest. No break within the time limit: hammer off, lift and report.

    Args:
        boom: The boom model.
        site: The site (grid, poses, heights, feed force).
        ik: Inverse kinematics; by default the QP IK in the loop, its large moves seeded by the
            boom's closed form where it has one (:func:`~breaker.control.sequence.assembly.default_ik`).
        config: Method settings.
        valves: Deadband compensation; read from the boom's URDF by default.
        record: Keep a per-cycle :class:`CycleLog`.

    Raises:
        SiteError: The site's poses do not fit the boom.
        UnstableImpedance: The Z impedance is unstable against the expected environment.
    """

    def __init__(
        self,
        boom: Boom,
        site: Site,
        ik: PoseSolver | None = None,
        config: SequenceConfig | None = None,
        valves: DeadbandCompensation | None = None,
        record: bool = True,
    ):
        site = resolve_poses(site, boom)  # poses given as tool positions -> joint angles
        site.check_boom(boom)
        self.boom = boom
        self.site = site
        self.config = config or SequenceConfig()
        self.parts = parts = assemble(boom, site, self.config, ik, valves)
        self.ik = parts.ik
        self.gains = parts.gains
        self.valves = parts.valves
        self.actuator = parts.actuator
        self.estimator = parts.estimator
        self.detector = parts.detector
        self.impedance = parts.impedance
        self.impedance_z = parts.impedance_z
        self.inner_loop = parts.inner_loop
        self.environment = parts.environment
        self.tool_compliance_z = parts.tool_compliance_z
        self.record = record
        self.log = CycleLog()
        self._ctx = SequenceContext(boom, site, self.config, parts)
        self._initialised = False

    # ================================================================== state
    @property
    def phase(self) -> Phase:
        """The current phase."""
        return self._ctx.phase

    @property
    def target(self) -> int | None:
        """The cell being served (the last one once done), or None."""
        return self._ctx.target

    @property
    def busy(self) -> bool:
        """Whether the boom moves on its own: a target served or queued, or a fold under way."""
        ctx = self._ctx
        if ctx.requests.pending or (ctx.requests.fold and ctx.phase is Phase.STANDBY):
            return True
        return not ctx.phase.idle

    @property
    def hammer_on(self) -> bool:
        """Whether the hammer is commanded on."""
        return self._ctx.hammer_on

    @property
    def force(self) -> np.ndarray:
        """The low-passed contact force estimate (N, N m), shape (4,): x, y, z and the pitch moment."""
        return self._ctx.force

    @property
    def force_estimate(self) -> np.ndarray:
        """The estimated contact force on the tool (N, base frame: Fz > 0 pushes up), shape (3,)."""
        return np.asarray(self._ctx.force[:3]).copy()

    @property
    def force_ref(self) -> float:
        """The feed force reference (N)."""
        return self._ctx.force_ref

    @property
    def detection_force(self) -> float:
        """The fast low-passed Z force the contact detector sees (N)."""
        return self._ctx.detection_force

    @property
    def faults(self) -> list[str]:
        """The faults that sent the sequence to the safe hold, in order."""
        return self._ctx.faults

    @property
    def events(self) -> list[tuple[float, str]]:
        """What happened, in order: (time (s), words)."""
        return self._ctx.events

    @property
    def result(self) -> TargetResult | None:
        """The controller's own record of the current or last target."""
        return self._ctx.result

    @property
    def results(self) -> list[TargetResult]:
        """Every target's record, in order."""
        return self._ctx.results

    @property
    def report(self) -> dict[str, object] | None:
        """The controller's own summary of the last target (see :meth:`TargetResult.as_dict`),
        from encoders and pressures; the ground-truth report is :func:`breaker.runs.build_report`."""
        return None if self.result is None else self.result.as_dict()

    @property
    def time(self) -> float:
        """Time of the last sample (s)."""
        return self._ctx.time

    @property
    def standby_q(self) -> np.ndarray:
        """The standby pose (rad)."""
        return self._ctx.standby_q

    @property
    def rest_q(self) -> np.ndarray:
        """The rest pose (rad)."""
        return self._ctx.rest_q

    @property
    def standby_x(self) -> np.ndarray:
        """The tool at standby: x, y, z (m), pitch (rad)."""
        return self._ctx.standby_x

    # ================================================================== commands
    def plan_target(self, target: int | str) -> np.ndarray:
        """Check a target can be served and return the cell's travel point (x, y, z, pitch).

        Raises:
            UnknownName: No such cell.
            UnreachableTarget: A point of the moves or of the approach is out of reach.
        """
        return plan_target(self._ctx, target)

    def start(self, target: int | str) -> None:
        """Queue a target cell; the boom unfolds first if it is at rest.

        Raises:
            UnknownName: No such cell.
            UnreachableTarget: The target is out of reach; the boom does not move.
            ControlError: The sequence is in the safe hold (call :meth:`resume` first).
        """
        ctx = self._ctx
        if ctx.phase is Phase.HOLD:
            raise ControlError("the sequence is in the safe hold; resume() first")
        self.plan_target(target)
        ctx.requests.pending.append(int(target))
        ctx.requests.fold = False
        ctx.event(f"target {int(target)} queued")

    def stop(self, reason: str = "operator stop") -> None:
        """Safe hold at the next cycle: valves neutral, hammer off."""
        self._ctx.requests.stop = reason

    def resume(self) -> None:
        """Leave the safe hold: return to standby along a joint-space move from where it is."""
        if self._ctx.phase is not Phase.HOLD:
            return
        self._ctx.requests.stop = None
        self._ctx.requests.resume = True

    def return_to_rest(self) -> None:
        """Fold to rest once the current target is finished (at once from standby or hold)."""
        self._ctx.requests.pending.clear()
        self._ctx.requests.fold = True
        if self._ctx.phase is Phase.HOLD:
            self.resume()

    def reachability(self) -> dict[int, str | None]:
        """Per cell number: None if the sequence can serve it, else why not."""
        out: dict[int, str | None] = {}
        for cell in self.site.cell_numbers():
            try:
                self.plan_target(cell)
                out[cell] = None
            except UnreachableTarget as err:
                out[cell] = str(err)
        return out

    # ================================================================== control cycle
    def step(self, sample: SensorSample) -> Command:
        """One control cycle: sensor sample in, valve command out."""
        ctx = self._ctx
        ctx.time = t = float(sample.time)
        n = len(self.boom.actuators)
        if sample.fault is not None and ctx.phase is not Phase.HOLD:
            self._fault(f"plant fault: {sample.fault}")
        if ctx.requests.stop is not None and ctx.phase is not Phase.HOLD:
            self._hold(ctx.requests.stop, outcome="stopped")
            ctx.requests.stop = None
        q = np.asarray(sample.q, float)
        p1 = np.asarray(sample.p1, float)
        p2 = np.asarray(sample.p2, float)
        try:
            state = self.boom.state(q)
            J = state.J_task
            # numpy's inv without its wrapper; more joints than the task: the side-tilt closure
            ctx.refs.J_task_inv = square_inverse(J) if J.shape[0] == J.shape[1] else task_right_inverse(self.boom, state)
        except (BreakerError, ValueError, ArithmeticError, RuntimeWarning) as err:
            # numpy's LinAlgError is a ValueError; a singular matrix under an error state that
            # raises is a FloatingPointError (an ArithmeticError) or, with warnings as errors,
            # a RuntimeWarning
            self._fault(f"model update failed: {err}")
            return self._neutral(n)
        ctx.state = state
        ctx.plant_fault = sample.fault
        # the estimates less their free-air baseline (zero until a settle above a cell took it)
        tare = self.parts.tare
        ctx.force = tare.apply(self.estimator.update(state, p1, p2, J_task_inv=ctx.refs.J_task_inv))
        ctx.detection_force = self.parts.detection.update(float(self.estimator.raw[2] - tare.offset[2]))
        ctx.tool_vz = self.parts.speed.update(float(state.tool_position[2]))
        if not self._initialised:
            self._initialise(t, q)
        phase = ctx.phase
        try:
            handler = PHASES[phase]
            nxt = handler.step(ctx, t, state)
            if nxt is not None:
                if nxt not in handler.successors:
                    raise ControlError(f"phase {phase.value} led to {nxt.value}, not one of its successors")
                enter(ctx, t, nxt)
        except BreakerError as err:
            self._fault(f"reference failed in {phase.value}: {err}")
            return self._neutral(n)
        if ctx.phase.neutral:
            self._record(t, state, np.zeros(n))
            return self._neutral(n)
        refs = ctx.refs
        if ctx.phase.free_motion:
            d = ctx.x_ref()[:3] - state.tool_position
            e_track = math.sqrt(d.dot(d))  # (np.linalg.norm's own formula)
            res = ctx.result
            if res is not None and res.outcome is None:
                res.max_tracking_error_m = max(res.max_tracking_error_m, e_track)
            limit = self.config.max_tracking_error_m
            if e_track > limit:
                self._fault(f"tracking error {e_track:.3f} m above {limit} m")
                return self._neutral(n)
        e_q = refs.q_ref - q
        integrate = ctx.phase in INTEGRATING
        damper = self.actuator.pressure_feedback
        if damper is not None:  # on at the release of the stored feed (a break), held until a move is planned
            raw_z = float(self.estimator.raw[2] - tare.offset[2])
            released = ctx.hammer_on and ctx.work.feed_established and raw_z < self.config.damping_release_fraction * self.site.feed_force_n
            held = not damper.muted and not ctx.hammer_on and refs.cart_traj is None
            damper.muted = not (released or held)
        adapt, contact = valve_learning(ctx)
        cfg = self.config
        park = (park_band(state, cfg.settle_tolerance_m, cfg.settle_park_fraction)
                if ctx.phase in PARKING and cfg.settle_park_fraction > 0.0 else None)
        if park is not None:
            # the compensation stays as it is while the sweep finds the valve's edge: an estimate
            # stepping past its significance mid-sweep would add its step to the push (a kick)
            adapt = False
        spool = self.actuator.step(state.J_c @ e_q, state.J_c @ refs.qd_ref, p1, p2, integrate=integrate, state=state,
                                   adapt=adapt, t=t, contact=contact, motion=ctx.phase in LARGE_MOVES,
                                   park_band=park)
        log_adaptation(ctx)
        if not all(map(math.isfinite, spool.tolist())):
            self._fault("non-finite valve command")
            return self._neutral(n)
        self._record(t, state, spool)
        return Command(spool.copy(), hammer_on=ctx.hammer_on, enable=True)

    def _initialise(self, t: float, q: np.ndarray) -> None:
        """The first cycle: the references start where the boom is; at rest or standby if near."""
        ctx = self._ctx
        self._initialised = True
        ctx.refs.q_ref = q.copy()
        ctx.refs.x0 = np.array([*self.boom.tool_position(q), VERTICAL_PITCH])
        tol = self.config.pose_tolerance_rad
        near_rest = np.max(np.abs(q - ctx.rest_q)) < tol
        near_standby = np.max(np.abs(q - ctx.standby_q)) < tol
        ctx.set_phase(t, Phase.REST if near_rest or not near_standby else Phase.STANDBY)
        if not (near_rest or near_standby):
            ctx.event("started away from rest and standby: holding until a target is given")

    # ------------------------------------------------------------------ safety
    def _neutral(self, n: int) -> Command:
        self._ctx.hammer_on = False
        return Command.neutral(n)

    def _hold(self, reason: str, outcome: str) -> None:
        ctx = self._ctx
        ctx.finish_target(outcome, reason)
        ctx.work.hold_reason = reason
        enter(ctx, ctx.time, Phase.HOLD)

    def _fault(self, reason: str) -> None:
        self._ctx.faults.append(reason)
        self._hold(reason, outcome="fault")

    def _record(self, t: float, state: BoomState, spool: np.ndarray) -> None:
        if not self.record:
            return
        ctx, lg = self._ctx, self.log
        lg.time.append(t)
        lg.phase.append(ctx.phase.value)
        lg.x0.append(ctx.refs.x0.copy())
        lg.x_ref.append(ctx.x_ref())
        lg.x.append(np.array([*state.tool_position, state.pitch]))
        lg.tool_axis.append(state.tool_axis.copy())
        lg.q_ref.append(ctx.refs.q_ref.copy())
        lg.force.append(ctx.force.copy())
        lg.force_ref.append(ctx.force_ref)
        lg.detection_force.append(ctx.detection_force)
        lg.hammer.append(ctx.hammer_on)
        lg.spool.append(np.asarray(spool, float).copy())


def serve_targets(sequence: BreakingSequence, targets: Sequence[int]) -> None:
    """Queue several targets (each checked before anything moves).

    Raises:
        UnknownName: A cell does not exist.
        UnreachableTarget: A target is out of reach.
    """
    for target in targets:
        sequence.plan_target(target)
    for target in targets:
        sequence.start(target)


if TYPE_CHECKING:  # mypy checks that the sequence is an Operator
    _OPERATOR: type[Operator] = BreakingSequence
