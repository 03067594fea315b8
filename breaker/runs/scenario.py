"""One closed-loop run: the rock-breaking sequence against the simulator with a rock on a cell."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np

from breaker.control.sequence import BreakingSequence, Phase, PoseSolver, SequenceConfig
from breaker.model import Boom
from breaker.model.site import Site
from breaker.plants.can import virtual_can
from breaker.plants.loop import run_loop
from breaker.plants.sim import ConvexRock, Rock, SimConfig, SimTruth, Simulator
from breaker.signals import Command, SensorSample


@dataclass
class RunRecord:
    """Everything a run saw: the controller's own log and the simulator's ground truth.

    Attributes:
        boom: The boom.
        site: The site.
        target: The cell served.
        sequence: The controller after the run (its ``log``, ``events``, ``result``).
        time: Sample times (s), one per control cycle.
        q: True joint positions (rad), shape (N, n).
        tool_position: True tool tip (m), shape (N, 3).
        tool_force_z: True upward force of rocks and grid on the tool (N), shape (N,).
        rock_contact: Whether the tool touched the rock, shape (N,).
        hammer_on: Whether the hammer ran, shape (N,).
        final: The simulator's ground truth at the end.
        first_contact_time: First true contact with the rock (s), or None.
        timed_out: The run hit its time limit before the sequence finished.
        extra: Further figures of the run.
        tool_force_xy: True horizontal force of rocks and grid on the tool (N), shape (N, 2):
            the push of a convex rock's sloped face and its friction.
    """

    boom: Boom
    site: Site
    target: int
    sequence: BreakingSequence
    time: np.ndarray
    q: np.ndarray
    tool_position: np.ndarray
    tool_force_z: np.ndarray
    rock_contact: np.ndarray
    hammer_on: np.ndarray
    final: SimTruth
    first_contact_time: float | None
    timed_out: bool = False
    extra: dict[str, float] = field(default_factory=dict)
    tool_force_xy: np.ndarray | None = None


def default_rock(site: Site, target: int, **overrides: object) -> Rock:
    """A rock on the target cell with its top at the site's expected rock-top height."""
    x, y = site.cell_center(target)
    values: dict[str, object] = {"x": x, "y": y, "top_z": site.rock_top_z_m, "radius": 0.45 * site.cell_pitch_m}
    values.update(overrides)
    return Rock(**values)  # type: ignore[arg-type]


def run_target(
    boom: Boom,
    site: Site,
    target: int,
    *,
    seed: int = 0,
    sim_config: SimConfig | None = None,
    config: SequenceConfig | None = None,
    rock: Rock | ConvexRock | None = None,
    max_time_s: float = 400.0,
    progress: Callable[[float], None] | None = None,
    can: bool = False,
    can_log: str | None = None,
    ik: PoseSolver | None = None,
    plant_boom: Boom | None = None,
    sensor_filter: Callable[[SensorSample], SensorSample] | None = None,
) -> RunRecord:
    """Serve one target from rest to standby in closed loop on the simulator.

    The target is checked before anything moves (:meth:`BreakingSequence.start` raises
    :class:`~breaker.errors.UnreachableTarget` for an unreachable cell).

    Args:
        boom: The boom.
        site: Its site.
        target: The cell number.
        seed: Seed of the sensor noise and the rock's break time.
        sim_config: Simulator settings (realistic sensors by default).
        config: Sequence settings.
        rock: The rock, flat or convex; a flat one on the cell at the expected height by default.
        max_time_s: Give up after this much simulated time (s).
        progress: Called with the simulated time after each cycle.
        can: Run the controller over the virtual CAN bus (the simulator as the boom's nodes,
            the CAN driver in front), exactly as it would talk to the machine.
        can_log: With ``can``, record all bus traffic to this file (``.blf``, ``.asc``, ``.log``).
        ik: The sequence's inverse kinematics; the boom's closed form by default (the QP IK
            for booms without one).
        plant_boom: The boom the simulator is built from (a perturbed or another URDF); the
            controller's ``boom`` by default. The controller never sees it.
        sensor_filter: Applied to every sensor sample before the controller reads it (offsets,
            delay of a campaign's sensor model).
    """
    sequence = BreakingSequence(boom, site, ik=ik, config=config)
    sequence.start(target)
    the_rock = default_rock(site, target) if rock is None else rock
    dt = sequence.config.dt

    def finished(_: object = None) -> bool:
        res = sequence.result
        return sequence.phase is Phase.HOLD or (
            res is not None and res.outcome is not None and res.standby_at is not None and not sequence.busy
        )

    # the plant gets a model instance of its own even when built from the same URDF: over CAN the
    # simulator steps on the node's thread, and a shared Pinocchio Data would race the controller's
    sim = Simulator(
        Boom(boom.description) if plant_boom is None else plant_boom, sim_config, rocks=[the_rock], seed=seed, q0=sequence.site.rest_q,
        control_period=dt,
    )
    controller = sequence if sensor_filter is None else _Filtered(sequence, sensor_filter)
    with sim, (virtual_can(sim, log_path=can_log) if can else nullcontext(sim)) as plant:
        result = run_loop(
            plant, controller, round(max_time_s / dt), stop=finished, truth=lambda: sim.truth,
            on_cycle=None if progress is None else (lambda sample, command: progress(sim.time + dt)),
        )
        result.raise_error()
        final = sim.truth
    return record_from_truths(boom, site, int(target), sequence, result.truths, final, timed_out=not finished())


def record_from_truths(
    boom: Boom, site: Site, target: int, sequence: BreakingSequence, truths: list[SimTruth], final: SimTruth,
    timed_out: bool = False,
) -> RunRecord:
    """The record of a run from the controller after it and the simulator's truth of every
    cycle (right after each read: ``truths[k].time`` is the time of the controller's sample
    ``k``) and at the end."""
    return RunRecord(
        boom, site, int(target), sequence,
        np.array([t.time for t in truths]),
        np.array([t.q for t in truths]).reshape(len(truths), boom.nq),
        np.array([t.tool_position for t in truths]).reshape(len(truths), 3),
        np.array([t.tool_force[2] for t in truths]),
        np.array([t.rocks[0].in_contact for t in truths], dtype=bool),
        np.array([t.hammer_on for t in truths], dtype=bool),
        final, final.rocks[0].first_contact_time, timed_out,
        tool_force_xy=np.array([t.tool_force[:2] for t in truths]).reshape(len(truths), 2),
    )


@dataclass
class _Filtered:
    """The sequence behind a sensor filter (what a campaign's sensor model puts in between)."""

    sequence: BreakingSequence
    sensor_filter: Callable[[SensorSample], SensorSample]

    def step(self, sample: SensorSample) -> Command:
        return self.sequence.step(self.sensor_filter(sample))
