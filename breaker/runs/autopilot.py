"""The autopilot: scan -> choose -> break -> re-scan, until the grid is clear or nothing left is reachable.

Each round the site's depth sensor scans the grid with the boom at standby, perception reads the
scan (:func:`~breaker.perception.perceive`) and the tracker keeps the rocks' identities over
scans. Among the rocks too big to pass the grid, the autopilot chooses the highest one it can
break (a breaking point on a flat enough face, inside the boom's reach, attempts left) and serves
it with the rock-breaking sequence, closed loop on the simulator with the whole pile in it: the
breaking point is the sequence's target (a one-cell site centred on it, its expected rock top at
the point, :func:`point_site`). Then it scans again: a rock that broke is gone or lies there as
fragments, a rock the tool slid off has slid; each is detected afresh, never hammered blind on
an old detection.

Nothing moves on a scan perception refuses (a sensor dropout, :class:`~breaker.errors.PerceptionError`):
the autopilot scans again, up to ``scan_retries`` times, then stops. A scan with nothing too big
ends the work ("grid clear").

The simulated world (:class:`PileWorld`) is the plant's side: the pile's true rocks, what a
break leaves (fragments, :func:`~breaker.plants.sim.pile.split_rock`; those that pass the grid
fall through), and a rock the tool slid off pushed aside. The autopilot sees it only through
the sensor.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from breaker.control.sequence import BreakingSequence, Phase, PoseSolver, SequenceConfig
from breaker.errors import BreakerError, InvalidParameter, PerceptionError, UnreachableTarget
from breaker.model import Boom
from breaker.model.site import Site
from breaker.perception import (
    BreakingPoint,
    PerceptionConfig,
    PointCloud,
    RockDetection,
    Scene,
    Track,
    Tracker,
    perceive,
)
from breaker.plants.plant import Plant
from breaker.plants.sim import ConvexRock, SimConfig, Simulator
from breaker.runs.autopilot_attempt import POINT_CELL, AttemptHook, Executor, Monitor, PlantExecutor
from breaker.runs.autopilot_collision import TravelGuard
from breaker.runs.autopilot_occlusion import BoomOcclusion
from breaker.runs.autopilot_report import session_report, summary
from breaker.runs.autopilot_world import PileWorld

__all__ = [
    "AutopilotConfig", "AutopilotResult", "PileWorld", "Proposal", "RockRecord", "point_site", "run_autopilot",
    "session_report", "summary",
]



class Scanner(Protocol):
    """A depth sensor: one scan of the given rocks at a time (s)."""

    @property
    def period_s(self) -> float:
        """Time between scans (s)."""
        ...

    def scan(self, rocks: Sequence[ConvexRock], time_s: float = 0.0, occluders: Sequence[ConvexRock] = ()) -> PointCloud:
        """One scan of the rocks behind the occluders (the boom's links)."""
        ...


@dataclass(frozen=True)
class AutopilotConfig:
    """How the autopilot works.

    Attributes:
        max_attempts: Breaking attempts on one tracked rock before it is skipped (>= 1).
        max_motions: Breaking attempts in all (>= 1).
        scan_retries: Unusable scans in a row before the autopilot stops (>= 1).
        run_time_limit_s: Simulated time limit of one attempt (s).
        max_point_sigma_m: A breaking point less certain than this is not hammered (m).
        fragments: Least and most fragments of a broken rock (world model).
        slide_m: Range of how far a rock the tool slid off slides (m) (world model).
        perception: How scans are read.
        min_distance_m: Keep the boom's collision geometry this far from the grid frame and the
            seen pile in free travel (m) (a limit of the QP IK); None for no collision limit.
        collision_allowance_m: Added to ``min_distance_m`` in the IK for tracking and
            perception errors (m).
        monitor_every: With ``min_distance_m``, the true least distance is evaluated every this
            many control cycles of free travel (the report's ``min_distance_m``).
        require_approval: Every chosen target waits for the operator's decision (the ``gate``
            of :func:`run_autopilot`) before the boom moves; without a gate nothing moves.
    """

    max_attempts: int = 2
    max_motions: int = 40
    scan_retries: int = 3
    run_time_limit_s: float = 150.0
    max_point_sigma_m: float = 0.02
    fragments: tuple[int, int] = (2, 4)
    slide_m: tuple[float, float] = (0.08, 0.2)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    min_distance_m: float | None = None
    collision_allowance_m: float = 0.05
    monitor_every: int = 5
    require_approval: bool = False

    def __post_init__(self) -> None:
        if self.min_distance_m is not None and not (math.isfinite(self.min_distance_m) and self.min_distance_m >= 0.0):
            raise InvalidParameter("AutopilotConfig.min_distance_m", self.min_distance_m, "None or a finite distance >= 0 (m)")
        if not (math.isfinite(self.collision_allowance_m) and self.collision_allowance_m >= 0.0):
            raise InvalidParameter("AutopilotConfig.collision_allowance_m", self.collision_allowance_m, "a finite distance >= 0 (m)")
        for name in ("max_attempts", "max_motions", "scan_retries", "monitor_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidParameter(f"AutopilotConfig.{name}", v, "an integer >= 1")
        for name in ("run_time_limit_s", "max_point_sigma_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(f"AutopilotConfig.{name}", v, "a finite number > 0")
        if not 1 <= self.fragments[0] <= self.fragments[1]:
            raise InvalidParameter("AutopilotConfig.fragments", self.fragments, "1 <= low <= high")
        if not 0.0 <= self.slide_m[0] <= self.slide_m[1]:
            raise InvalidParameter("AutopilotConfig.slide_m", self.slide_m, "0 <= low <= high (m)")


@dataclass
class RockRecord:
    """What the autopilot did about one tracked rock.

    Attributes:
        track: Its track number.
        detected_s: Time of the first scan it was seen in (s).
        extents_m: Its measured extents at the latest scan (m).
        passes: Whether perception judged it to pass the grid.
        chosen_point_m: The breaking point of the latest attempt (m), or None.
        attempts: Breaking attempts on it.
        outcome: The sequence's outcome of the latest attempt, or None.
        broken: Whether the rock hammered in the latest attempt broke (simulator truth).
        time_s: Simulated time of its attempts (s).
        reason: Why it was skipped, or "".
        declined: Whether the operator skipped it (it is not proposed again).
    """

    track: int
    detected_s: float
    extents_m: tuple[float, float, float]
    passes: bool
    chosen_point_m: list[float] | None = None
    attempts: int = 0
    outcome: str | None = None
    broken: bool = False
    time_s: float = 0.0
    reason: str = ""
    declined: bool = False


@dataclass(frozen=True)
class Proposal:
    """A target the autopilot chose, put to the operator before the boom moves.

    Attributes:
        track: The rock's track number.
        rock: Its detection in the latest scan.
        point: The breaking point chosen on it (the target): its flattest face in reach.
        scene: The latest scan's perception.
        time_s: Simulated time of the scan (s).
    """

    track: int
    rock: RockDetection
    point: BreakingPoint
    scene: Scene
    time_s: float


#: What the operator's gate answers to a :class:`Proposal`.
APPROVE, SKIP, STOP = "approve", "skip", "stop"


@dataclass
class AutopilotResult:
    """A whole autopilot session.

    Attributes:
        rocks: One record per tracked rock, by track number.
        events: (time (s), words) in order: every scan and every motion.
        stop_reason: Why it stopped.
        time_s: Simulated time in all (s): scans and attempts.
        motions: Breaking attempts started.
        scans: Scans taken; ``unusable_scans`` of them refused.
        unusable_scans: Scans perception refused (no motion followed).
        blank_firing_s: Hammer on touching nothing, summed over attempts (s) (truth).
        grid_impacts: Touches of the grid by the tool (truth).
        broken: Rocks broken (truth).
        left_too_big: True rocks still on the grid that cannot pass it at the end.
        initial_too_big: True rocks at the start that cannot pass it.
        min_distance_m: Least distance of the boom's collision geometry to the grid frame and
            the pile over all travel, when measured (m), else None.
        final_q: The boom's joint positions at the end (rad) (truth).
    """

    rocks: dict[int, RockRecord]
    events: list[tuple[float, str]]
    stop_reason: str
    time_s: float
    motions: int
    scans: int
    unusable_scans: int
    blank_firing_s: float
    grid_impacts: int
    broken: int
    left_too_big: int
    initial_too_big: int
    min_distance_m: float | None
    final_q: np.ndarray

    @property
    def cleared(self) -> bool:
        """Whether no rock too big to pass is left (truth)."""
        return self.left_too_big == 0


def point_site(site: Site, point: np.ndarray) -> Site:
    """The site with one cell (:data:`POINT_CELL`) centred on ``point`` (m), the expected rock top at its height.

    The breaking sequence serves cells; this makes a breaking point one.
    """
    return replace(
        site, grid_center_m=(float(point[0]), float(point[1])), rows=1, columns=1,
        rock_top_height_m=max(float(point[2]) - site.grid_top_z_m, 0.0),
    )


def _choose(
    scene_rocks: Sequence[tuple[int, RockDetection]], records: dict[int, RockRecord], cfg: AutopilotConfig,
    reach: Callable[[np.ndarray], str | None],
) -> tuple[int, RockDetection, BreakingPoint] | None:
    """The highest too-big rock with a certain breaking point in reach and attempts left, and
    that point (its flattest face in the workspace); every rock's record gets its reason (those
    below the choice: "waiting")."""
    chosen: tuple[int, RockDetection, BreakingPoint] | None = None
    for track, det in sorted(scene_rocks, key=lambda td: -float(td[1].top_m[2])):
        rec = records[track]
        points = det.candidates or (() if det.breaking_point is None else (det.breaking_point,))
        certain = [bp for bp in points if bp.point_sigma_m <= cfg.max_point_sigma_m]
        rec.reason = ""
        if rec.declined:
            rec.reason = "skipped by the operator"
        elif det.passes:
            rec.reason = "passes the grid"
        elif rec.attempts >= cfg.max_attempts:
            rec.reason = f"not broken in {rec.attempts} attempts"
        elif not points:
            rec.reason = "no face near the top flat enough for the hammer"
        elif not certain:
            worst = min(bp.point_sigma_m for bp in points)
            rec.reason = f"breaking point uncertain ({worst:.3f} m > {cfg.max_point_sigma_m:g} m)"
        elif chosen is not None:
            rec.reason = "waiting: another rock was chosen first"
        if rec.reason:
            continue
        why = ""
        for bp in certain:  # the flattest face first
            out = reach(bp.point_m)
            if out is None:
                chosen = track, det, bp
                break
            why = why or out
        else:
            rec.reason = f"out of reach: {why}"
    return chosen


def run_autopilot(
    boom: Boom,
    site: Site,
    rocks: Sequence[ConvexRock] | PileWorld,
    sensor: Scanner,
    *,
    seed: int = 0,
    config: AutopilotConfig | None = None,
    sequence_config: SequenceConfig | None = None,
    ik: Callable[[Site], PoseSolver] | None = None,
    plant_boom: Boom | None = None,
    on_attempt: AttemptHook | None = None,
    gate: Callable[[Proposal], str] | None = None,
    on_scan: Callable[[PointCloud, Scene | None, Sequence[Track]], None] | None = None,
    stop_event: threading.Event | None = None,
    plant: Plant | None = None,
    executor: Executor | None = None,
) -> AutopilotResult:
    """Clear a pile with the autopilot, the boom starting at standby.

    Args:
        boom: The controller's boom.
        site: The site (with a depth sensor for ``sensor``).
        rocks: The pile's true rocks, or the world holding them (what breaks and slides do).
        sensor: The depth sensor (:class:`~breaker.plants.sim.depth_sensor.DepthSensor`).
        seed: Seed of the simulator runs and of the world's fragments and slides.
        config: Autopilot settings.
        sequence_config: The breaking sequence's settings; by default the defaults without
            re-approaches after a slip (``slip_retries=0``: the autopilot scans again instead).
        ik: Builds the sequence's IK for a point site (the default IK when None).
        plant_boom: Without ``plant`` and ``executor``: the boom the simulator of the pile is
            built from (the controller's by default).
        on_attempt: Called with the plant and each attempt's sequence before it runs; may
            return a per-cycle hook (collision monitoring).
        gate: The operator's decision on each chosen target before the boom moves: ``"approve"``,
            ``"skip"`` (the rock is not proposed again) or ``"stop"``. Without one every target is
            approved, unless ``config.require_approval``: then the autopilot stops unmoved.
        on_scan: Called with every scan, its perception (None when refused) and the live tracks.
        stop_event: Set from any thread, it ends the attempt under way at the next cycle (the
            boom holds where it is: valves neutral, hammer off) and the session.
        plant: The plant the attempts drive (a simulator of the pile or the CAN driver), open,
            the boom at standby; it is not closed here. Without it (and without ``executor``)
            a simulator of the world's rocks from ``plant_boom`` is made, driven and closed.
        executor: Runs the attempts instead (the operator page's session,
            :class:`~breaker.runs.autopilot_attempt.Executor`).

    Truth figures (broken rocks, blank firing, grid impacts, what the world does after an
    attempt) need a simulated plant; on another they stay 0 and the world as it is.
    """
    cfg = config or AutopilotConfig()
    # after a slip the autopilot scans again (the rock may have slid) instead of re-approaching blind
    seq_cfg = sequence_config or replace(SequenceConfig(), slip_retries=0)
    world = rocks if isinstance(rocks, PileWorld) else PileWorld(rocks, site, seed, cfg)
    q = np.asarray(BreakingSequence(boom, site, config=seq_cfg).standby_q, float).copy()
    own: Simulator | None = None
    if executor is None:
        if plant is None:
            # the plant gets a model instance of its own (a shared Pinocchio Data would couple them)
            own = plant = Simulator(
                Boom((plant_boom or boom).description), SimConfig(grid_top_z=site.grid_top_z_m),
                rocks=world.rocks, seed=seed, q0=q, control_period=seq_cfg.dt,
            )
        executor = PlantExecutor(plant)
    try:
        return _session(boom, site, world, sensor, cfg, seq_cfg, ik, executor, on_attempt, gate, on_scan, stop_event, q)
    finally:
        if own is not None:
            own.close()


def _session(
    boom: Boom, site: Site, world: PileWorld, sensor: Scanner, cfg: AutopilotConfig, seq_cfg: SequenceConfig,
    ik: Callable[[Site], PoseSolver] | None, executor: Executor, on_attempt: AttemptHook | None,
    gate: Callable[[Proposal], str] | None, on_scan: Callable[[PointCloud, Scene | None, Sequence[Track]], None] | None,
    stop_event: threading.Event | None, q: np.ndarray,
) -> AutopilotResult:
    """The scan -> choose -> break loop of :func:`run_autopilot`."""
    executor.set_rocks(world.rocks)  # a simulated plant holds the world's rocks
    occlusion = BoomOcclusion(boom, site)
    tracker = Tracker(gate_m=0.5 * site.cell_pitch_m)
    records: dict[int, RockRecord] = {}
    events: list[tuple[float, str]] = []
    t = 0.0
    motions = scans = unusable = grid_impacts = broken = 0
    blank = 0.0
    failed_scans = 0
    min_dist: float | None = None
    initial = world.too_big()
    stop = ""

    while True:
        if stop_event is not None and stop_event.is_set():
            stop = "stopped by the operator"
            break
        t += sensor.period_s
        scans += 1
        # the boom where it stands occludes the view (rendered from the controller's model at
        # the measured posture) and its points are removed before perception
        links = occlusion.hulls(executor.q())
        cloud = sensor.scan(world.rocks, t, occluders=links)
        try:
            scene = perceive(occlusion.without_boom(cloud, links), site, cfg.perception)
        except PerceptionError as err:
            if on_scan is not None:
                on_scan(cloud, None, [])
            unusable += 1
            failed_scans += 1
            events.append((t, f"scan unusable: {err}"))
            if failed_scans >= cfg.scan_retries:
                stop = f"{failed_scans} unusable scans in a row: the sensor is not usable"
                break
            continue
        failed_scans = 0
        tracks = [tr for tr in tracker.update(scene) if tr.misses == 0]
        for tr in tracks:
            rec = records.get(tr.id)
            if rec is None:
                rec = records[tr.id] = RockRecord(tr.id, tr.first_s, tr.rock.extents_m, tr.rock.passes)
            rec.extents_m, rec.passes = tr.rock.extents_m, tr.rock.passes
        if on_scan is not None:
            on_scan(cloud, scene, tracks)
        events.append((t, f"scan: {len(scene.rocks)} rocks, {len(scene.too_big)} too big"))
        if not scene.too_big:
            hides, area = occlusion.may_hide_a_rock(links)
            # what the boom hides is unknown: not cleared (the scans are taken from standby,
            # where the attempts end; the boom is elsewhere only before the first)
            stop = "grid clear" if not hides else (
                f"not cleared: the boom hides {area:.2f} m^2 of the grid from the sensor (re-scan from standby)")
            break
        if motions >= cfg.max_motions:
            stop = f"{motions} attempts made: the limit"
            break
        sequences: dict[tuple[float, ...], BreakingSequence] = {}
        guard = None
        make_ik = ik
        if cfg.min_distance_m is not None:
            guard = TravelGuard(boom, site, scene.rocks, cfg.min_distance_m, cfg.collision_allowance_m)
            make_ik = _guarded(guard, seq_cfg)
        reach = _reach_check(boom, site, make_ik, seq_cfg, sequences, guard)
        choice = _choose([(tr.id, tr.rock) for tr in tracks], records, cfg, reach)
        if choice is None:
            stop = "nothing left that can be broken"
            break
        track, det, bp = choice
        rec = records[track]
        answer = _decide(gate, cfg, Proposal(track, det, bp, scene, t))
        if answer == SKIP:
            rec.declined, rec.reason = True, "skipped by the operator"
            events.append((t, f"rock {track} skipped by the operator"))
            continue
        if answer != APPROVE:
            stop = "stopped by the operator" if answer == STOP else answer
            break
        point = bp.point_m
        seq = sequences[tuple(float(v) for v in point)]
        rec.chosen_point_m = [round(float(v), 4) for v in point]
        rec.attempts += 1
        motions += 1
        events.append((t, f"motion {motions}: rock {track} at {rec.chosen_point_m}"))
        monitor = Monitor(guard, cfg.monitor_every, on_attempt)
        end = executor(seq, cfg.run_time_limit_s, monitor, stop_event)
        if monitor.closest < math.inf:
            min_dist = monitor.closest if min_dist is None else min(min_dist, monitor.closest)
        t += end.duration_s
        rec.time_s += end.duration_s
        res = seq.result
        rec.outcome = None if res is None else res.outcome
        blank += end.blank_firing_s
        grid_impacts += end.grid_impacts
        q = np.asarray(end.q, float).copy()
        if rec.outcome == "broken":
            tracker.drop(track)  # what lies there now are fragments: new rocks, new tracks
        nb = fell = 0
        if end.truth is not None:  # the world after the attempt (simulator truth)
            hit = [s for s in end.truth.rocks if s.first_contact_time is not None]
            rec.broken = any(s.broken for s in hit)
            nb, fell = world.after(end.truth, point)
            executor.set_rocks(world.rocks)  # fresh rocks for the next attempt
        broken += nb
        events.append((t, f"attempt {motions} ended: {rec.outcome}; {nb} broken, {fell} fragments fell through"))
        if stop_event is not None and stop_event.is_set():
            stop = "stopped by the operator"
            break
        if seq.phase is Phase.HOLD:
            stop = f"safe hold: {'; '.join(seq.faults) or 'stopped'}"
            break

    return AutopilotResult(
        records, events, stop, t, motions, scans, unusable, blank, grid_impacts, broken,
        world.too_big(), initial, min_dist, q,
    )


def _decide(gate: Callable[[Proposal], str] | None, cfg: AutopilotConfig, proposal: Proposal) -> str:
    """The operator's answer to a proposal; any answer but approve or skip stops (with its words)."""
    if gate is None:
        return "approval required but no operator to approve" if cfg.require_approval else APPROVE
    try:
        answer = gate(proposal)
    except BreakerError as err:
        return f"approval failed: {err}"
    return answer if answer in (APPROVE, SKIP, STOP) else f"no approval ({str(answer)[:80]})"


def _guarded(guard: TravelGuard, seq_cfg: SequenceConfig) -> Callable[[Site], PoseSolver]:
    return lambda psite: guard.ik(psite, seq_cfg)


def _reach_check(
    boom: Boom, site: Site, ik: Callable[[Site], PoseSolver] | None, seq_cfg: SequenceConfig,
    sequences: dict[tuple[float, ...], BreakingSequence], guard: TravelGuard | None,
) -> Callable[[np.ndarray], str | None]:
    """Why a breaking point cannot be served (None: it can; its sequence is kept in ``sequences``)."""

    def reach(point: np.ndarray) -> str | None:
        psite = point_site(site, point)
        if guard is not None:
            psite = replace(psite, clearance_m=guard.travel_clearance(site, float(point[2])))
        try:
            seq = BreakingSequence(boom, psite, ik=None if ik is None else ik(psite), config=seq_cfg)
            seq.plan_target(POINT_CELL)
        except UnreachableTarget as err:
            return err.reason
        sequences[tuple(float(v) for v in point)] = seq
        return None

    return reach
