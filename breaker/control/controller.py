"""The controller interface: one step per control cycle, sensor sample in, command out."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from breaker.signals import Command, SensorSample


@runtime_checkable
class Controller(Protocol):
    """Anything with ``step(sample) -> Command`` is a controller."""

    def step(self, sample: SensorSample) -> Command:
        """Compute this cycle's command from the newest sensor sample."""
        ...
