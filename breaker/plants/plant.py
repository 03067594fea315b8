"""The plant interface: what the simulator and the CAN driver both implement.

As in python-can, the public methods own the checks and the bookkeeping, and a backend
implements small private hooks (``_read``, ``_write``, ``_advance``, ``_close``).
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from types import TracebackType

import numpy as np

from breaker.errors import InvalidParameter, PlantError
from breaker.model import Boom
from breaker.signals import Command, SensorSample

log = logging.getLogger(__name__)
_minimum, _maximum = np.minimum, np.maximum  # np.clip without its wrapper (finite values: the same)


class Plant(ABC):
    """A boom that can be sensed and commanded once per control period.

    A plant is a context manager; :meth:`close` is safe to call twice.

    Args:
        boom: The boom model (its actuator order defines the command vector).
        control_period: The control period (s).
    """

    def __init__(self, boom: Boom, control_period: float = 0.01):
        if not control_period > 0.0:
            raise InvalidParameter("control_period", control_period, "a positive period (s)")
        self.boom = boom
        self.control_period = float(control_period)
        self._closed = False
        self._last_command = Command.neutral(len(boom.actuators))

    # --------------------------------------------------------------- public API
    @property
    def closed(self) -> bool:
        """Whether the plant has been closed."""
        return self._closed

    @property
    def last_command(self) -> Command:
        """The last command accepted by :meth:`write`."""
        return self._last_command

    def read(self) -> SensorSample:
        """The newest sensor sample.

        Raises:
            PlantError: The plant is closed.
        """
        self._check_open()
        return self._read()

    def write(self, command: Command) -> None:
        """Send one cycle's command. Spools are clipped to [-1, 1].

        Raises:
            PlantError: The plant is closed, or the command has the wrong shape or non-finite
                spool values.
        """
        self._check_open()
        spool = np.asarray(command.spool, dtype=float)
        n = len(self.boom.actuators)
        if spool.shape != (n,):
            raise PlantError(
                f"command spool must have shape ({n},) (one per actuator), got {spool.shape}"
            )
        values = spool.tolist()  # checks on Python floats: a few us less per cycle than numpy's
        if not all(map(math.isfinite, values)):
            raise PlantError(f"command spool must be finite, got {values}")
        clipped = Command(_minimum(_maximum(spool, -1.0), 1.0), bool(command.hammer_on), bool(command.enable))
        self._last_command = clipped
        self._write(clipped)

    def advance(self) -> None:
        """Let one control period pass (the simulator integrates; the machine waits).

        Raises:
            PlantError: The plant is closed.
        """
        self._check_open()
        self._advance()

    def safe_stop(self, reason: str) -> None:
        """Drive the safe state now: valves neutral, hammer off; the reason is logged."""
        log.warning("safe stop: %s", reason)
        if not self._closed:
            self.write(Command.neutral(len(self.boom.actuators)))

    def close(self) -> None:
        """Put the valves in neutral and release resources. Safe to call twice."""
        if self._closed:
            return
        try:
            self.write(Command.neutral(len(self.boom.actuators)))
        finally:
            self._closed = True
            self._close()

    def __enter__(self) -> Plant:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise PlantError(f"{type(self).__name__} is closed")

    # --------------------------------------------------------------- backend hooks
    @abstractmethod
    def _read(self) -> SensorSample:
        """Return the newest sample."""

    @abstractmethod
    def _write(self, command: Command) -> None:
        """Apply a validated, clipped command."""

    @abstractmethod
    def _advance(self) -> None:
        """Let one control period pass."""

    def _close(self) -> None:  # noqa: B027 - optional hook
        """Release resources."""
