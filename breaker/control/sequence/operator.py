"""The operator's view of the sequence: one protocol for its commands and its state.

:class:`~breaker.control.sequence.BreakingSequence` implements it, and so does the web page's
backend (:class:`breaker.web.operator.SequenceOperator`); the operator session
(:class:`breaker.web.session.Session`) drives anything that does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from breaker.control.sequence.result import TargetResult
from breaker.signals import Command, SensorSample


@runtime_checkable
class Operator(Protocol):
    """The rock-breaking sequence as an operator commands and watches it.

    A controller (``step``) with commands and read-only state. Commands raise a
    :class:`~breaker.errors.BreakerError` when refused (unknown or unreachable cell, in the safe
    hold, ...).
    """

    def step(self, sample: SensorSample, /) -> Command:
        """One control cycle: sensor sample in, valve command out."""
        ...

    def start(self, cell: int, /) -> None:
        """Break the rock on ``cell``: unfold if at rest, above the cell, approach, hammer, return."""
        ...

    def stop(self, reason: str = "operator stop", /) -> None:
        """Go to the safe hold at the next cycle: valves neutral, hammer off."""
        ...

    def resume(self) -> None:
        """Leave the safe hold: back to standby along a joint-space move."""
        ...

    def return_to_rest(self) -> None:
        """Fold to rest once the current target is done (at once from standby or the hold)."""
        ...

    def reachability(self) -> Mapping[int, str | None]:
        """Per cell number: None if the sequence can serve it, else why not."""
        ...

    @property
    def phase(self) -> str:
        """The current phase's name (a :class:`~breaker.control.sequence.Phase`)."""
        ...

    @property
    def target(self) -> int | None:
        """The cell being served, or None."""
        ...

    @property
    def busy(self) -> bool:
        """Whether the boom moves on its own: a target served or queued, or a fold under way."""
        ...

    @property
    def hammer_on(self) -> bool:
        """Whether the sequence commands the hammer on."""
        ...

    @property
    def force_estimate(self) -> np.ndarray:
        """The estimated contact force on the tool (N, base frame: Fz > 0 pushes up), shape (3,)."""
        ...

    @property
    def faults(self) -> Sequence[str]:
        """The faults that sent the sequence to the safe hold, in order."""
        ...

    @property
    def events(self) -> Sequence[tuple[float, str]]:
        """What happened, in order: (time (s), words)."""
        ...

    @property
    def result(self) -> TargetResult | None:
        """The controller's own record of the current or last target."""
        ...

    @property
    def report(self) -> Mapping[str, Any] | None:
        """The last target's report (SI units), if any."""
        ...
