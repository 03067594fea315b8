"""Run any controller against any plant at the control period."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from breaker.control.controller import Controller
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample


@dataclass
class LoopRecord:
    """What a closed-loop run saw and did, cycle by cycle."""

    samples: list[SensorSample] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)


def run_loop(
    plant: Plant,
    controller: Controller,
    cycles: int,
    *,
    stop: Callable[[SensorSample], bool] | None = None,
    record: bool = True,
    on_cycle: Callable[[SensorSample, Command], None] | None = None,
) -> LoopRecord:
    """Close the loop for at most ``cycles`` control periods.

    Each cycle: read a sample, ask the controller, write the command, advance the plant.

    Args:
        plant: The plant (simulator or machine).
        controller: The controller.
        cycles: Maximum number of control cycles.
        stop: Ends the run early when it returns true for a sample.
        record: Keep every sample and command.
        on_cycle: Called after each cycle (progress bars, live views).
    """
    out = LoopRecord()
    for _ in range(cycles):
        sample = plant.read()
        if stop is not None and stop(sample):
            break
        command = controller.step(sample)
        plant.write(command)
        if record:
            out.samples.append(sample)
            out.commands.append(command)
        if on_cycle is not None:
            on_cycle(sample, command)
        plant.advance()
    return out
