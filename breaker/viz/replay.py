"""Watching a recorded run again: any plant that replays a log, drawn cycle by cycle.

:class:`~breaker.plants.can.LogReplayPlant` turns a CAN traffic log (``breaker run --can
--can-log FILE``) back into the sensor samples the controller saw; :func:`replay` poses the
preview at each sample's joint angles and draws the tool's trace, at any speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from breaker.errors import InvalidParameter, PlantError
from breaker.plants.loop import NeutralController, run_loop
from breaker.plants.pacing import Pacer
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample
from breaker.viz.preview import Preview


@dataclass
class ReplaySummary:
    """What a replay showed.

    Attributes:
        cycles: Samples drawn.
        duration_s: Recorded time covered (s).
        tool_trace: Tool tip at every sample (m), shape (cycles, 3).
        faults: Distinct plant faults seen, in order.
        hammer_on_s: Recorded time with the hammer reported on (s).
    """

    cycles: int = 0
    duration_s: float = 0.0
    tool_trace: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    faults: list[str] = field(default_factory=list)
    hammer_on_s: float = 0.0


def replay(
    preview: Preview,
    plant: Plant,
    *,
    speed: float = 1.0,
    draw_every: int = 5,
    max_cycles: int | None = None,
    on_sample: Callable[[SensorSample], None] | None = None,
) -> ReplaySummary:
    """Play a replaying plant's samples into the preview until its log ends.

    Args:
        preview: The preview of the plant's boom.
        plant: A plant that replays a log (it has a ``finished`` flag, e.g. ``LogReplayPlant``).
        speed: Recorded seconds per wall second; 0 draws as fast as possible.
        draw_every: Pose the boom every this many samples (the trace keeps all of them).
        max_cycles: Stop after this many samples.
        on_sample: Called with every sample.

    Raises:
        InvalidParameter: The plant does not replay a log, or ``speed`` is negative.
    """
    if not hasattr(plant, "finished"):
        raise InvalidParameter("plant", type(plant).__name__, "a plant that replays a log (with a 'finished' flag)")
    if not speed >= 0.0:
        raise InvalidParameter("speed", speed, "recorded seconds per wall second >= 0 (0: as fast as possible)")
    boom = preview.boom
    summary = ReplaySummary()
    trace: list[np.ndarray] = []
    ends: list[SensorSample] = []  # the first and the last sample shown

    def draw(sample: SensorSample, _: Command) -> None:
        ends[:] = [ends[0] if ends else sample, sample]
        q = np.asarray(sample.q, dtype=float)
        trace.append(boom.tool_position(q))
        if sample.fault is not None and sample.fault not in summary.faults:
            summary.faults.append(sample.fault)
        if sample.hammer_on:
            summary.hammer_on_s += plant.control_period
        if summary.cycles % draw_every == 0:
            preview.set_q(q)
            if len(trace) >= 2:
                preview.show_path("tool", np.array(trace))
        if on_sample is not None:
            on_sample(sample)
        summary.cycles += 1

    result = run_loop(
        plant, NeutralController(), max_cycles, stop=lambda sample: bool(getattr(plant, "finished", True)),
        record=False, on_cycle=draw, pacer=Pacer(speed) if speed > 0.0 else None,
    )
    if result.error is not None and not isinstance(result.error, PlantError):
        result.raise_error()  # a PlantError is the log's end: what was read is shown
    if ends:
        first, last = ends
        preview.set_q(np.asarray(last.q, dtype=float))
        if len(trace) >= 2:
            preview.show_path("tool", np.array(trace))
        summary.duration_s = float(last.time - first.time)
    summary.tool_trace = np.array(trace) if trace else np.zeros((0, 3))
    return summary
