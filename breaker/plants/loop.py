"""The closed control loop: any controller against any plant, once per control period.

Every closed-loop run in the project (scenarios, the operator session, identification
experiments, force checks, replays) goes through :func:`run_loop`. One cycle: read a sample,
ask the controller, write its command, call the hook, let the plant advance, wait for the
pacer. A fault in the controller, the plant or the hook ends the run in the safe state (valves
neutral, hammer off) and is returned, with everything recorded up to it.
"""

from __future__ import annotations

import enum
import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from breaker.control.controller import Controller
from breaker.errors import InvalidParameter
from breaker.plants.pacing import Pacer
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample

log = logging.getLogger(__name__)


class StopReason(enum.Enum):
    """Why :func:`run_loop` ended."""

    CYCLES = "cycles"
    """The cycle budget ran out."""
    MAX_TIME = "max_time"
    """The plant's clock passed the time budget."""
    PREDICATE = "predicate"
    """The ``stop`` predicate returned true for a sample."""
    EVENT = "event"
    """The external stop event was set."""
    FAULT = "fault"
    """The controller, the plant or the hook raised (see :attr:`LoopResult.error`)."""


@dataclass
class LoopResult:
    """What a closed-loop run did and why it ended.

    The recordings have one entry per cycle whose command was written (empty without
    recording; ``truths`` only with a ``truth`` source); a sample whose cycle faulted or was
    refused by a stop condition is :attr:`last_sample`.

    Attributes:
        cycles: Cycles run (a sample read and a command written).
        stop: Why the run ended.
        reason: The same in words (the fault's message for a fault).
        error: The exception that ended the run, or None.
        last_sample: The last sample read, including the one a stop predicate refused.
        samples: The sample of every cycle.
        commands: The command written in every cycle.
        truths: The plant's ground truth right after every read.
        overruns: Cycles that ended after their real-time deadline (0 without pacing).
    """

    cycles: int = 0
    stop: StopReason = StopReason.CYCLES
    reason: str = ""
    error: BaseException | None = None
    last_sample: SensorSample | None = None
    samples: list[SensorSample] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)
    truths: list[Any] = field(default_factory=list)
    overruns: int = 0

    def raise_error(self) -> None:
        """Raise the exception that ended the run, if any (callers that want it to propagate)."""
        if self.error is not None:
            raise self.error


class NeutralController:
    """Answers every sample with the neutral command (valves neutral, hammer off).

    The controller of runs that only watch a plant, e.g. one replaying a recorded log.
    """

    def step(self, sample: SensorSample) -> Command:
        """The neutral command for the sample's actuators."""
        return Command.neutral(len(sample.p1))


def run_loop(
    plant: Plant,
    controller: Controller,
    cycles: int | None = None,
    *,
    max_time_s: float | None = None,
    stop: Callable[[SensorSample], bool] | None = None,
    stop_event: threading.Event | None = None,
    record: bool = True,
    truth: Callable[[], Any] | None = None,
    on_cycle: Callable[[SensorSample, Command], None] | None = None,
    pacer: Pacer | None = None,
    safe_at_end: bool = False,
) -> LoopResult:
    """Close the loop until a stop condition holds.

    Stop conditions are checked in this order: the stop event and the cycle budget before a
    sample is read; then, on the sample, the time budget and the ``stop`` predicate (a sample
    they refuse reaches no controller and is not recorded; it is ``last_sample``).

    An exception from the plant, the controller or the hook (a ``BaseException`` such as
    ``KeyboardInterrupt`` too) drives the plant's safe state (a neutral command: valves
    neutral, hammer off) while the plant is open, is logged, and is returned as
    :attr:`LoopResult.error`; an ``Exception`` is not raised (:meth:`LoopResult.raise_error`
    does that for callers that want it), anything else is re-raised after the safe state.

    Args:
        plant: The plant (simulator, CAN driver, log replay).
        controller: Anything with ``step(sample) -> Command``.
        cycles: Maximum number of cycles; None for no limit.
        max_time_s: Stop at the first sample this much plant time (s) after the first one.
        stop: Ends the run when it returns true for a freshly read sample.
        stop_event: Ends the run when set, from any thread (checked before every cycle).
        record: Keep every cycle's sample and command (and truth).
        truth: Called after every read for the plant's ground truth to record, e.g.
            ``lambda: sim.truth`` for the simulator.
        on_cycle: Called with each cycle's sample and command, after the write and before the
            plant advances (live views, status, progress).
        pacer: Real-time pacing against the plant's clock; None runs as fast as possible.
        safe_at_end: Write the neutral command when the run ends, however it ends.

    Raises:
        InvalidParameter: A negative cycle budget or a non-positive time budget.
    """
    if cycles is not None and cycles < 0:
        raise InvalidParameter("cycles", cycles, ">= 0, or None for no limit")
    if max_time_s is not None and not (math.isfinite(max_time_s) and max_time_s > 0.0):
        raise InvalidParameter("max_time_s", max_time_s, "positive and finite (s), or None for no limit")
    out = LoopResult()
    period = plant.control_period
    t_first: float | None = None
    try:
        while True:
            if stop_event is not None and stop_event.is_set():
                out.stop, out.reason = StopReason.EVENT, "stop event set"
                break
            if cycles is not None and out.cycles >= cycles:
                out.stop, out.reason = StopReason.CYCLES, f"{cycles} cycles run"
                break
            sample = plant.read()
            out.last_sample = sample
            if t_first is None:
                t_first = sample.time
                if pacer is not None:
                    pacer.start(sample.time)
            if max_time_s is not None and sample.time - t_first >= max_time_s:
                out.stop, out.reason = StopReason.MAX_TIME, f"{max_time_s} s of plant time run"
                break
            if stop is not None and stop(sample):
                out.stop, out.reason = StopReason.PREDICATE, "stop condition met"
                break
            now = truth() if record and truth is not None else None
            command = controller.step(sample)
            plant.write(command)
            out.cycles += 1
            if record:
                out.samples.append(sample)
                out.commands.append(command)
                if truth is not None:
                    out.truths.append(now)
            if on_cycle is not None:
                on_cycle(sample, command)
            plant.advance()
            if pacer is not None:
                pacer.wait(sample.time + period)
    except BaseException as err:
        out.stop, out.reason, out.error = StopReason.FAULT, f"{type(err).__name__}: {err}", err
        log.error("control loop stopped after %d cycles: %s", out.cycles, out.reason)
        _neutral(plant, f"control loop fault: {out.reason}")
        if not isinstance(err, Exception):
            raise
    finally:
        if pacer is not None:
            out.overruns = pacer.overruns
        if safe_at_end and out.error is None:
            _neutral(plant, None)
    return out


def _neutral(plant: Plant, reason: str | None) -> None:
    """Valves neutral, hammer off, if the plant is open; a failure to do so is logged, not raised."""
    if plant.closed:
        return
    try:
        if reason is None:
            plant.write(Command.neutral(len(plant.boom.actuators)))
        else:
            plant.safe_stop(reason)
    except Exception:
        log.exception("could not write the neutral command to %s", type(plant).__name__)
