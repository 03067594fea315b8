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
from dataclasses import replace

import numpy as np

from breaker.control.sequence import BreakingSequence, Phase, PoseSolver, SequenceConfig
from breaker.errors import PerceptionError
from breaker.kinematics.collision import CollisionModel
from breaker.model import Boom
from breaker.model.site import Site
from breaker.perception import PointCloud, Scene, Track, Tracker, perceive
from breaker.plants.plant import Plant
from breaker.plants.sim import ConvexRock, SimConfig, Simulator
from breaker.runs.autopilot_attempt import AttemptHook, Executor, Monitor, PlantExecutor
from breaker.runs.autopilot_choice import choose, decide, guarded, point_site, reach_check
from breaker.runs.autopilot_collision import TravelGuard
from breaker.runs.autopilot_data import (
    APPROVE,
    SKIP,
    STOP,
    AutopilotConfig,
    AutopilotResult,
    Proposal,
    RockRecord,
    Scanner,
)
from breaker.runs.autopilot_occlusion import BoomOcclusion
from breaker.runs.autopilot_report import session_report, summary
from breaker.runs.autopilot_world import PileWorld

__all__ = [
    "APPROVE", "SKIP", "STOP", "AutopilotConfig", "AutopilotResult", "PileWorld", "Proposal", "RockRecord",
    "Scanner", "point_site", "run_autopilot", "session_report", "summary",
]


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
    truth_boom = plant.boom if isinstance(plant, Simulator) else None
    if executor is None:
        if plant is None:
            # the plant gets a model instance of its own (a shared Pinocchio Data would couple them)
            own = plant = Simulator(
                Boom((plant_boom or boom).description), SimConfig(grid_top_z=site.grid_top_z_m),
                rocks=world.rocks, seed=seed, q0=q, control_period=seq_cfg.dt,
            )
            truth_boom = own.boom
        executor = PlantExecutor(plant)
    try:
        return _session(
            boom, site, world, sensor, cfg, seq_cfg, ik, executor, on_attempt, gate, on_scan, stop_event, q, truth_boom,
        )
    finally:
        if own is not None:
            own.close()


def _session(
    boom: Boom, site: Site, world: PileWorld, sensor: Scanner, cfg: AutopilotConfig, seq_cfg: SequenceConfig,
    ik: Callable[[Site], PoseSolver] | None, executor: Executor, on_attempt: AttemptHook | None,
    gate: Callable[[Proposal], str] | None, on_scan: Callable[[PointCloud, Scene | None, Sequence[Track]], None] | None,
    stop_event: threading.Event | None, q: np.ndarray, truth_boom: Boom | None,
) -> AutopilotResult:
    """The scan -> choose -> break loop of :func:`run_autopilot`; with ``truth_boom`` (a
    simulated plant's boom) the travel's least distance is the truth's (that boom against the
    world's true rocks and the grid frame)."""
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
        unsure = sum(not r.size_sure for r in scene.too_big)
        events.append((t, f"scan: {len(scene.rocks)} rocks, {len(scene.too_big) - unsure} too big, {unsure} of unsure size"))
        if not scene.too_big:  # every rock seen surely passes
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
            make_ik = guarded(guard, seq_cfg)
        if guard is not None:  # travel starts where the boom stands: it must keep the distance there
            d0, pair = guard.model.min_distance(executor.q())
            if d0 < guard.keep_m:
                stop = (f"the boom stands {d0:.3f} m from the seen pile or the grid frame ({pair[0]} to {pair[1]}), "
                        f"closer than the kept {guard.keep_m:g} m: no travel starts")
                break
        reach = reach_check(boom, site, make_ik, seq_cfg, sequences, guard)
        choice = choose([(tr.id, tr.rock) for tr in tracks], records, cfg, reach)
        if choice is None:
            stop = f"nothing left that can be broken: {len(scene.too_big) - unsure} too big, {unsure} of unsure size"
            break
        track, det, bp = choice
        rec = records[track]
        answer = decide(gate, cfg, Proposal(track, det, bp, scene, t))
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
        truth = None
        if guard is not None and truth_boom is not None:
            truth = CollisionModel(truth_boom, site, [r.vertices for r in world.rocks], self_collision=False)
        monitor = Monitor(guard, cfg.monitor_every, on_attempt, truth)
        end = executor(seq, cfg.run_time_limit_s, monitor, stop_event)
        if monitor.closest < math.inf and (min_dist is None or monitor.closest < min_dist):
            min_dist = monitor.closest
            events.append((t, f"least distance so far {min_dist:.3f} m: {' to '.join(monitor.closest_at or ())}"))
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


