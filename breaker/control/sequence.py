"""The automatic rock-breaking sequence: a state machine closed around position-based impedance
control (thesis chapters 3 and 4).

rest -> unfold -> standby -> move above the cell -> settle -> approach (down Z, hammer
vertical) -> contact detected: hammer on, feed force regulated by the impedance loop -> the rock
breaks (force drops): hammer off at once, stop -> retract -> return to standby -> (next target)
or fold -> rest. Operator stop and any fault go to a safe hold (valves neutral, hammer off). No
break within the time limit: hammer off, lift and report.

Each cycle (:meth:`BreakingSequence.step`): model update (``Boom.state``), contact force estimate
(Eq. 3.3), the nominal reference ``x0`` from the phase's trajectory, the impedance filter
``x_ref = x0 + Z_T^-1 (F_ext - F_ref)`` along Z, IK to joint references, the actuator
controller (filtered P + velocity feedforward + deadband compensation) to spool commands.

For an operator front end the state is plain attributes: :attr:`phase` (:attr:`state` is its
name), :attr:`hammer_on`, :attr:`force` (the estimate, N; :attr:`force_estimate` its (x, y, z)),
:attr:`force_ref`, :attr:`faults`, :attr:`target`, :attr:`busy`, :attr:`events`,
:attr:`result` / :attr:`report` (the controller's own summary of the last target, from encoders
and pressures; the ground-truth report is :func:`breaker.runs.build_report`), and the commands
:meth:`start`, :meth:`stop`, :meth:`rest` (= :meth:`return_to_rest`), :meth:`resume`,
:meth:`reachability`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from breaker.control.actuator_controller import ActuatorController
from breaker.control.contact_detector import ContactDetector
from breaker.control.deadband import DeadbandCompensation, compensation_for
from breaker.control.filtered_p import FilteredPGains, gains_from_boom
from breaker.control.force_estimator import ForceEstimator
from breaker.control.impedance import ImpedanceFilter, TargetImpedance
from breaker.control.stability import Environment, InnerLoop, check_stable, tool_compliance
from breaker.control.trajectory import Quintic, quintic_duration
from breaker.errors import (
    BreakerError,
    ControlError,
    InvalidParameter,
    ModelError,
    UnreachableTarget,
)
from breaker.kinematics.site import Site
from breaker.model import Boom, BoomState
from breaker.signals import Command, SensorSample

log = logging.getLogger(__name__)

VERTICAL_PITCH = -math.pi


class PoseSolver(Protocol):
    """An inverse kinematics: tool tip position and pitch -> joint positions."""

    def solve(
        self, position: np.ndarray, pitch: float = VERTICAL_PITCH, slew_hint: float = 0.0, check_limits: bool = True
    ) -> np.ndarray:
        """Joint positions (rad) reaching ``position`` (m) with ``pitch`` (rad)."""
        ...


class Phase(StrEnum):
    """The states of the sequence."""

    REST = "rest"
    UNFOLD = "unfold"
    STANDBY = "standby"
    MOVE = "move_above"
    SETTLE = "settle"
    APPROACH = "approach"
    HAMMER = "hammering"
    STOP = "stop"
    RETRACT = "retract"
    RETURN = "return"
    FOLD = "fold"
    HOLD = "hold"


#: Phases in which the tool moves freely along a Cartesian reference.
FREE_MOTION = (Phase.MOVE, Phase.SETTLE, Phase.APPROACH, Phase.RETRACT, Phase.RETURN)


@dataclass(frozen=True)
class SequenceConfig:
    """Method settings of the sequence (boom and site numbers come from the URDF and site file).

    Attributes:
        dt: Control period (s).
        gains: Actuator filtered-P gains (1/s, s); None reads them from the boom's URDF
            (``<breaker:position_control gain tau/>`` in an actuator) and takes thesis Table 4.1
            times ``gain_scale`` where absent.
        gain_scale: Factor on the Table 4.1 gains used by default. Our gains are loop
            gains in 1/s (stroke error to velocity demand); twice the thesis' numbers keep the
            filtered-P loop well damped (zeta about 0.7 with tau = 0.2228 s) and meet the
            tracking targets on both shipped booms in simulation.
        feedforward: Velocity feedforward weight.
        impedance_stiffness: k_d along Z (N/m).
        impedance_frequency: Natural frequency of the coupled Z impedance (rad/s).
        impedance_damping_ratio: Its damping ratio.
        environment_stiffness: Expected rock stiffness (N/m); in series with the oil columns'
            compliance at the tool it sets the design's k_e, and it is the stability check's
            environment.
        environment_damping: Expected environment damping (N s/m).
        force_cutoff_hz: Low-pass corner of the force estimate (Hz).
        detection_cutoff_hz: Low-pass corner of the estimate the contact detector sees (Hz),
            faster than the regulation's to keep the detection delay short.
        contact_on_fraction: Contact is declared above this fraction of the feed force.
        contact_off_fraction: The rock counts as broken (or the tool lifted) when the force falls
            below this fraction of the force reference.
        precontact_margin_m: The descent slows to the site's approach speed this far above the
            expected rock top (m), so rocks up to this much taller are met at approach speed.
        travel_time_s: Fixed time of flight of the moves between standby and above a cell (s),
            like the thesis' 15 s and 20 s; None computes it from the distance, the site's
            travel speed, the acceleration limit, the joint velocity limits and the valves'
            speed (the thesis left this open).
        settle_s: Dwell above the cell before the approach (s); static error is taken at its end.
        force_ramp_s: Ramp time of the force reference to the feed force (s).
        stop_s: Dwell after the break before retracting (s).
        joint_speed_fraction: Fraction of the joint velocity limits used by planned motions.
        cartesian_accel_m_s2: Acceleration limit of Cartesian moves (m/s^2).
        min_move_s: Shortest planned move (s).
        max_tracking_error_m: Larger tool tracking error is a fault (m).
        fold_after: Fold to rest once the last target is done.
        check_stability: Refuse an impedance unstable against the expected environment.
    """

    dt: float = 0.01
    gains: FilteredPGains | None = None
    gain_scale: float = 2.0
    feedforward: float = 1.0
    impedance_stiffness: float = 1.0e6
    impedance_frequency: float = 4.0
    impedance_damping_ratio: float = 1.0
    environment_stiffness: float = 3.0e7
    environment_damping: float = 0.0
    force_cutoff_hz: float = 5.0
    detection_cutoff_hz: float = 12.0
    contact_on_fraction: float = 0.15
    contact_off_fraction: float = 0.4
    precontact_margin_m: float = 0.25
    travel_time_s: float | None = None
    settle_s: float = 2.0
    force_ramp_s: float = 0.6
    stop_s: float = 0.5
    joint_speed_fraction: float = 0.5
    cartesian_accel_m_s2: float = 0.1
    min_move_s: float = 1.0
    max_tracking_error_m: float = 0.5
    fold_after: bool = False
    check_stability: bool = True

    def __post_init__(self) -> None:
        positive = (
            "dt", "gain_scale", "impedance_stiffness", "impedance_frequency", "impedance_damping_ratio", "force_cutoff_hz",
            "detection_cutoff_hz", "settle_s", "force_ramp_s", "stop_s", "cartesian_accel_m_s2", "min_move_s", "max_tracking_error_m",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if not 0.0 < self.contact_off_fraction < 1.0 or not 0.0 < self.contact_on_fraction < 1.0:
            raise InvalidParameter("contact_on_fraction/contact_off_fraction", (self.contact_on_fraction, self.contact_off_fraction), "in (0, 1)")
        if not 0.0 < self.joint_speed_fraction <= 1.0:
            raise InvalidParameter("joint_speed_fraction", self.joint_speed_fraction, "in (0, 1]")
        if self.travel_time_s is not None and not (math.isfinite(self.travel_time_s) and self.travel_time_s > 0.0):
            raise InvalidParameter("travel_time_s", self.travel_time_s, "None or finite and positive (s)")
        if not self.precontact_margin_m >= 0.0:
            raise InvalidParameter("precontact_margin_m", self.precontact_margin_m, "non-negative (m)")


@dataclass
class TargetResult:
    """What the controller itself knows about one target (no ground truth).

    Attributes:
        target: The cell number.
        started_at: Time of :meth:`BreakingSequence.start` (s).
        contact_at: Time contact was detected (s), or None.
        broken_at: Time the break was detected (s), or None.
        settled_at: End of the settle dwell above the cell (s), or None.
        standby_at: Time standby was reached again (s), or None.
        outcome: ``"broken"``, ``"no_break"`` (time limit), ``"no_contact"`` (reached the
            floor), ``"stopped"`` or ``"fault"``; None while running.
        reason: Words for the outcome.
    """

    target: int
    started_at: float
    contact_at: float | None = None
    broken_at: float | None = None
    settled_at: float | None = None
    standby_at: float | None = None
    outcome: str | None = None
    reason: str = ""
    max_tracking_error_m: float = 0.0
    static_error_m: float | None = None
    feed_force_n: float | None = None
    hammer_time_s: float = 0.0
    _force_sum: float = field(default=0.0, repr=False)
    _force_n: int = field(default=0, repr=False)

    def as_dict(self) -> dict[str, object]:
        """Plain data (SI units): the controller's own view, from encoders and pressures."""
        return {
            "target": self.target,
            "outcome": self.outcome,
            "reason": self.reason,
            "started_at_s": self.started_at,
            "contact_at_s": self.contact_at,
            "broken_at_s": self.broken_at,
            "settled_at_s": self.settled_at,
            "standby_at_s": self.standby_at,
            "measured_max_tracking_error_m": self.max_tracking_error_m,
            "measured_static_error_m": self.static_error_m,
            "estimated_feed_force_n": self.feed_force_n,
            "hammer_time_s": self.hammer_time_s,
        }


@dataclass
class CycleLog:
    """Per-cycle record kept by the sequence (lists of equal length)."""

    time: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    x0: list[np.ndarray] = field(default_factory=list)
    x_ref: list[np.ndarray] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)
    tool_axis: list[np.ndarray] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    force: list[np.ndarray] = field(default_factory=list)
    force_ref: list[float] = field(default_factory=list)
    detection_force: list[float] = field(default_factory=list)
    hammer: list[bool] = field(default_factory=list)
    spool: list[np.ndarray] = field(default_factory=list)


class BreakingSequence:
    """The rock-breaking sequence as a :class:`~breaker.control.controller.Controller`.

    Args:
        boom: The boom model.
        site: The site (grid, poses, heights, feed force).
        ik: Inverse kinematics; the closed-form IK of the boom by default.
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
        site.check_boom(boom)
        self.boom = boom
        self.site = site
        self.config = cfg = config or SequenceConfig()
        if ik is None:
            from breaker.kinematics.closed_form import ClosedFormIK

            try:
                ik = ClosedFormIK(boom)
            except ModelError:  # not of the thesis' structure: the QP IK serves any boom
                from breaker.control.qp_pose_solver import QpPoseSolver

                ik = QpPoseSolver(boom, np.array(site.standby_q, float), cfg.dt, site.floor_z_m - 0.01)
        self.ik: PoseSolver = ik
        gains = gains_from_boom(boom, cfg.gain_scale) if cfg.gains is None else cfg.gains
        self.gains = gains
        self.valves = valves or compensation_for(boom)
        self.actuator = ActuatorController(gains, self.valves, cfg.dt, cfg.feedforward)
        self.estimator = ForceEstimator(boom, cfg.dt, cfg.force_cutoff_hz)
        w = 2.0 * math.pi * cfg.detection_cutoff_hz
        kd = 2.0 / (w * cfg.dt)
        self._det_alpha, self._det_beta = 1.0 / (1.0 + kd), (kd - 1.0) / (kd + 1.0)
        self._det_prev = 0.0
        self.detection_force = 0.0
        # the oil columns' compliance at the tool, at the grid centre on the rock top
        centre = np.array([*site.grid_center_m, site.rock_top_z_m])
        q_centre = ik.solve(centre, VERTICAL_PITCH, float(site.standby_q[0]), True)
        self.tool_compliance_z = float(tool_compliance(boom, q_centre)[2, 2])
        k_series = 1.0 / (1.0 / cfg.environment_stiffness + self.tool_compliance_z)
        self.impedance_z = TargetImpedance.design(
            cfg.impedance_stiffness, cfg.impedance_frequency, cfg.impedance_damping_ratio,
            k_series, cfg.environment_damping,
        )
        self.inner_loop = InnerLoop(min(gains.gain), max(gains.tau), self.tool_compliance_z)
        self.environment = Environment(0.0, cfg.environment_damping, cfg.environment_stiffness)
        if cfg.check_stability:
            check_stable(self.impedance_z, self.environment, self.inner_loop)
        self.impedance = ImpedanceFilter([None, None, self.impedance_z], cfg.dt)
        feed = site.feed_force_n
        self.detector = ContactDetector(cfg.contact_on_fraction * feed, 0.5 * cfg.contact_on_fraction * feed, 2, 3)
        self.standby_q = np.array(site.standby_q, float)
        self.rest_q = np.array(site.rest_q, float)
        s = boom.state(self.standby_q)
        self.standby_x = np.array([*s.tool_position, s.pitch])
        self.record = record
        self.log = CycleLog()
        # ---- public state for front ends
        self.phase: Phase = Phase.REST
        self.hammer_on = False
        self.force = np.zeros(4)
        self.force_ref = 0.0
        self.faults: list[str] = []
        self.events: list[tuple[float, str]] = []
        self.target: int | None = None
        self.result: TargetResult | None = None
        self.results: list[TargetResult] = []
        self.time = 0.0
        # ---- internals
        self._pending: list[int] = []
        self._fold_requested = False
        self._stop_requested: str | None = None
        self._resume_requested = False
        self._initialised = False
        self._phase_t0 = 0.0
        self._joint_traj: Quintic | None = None
        self._cart_traj: Quintic | None = None
        self._q_ref = self.rest_q.copy()
        self._qd_ref = np.zeros(boom.nq)
        self._x0 = self.standby_x.copy()
        self._xd0 = np.zeros(4)
        self._x_mod_prev = 0.0
        self._impedance_on = False
        self._descent_v = 0.0
        self._z_stop = 0.0
        self._cell_x = np.zeros(4)
        self._hammer_t0 = 0.0
        self._ramp_from = 0.0
        self._feed_established = False
        self._last_state: BoomState | None = None
        self._J_inv = np.eye(boom.nq)
        self._q_lo = boom.q_lower - 1e-6
        self._q_hi = boom.q_upper + 1e-6

    # ================================================================== operator API
    @property
    def state_name(self) -> str:
        """The current phase's name."""
        return self.phase.value

    def plan_target(self, target: int | str) -> np.ndarray:
        """Check a target can be served and return the cell's travel point (x, y, z, pitch).

        Raises:
            UnknownName: No such cell.
            UnreachableTarget: A point of the moves or of the approach is out of reach.
        """
        site = self.site
        above = site.cell_target(target)
        pts = [above, site.cell_target(target, site.rock_top_z_m + self.config.precontact_margin_m), site.cell_target(target, site.floor_z_m)]
        # the straight move from standby to above the cell, sampled
        for s in np.linspace(0.0, 1.0, 9):
            pts.append(self.standby_x[:3] + s * (above - self.standby_x[:3]))
        hint = float(self.standby_q[0])
        for p in pts:
            try:
                q = self.ik.solve(np.asarray(p), VERTICAL_PITCH, hint, True)
            except UnreachableTarget as err:
                raise UnreachableTarget(list(p), f"cell {target}: {err.reason}", err.distance, err.nearest) from None
            hint = float(q[0])
        return np.array([*above, VERTICAL_PITCH])

    def start(self, target: int | str) -> None:
        """Queue a target cell; the boom unfolds first if it is at rest.

        Raises:
            UnknownName: No such cell.
            UnreachableTarget: The target is out of reach; the boom does not move.
            ControlError: The sequence is in the safe hold (call :meth:`resume` first).
        """
        if self.phase is Phase.HOLD:
            raise ControlError("the sequence is in the safe hold; resume() first")
        self.plan_target(target)
        self._pending.append(int(target))
        self._fold_requested = False
        self._event(f"target {int(target)} queued")

    def stop(self, reason: str = "operator stop") -> None:
        """Safe hold at the next cycle: valves neutral, hammer off."""
        self._stop_requested = reason

    def return_to_rest(self) -> None:
        """Fold to rest once the current target is finished (at once from standby or hold)."""
        self._pending.clear()
        self._fold_requested = True
        if self.phase is Phase.HOLD:
            self.resume()

    def resume(self) -> None:
        """Leave the safe hold: return to standby along a joint-space move from where it is."""
        if self.phase is not Phase.HOLD:
            return
        self._stop_requested = None
        self._resume_requested = True

    def rest(self) -> None:
        """Return to the rest pose (same as :meth:`return_to_rest`)."""
        self.return_to_rest()

    @property
    def state(self) -> str:
        """The current phase's name (for front ends)."""
        return self.phase.value

    @property
    def force_estimate(self) -> np.ndarray:
        """The estimated contact force on the tool (N, base frame: Fz > 0 pushes up), shape (3,)."""
        return np.asarray(self.force[:3]).copy()

    @property
    def report(self) -> dict[str, object] | None:
        """The controller's own summary of the last target (see :meth:`TargetResult.as_dict`)."""
        return None if self.result is None else self.result.as_dict()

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

    @property
    def busy(self) -> bool:
        """Whether the boom moves on its own: a target served or queued, or a fold under way."""
        if self._pending or (self._fold_requested and self.phase is Phase.STANDBY):
            return True
        return self.phase not in (Phase.REST, Phase.STANDBY, Phase.HOLD)

    # ================================================================== control cycle
    def step(self, sample: SensorSample) -> Command:
        """One control cycle: sensor sample in, valve command out."""
        self.time = t = float(sample.time)
        n = len(self.boom.actuators)
        if sample.fault is not None and self.phase is not Phase.HOLD:
            self._fault(f"plant fault: {sample.fault}")
        if self._stop_requested is not None and self.phase is not Phase.HOLD:
            self._hold(self._stop_requested, outcome="stopped")
            self._stop_requested = None
        q = np.asarray(sample.q, float)
        p1 = np.asarray(sample.p1, float)
        p2 = np.asarray(sample.p2, float)
        try:
            state = self.boom.state(q)
            self._J_inv = np.linalg.inv(state.J_task)
        except (BreakerError, ValueError) as err:  # numpy's LinAlgError is a ValueError
            self._fault(f"model update failed: {err}")
            return self._neutral(n)
        self._last_state = state
        self.force = self.estimator.update(state, p1, p2, J_task_inv=self._J_inv)
        raw_z = float(self.estimator.raw[2])
        self.detection_force = self._det_beta * self.detection_force + self._det_alpha * (raw_z + self._det_prev)
        self._det_prev = raw_z
        if not self._initialised:
            self._initialise(t, q)
        if self.phase is Phase.HOLD:
            if self._resume_requested and sample.fault is None:
                self._resume_requested = False
                self._joint_move(t, q, self.standby_q, Phase.RETURN)
                self._event("resume from hold")
            else:
                self._record(t, state, np.zeros(n))
                return self._neutral(n)
        try:
            self._advance(t, state)
        except BreakerError as err:
            self._fault(f"reference failed in {self.phase.value}: {err}")
            return self._neutral(n)
        if self.phase in (Phase.HOLD, Phase.REST):
            self._record(t, state, np.zeros(n))
            return self._neutral(n)
        if self.phase in FREE_MOTION:
            e_track = float(np.linalg.norm(self._x_ref()[:3] - state.tool_position))
            if self.result is not None and self.result.outcome is None:
                self.result.max_tracking_error_m = max(self.result.max_tracking_error_m, e_track)
            if e_track > self.config.max_tracking_error_m:
                self._fault(f"tracking error {e_track:.3f} m above {self.config.max_tracking_error_m} m")
                return self._neutral(n)
        e_q = self._q_ref - q
        spool = self.actuator.step(state.J_c @ e_q, state.J_c @ self._qd_ref, p1, p2)
        if not np.isfinite(spool).all():
            self._fault("non-finite valve command")
            return self._neutral(n)
        self._record(t, state, spool)
        return Command(spool.copy(), hammer_on=self.hammer_on, enable=True)

    # ------------------------------------------------------------------ phases
    def _initialise(self, t: float, q: np.ndarray) -> None:
        self._initialised = True
        self._q_ref = q.copy()
        self._x0 = np.array([*self.boom.tool_position(q), VERTICAL_PITCH])
        near_rest = np.max(np.abs(q - self.rest_q)) < 0.02
        near_standby = np.max(np.abs(q - self.standby_q)) < 0.02
        self._set_phase(t, Phase.REST if near_rest or not near_standby else Phase.STANDBY)
        if not (near_rest or near_standby):
            self._event("started away from rest and standby: holding until a target is given")

    def _advance(self, t: float, state: BoomState) -> None:
        cfg = self.config
        ph = self.phase
        if ph is Phase.REST:
            if self._pending:
                self._joint_move(t, state.q, self.standby_q, Phase.UNFOLD)
            return
        if ph is Phase.STANDBY:
            self._hold_reference()
            if self._pending:
                self._begin_target(t)
            elif self._fold_requested:
                self._fold_requested = False
                self._joint_move(t, self._q_ref, self.rest_q, Phase.FOLD)
            return
        if ph in (Phase.UNFOLD, Phase.FOLD) or (ph is Phase.RETURN and self._joint_traj is not None):
            assert self._joint_traj is not None
            q, qd, _ = self._joint_traj.sample(t)
            self._q_ref, self._qd_ref = q, qd
            if self.record:
                self._x0 = np.array([*self.boom.tool_position(q), VERTICAL_PITCH])
            if self._joint_traj.done(t):
                self._joint_traj = None
                self._qd_ref = np.zeros_like(qd)
                if ph is Phase.FOLD:
                    self._set_phase(t, Phase.REST)
                else:
                    self._reach_standby(t)
            return
        if ph is Phase.MOVE:
            self._follow_cartesian(t, state)
            if self._cart_traj is not None and self._cart_traj.done(t):
                self._set_phase(t, Phase.SETTLE)
            return
        if ph is Phase.SETTLE:
            self._follow_cartesian(t, state)
            if t - self._phase_t0 >= cfg.settle_s:
                if self.result is not None:
                    self.result.settled_at = t
                    self.result.static_error_m = float(np.linalg.norm(self._x0[:3] - state.tool_position))
                self._begin_approach(t)
            return
        if ph is Phase.APPROACH:
            self._approach(t, state)
            return
        if ph is Phase.HAMMER:
            self._hammer(t, state)
            return
        if ph is Phase.STOP:
            self._follow_cartesian(t, state)
            if t - self._phase_t0 >= cfg.stop_s:
                self._retract(t)
            return
        if ph is Phase.RETRACT:
            self._follow_cartesian(t, state)
            if self._cart_traj is not None and self._cart_traj.done(t):
                self._cartesian_move(t, self.standby_x, Phase.RETURN)
            return
        if ph is Phase.RETURN:
            self._follow_cartesian(t, state)
            if self._cart_traj is not None and self._cart_traj.done(t):
                self._reach_standby(t)
            return

    def _begin_target(self, t: float) -> None:
        target = self._pending.pop(0)
        self.target = target
        self.result = TargetResult(target, t)
        self.results.append(self.result)
        self._cell_x = self.plan_target(target)
        self.detector.reset()
        self._cartesian_move(t, self._cell_x, Phase.MOVE)
        self._event(f"target {target}: moving above the cell")

    def _reach_standby(self, t: float) -> None:
        self._qd_ref = np.zeros(self.boom.nq)
        self._cart_traj = None
        self._set_phase(t, Phase.STANDBY)
        if self.result is not None and self.result.standby_at is None and self.result.outcome is not None:
            self.result.standby_at = t
        if not self._pending and self.config.fold_after and self.results:
            self._fold_requested = True

    def _begin_approach(self, t: float) -> None:
        self._set_phase(t, Phase.APPROACH)
        self._cart_traj = None
        self._descent_v = 0.0
        self._z_stop = self.site.floor_z_m
        self._impedance_on = True
        self.impedance.reset()
        self.force_ref = 0.0
        self._xd0 = np.zeros(4)
        self._reset_ik()
        self._event("approach")

    def _approach(self, t: float, state: BoomState) -> None:
        """Constant-speed search descent with acceleration limits, down to the floor height."""
        cfg, site = self.config, self.site
        a = cfg.cartesian_accel_m_s2
        v_max = site.approach_speed_m_s
        z = self._x0[2]
        remaining = z - self._z_stop
        # fast down to the pre-contact height, then the approach speed
        v_target = v_max
        pre = site.rock_top_z_m + cfg.precontact_margin_m
        if z > pre + 0.02:
            v_target = min(site.travel_speed_m_s, math.sqrt(max(2.0 * a * (z - pre), 0.0)) + v_max)
        v_brake = math.sqrt(max(2.0 * a * max(remaining, 0.0), 0.0))
        v_cmd = min(v_target, v_brake)
        dv = a * cfg.dt
        self._descent_v = min(max(v_cmd, self._descent_v - dv), self._descent_v + dv)
        self._x0 = self._x0.copy()
        self._x0[2] = max(z - self._descent_v * cfg.dt, self._z_stop)
        self._xd0 = np.array([0.0, 0.0, -self._descent_v, 0.0])
        self._impedance_reference(state, 0.0)
        if self.detector.update(self.detection_force):
            self._contact(t, state)
            return
        if self._x0[2] <= self._z_stop + 1e-9 and self._descent_v < 1e-6:
            self._finish_target(t, "no_contact", "reached the floor height without touching a rock")
            self._retract(t)

    def _contact(self, t: float, state: BoomState) -> None:
        self.hammer_on = True
        if self.result is not None:
            self.result.contact_at = t
        self._x0 = self._x0.copy()
        self._x0[2] = float(state.tool_position[2])  # the nominal stops where the rock is
        self._xd0 = np.zeros(4)
        self._descent_v = 0.0
        self._hammer_t0 = t
        self._ramp_from = max(float(self.force[2]), 0.0)
        self._feed_established = False
        self._set_phase(t, Phase.HAMMER)
        self._event(f"contact at z = {state.tool_position[2]:.3f} m: hammer on")

    def _hammer(self, t: float, state: BoomState) -> None:
        cfg = self.config
        feed = self.site.feed_force_n
        s = min((t - self._hammer_t0) / cfg.force_ramp_s, 1.0)
        s = s * s * (3.0 - 2.0 * s)
        self.force_ref = self._ramp_from + s * (feed - self._ramp_from)
        self._impedance_reference(state, self.force_ref)
        fz = float(self.force[2])
        res = self.result
        if res is not None:
            res.hammer_time_s = t - self._hammer_t0
            if self._feed_established:
                res._force_sum += fz
                res._force_n += 1
                res.feed_force_n = res._force_sum / res._force_n
        if not self._feed_established and fz >= 0.8 * feed:
            self._feed_established = True
        # a break: the force falls below the contact release threshold, or, once the feed force
        # was established, below a fraction of it
        limit = cfg.contact_off_fraction * feed if self._feed_established else self.detector.off_threshold
        if fz < limit:
            self._stop_after(t, state, "broken", "the force dropped: rock broken")
            return
        if t - self._hammer_t0 >= self.site.hammer_time_limit_s:
            self._stop_after(t, state, "no_break", f"no break within {self.site.hammer_time_limit_s:g} s")

    def _stop_after(self, t: float, state: BoomState, outcome: str, reason: str) -> None:
        self.hammer_on = False
        self.force_ref = 0.0
        self._impedance_on = False
        self.impedance.reset()
        self._x0 = np.array([*state.tool_position, VERTICAL_PITCH])
        self._x0[:2] = self._cell_x[:2]
        self._xd0 = np.zeros(4)
        self._hold_cartesian(t)
        if self.result is not None and outcome == "broken":
            self.result.broken_at = t
        self._finish_target(t, outcome, reason)
        self._set_phase(t, Phase.STOP)
        self._event(f"hammer off: {reason}")

    def _retract(self, t: float) -> None:
        self.hammer_on = False
        self._impedance_on = False
        self.force_ref = 0.0
        self._cartesian_move(t, self._cell_x, Phase.RETRACT)

    def _finish_target(self, t: float, outcome: str, reason: str) -> None:
        if self.result is not None and self.result.outcome is None:
            self.result.outcome = outcome
            self.result.reason = reason

    # ------------------------------------------------------------------ references
    def _x_ref(self) -> np.ndarray:
        x = self._x0.copy()
        if self._impedance_on:
            # the admittance may push the reference down (feed force, a vanished rock), never
            # below the site's floor height
            x[2] = max(x[2] + float(self.impedance.output[2]), min(self.site.floor_z_m, x[2]))
        return x

    def _impedance_reference(self, state: BoomState, force_ref: float) -> None:
        err = np.array([0.0, 0.0, float(self.force[2]) - force_ref])
        x_mod = float(self.impedance.step(err)[2])
        xd_mod = (x_mod - self._x_mod_prev) / self.config.dt
        self._x_mod_prev = x_mod
        x = self._x_ref()
        xd = self._xd0.copy()
        xd[2] += xd_mod
        self._solve(x, xd, state)

    def _follow_cartesian(self, t: float, state: BoomState) -> None:
        if self._cart_traj is not None:
            x, xd, _ = self._cart_traj.sample(t)
            self._x0, self._xd0 = x, xd
        self._solve(self._x0, self._xd0, state)

    def _solve(self, x: np.ndarray, xd: np.ndarray, state: BoomState) -> None:
        q = self.ik.solve(x[:3], float(x[3]), float(self._q_ref[0]), False)
        bad = (q < self._q_lo) | (q > self._q_hi)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise UnreachableTarget(x[:3].tolist(), f"joint {self.boom.joint_names[i]!r} would leave its limits")
        self._q_ref = q
        self._qd_ref = self._J_inv @ xd

    def _reset_ik(self) -> None:
        """Start a tracking IK (one with ``reset``) from the current joint reference."""
        reset = getattr(self.ik, "reset", None)
        if reset is not None:
            reset(self._q_ref)

    def _hold_reference(self) -> None:
        self._qd_ref = np.zeros(self.boom.nq)

    def _hold_cartesian(self, t: float) -> None:
        self._cart_traj = None

    def _cartesian_move(self, t: float, goal: np.ndarray, phase: Phase) -> None:
        start = self._x0.copy()
        fixed = self.config.travel_time_s if phase in (Phase.MOVE, Phase.RETURN) else None
        T = fixed if fixed is not None else self._cartesian_duration(start, goal)
        self._cart_traj = Quintic(start, goal, T, t)
        self._reset_ik()
        self._joint_traj = None
        self._x0 = start
        self._set_phase(t, phase)

    def _cartesian_duration(self, start: np.ndarray, goal: np.ndarray) -> float:
        """Shortest quintic within the site's travel speed, the acceleration limit and, sampled
        along the path, the joint velocity limits (times the speed fraction)."""
        cfg = self.config
        d = float(np.linalg.norm(goal[:3] - start[:3]))
        T = quintic_duration(d, self.site.travel_speed_m_s, cfg.cartesian_accel_m_s2, cfg.min_move_s)
        # joint speeds along the path at this duration: scale up where a joint would be too fast
        path = Quintic(start, goal, T)
        hint = float(self._q_ref[0])
        ratio = 0.0
        for tau in np.linspace(0.02, 0.98, 25):
            x, xd, _ = path.sample(tau * T)
            q = self.ik.solve(x[:3], float(x[3]), hint, True)
            hint = float(q[0])
            s = self.boom.state(q)
            qd = np.linalg.solve(s.J_task, xd)
            ratio = max(ratio, self._speed_ratio(qd, s.J_c))
        return T * max(1.0, ratio)

    def _speed_ratio(self, qd: np.ndarray, J_c: np.ndarray) -> float:
        """How far joint velocities ``qd`` exceed the allowed fraction of the joint limits and of
        the actuator speeds the valves give at full opening and nominal pressure drop."""
        frac = self.config.joint_speed_fraction
        cd = J_c @ qd
        v_pos, v_neg = self.valves.max_velocity()
        cap = np.where(cd >= 0.0, v_pos, v_neg)
        return max(float(np.max(np.abs(qd) / (frac * self.boom.v_max))), float(np.max(np.abs(cd) / (frac * cap))))

    def _joint_move(self, t: float, q_from: np.ndarray, q_to: np.ndarray, phase: Phase) -> None:
        cfg = self.config
        dq = np.abs(np.asarray(q_to) - np.asarray(q_from))
        v = cfg.joint_speed_fraction * self.boom.v_max
        T = max(quintic_duration(float(d), float(vm), float(vm), cfg.min_move_s) for d, vm in zip(dq, v, strict=True))
        path = Quintic(np.asarray(q_from, float), np.asarray(q_to, float), T)
        ratio = 0.0
        for tau in np.linspace(0.02, 0.98, 25):
            q, qd, _ = path.sample(tau * T)
            ratio = max(ratio, self._speed_ratio(qd, self.boom.state(q).J_c))
        T *= max(1.0, ratio)
        self._joint_traj = Quintic(np.asarray(q_from, float), np.asarray(q_to, float), T, t)
        self._cart_traj = None
        self._x0 = self.standby_x.copy()
        self._set_phase(t, phase)
        self._event(f"{phase.value}: joint move of {T:.1f} s")

    # ------------------------------------------------------------------ safety
    def _neutral(self, n: int) -> Command:
        self.hammer_on = False
        return Command.neutral(n)

    def _hold(self, reason: str, outcome: str) -> None:
        self.hammer_on = False
        self.force_ref = 0.0
        self._impedance_on = False
        self.actuator.reset()
        self._pending.clear()
        if self.result is not None and self.result.outcome is None:
            self.result.outcome = outcome
            self.result.reason = reason
        self._set_phase(self.time, Phase.HOLD)
        self._event(f"safe hold: {reason}")
        log.warning("safe hold: %s", reason)

    def _fault(self, reason: str) -> None:
        self.faults.append(reason)
        self._hold(reason, outcome="fault")

    def _set_phase(self, t: float, phase: Phase) -> None:
        if phase is not self.phase:
            self.events.append((t, f"phase {phase.value}"))
        self.phase = phase
        self._phase_t0 = t

    def _event(self, text: str) -> None:
        self.events.append((self.time, text))
        log.info("%.2f s: %s", self.time, text)

    def _record(self, t: float, state: BoomState, spool: np.ndarray) -> None:
        if not self.record:
            return
        lg = self.log
        lg.time.append(t)
        lg.phase.append(self.phase.value)
        lg.x0.append(self._x0.copy())
        lg.x_ref.append(self._x_ref())
        lg.x.append(np.array([*state.tool_position, state.pitch]))
        lg.tool_axis.append(state.tool_axis.copy())
        lg.q_ref.append(self._q_ref.copy())
        lg.force.append(self.force.copy())
        lg.force_ref.append(self.force_ref)
        lg.detection_force.append(self.detection_force)
        lg.hammer.append(self.hammer_on)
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
