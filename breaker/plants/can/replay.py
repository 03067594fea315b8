"""A recorded CAN run played back as a plant, for offline runs of the estimator and the sequence.

:class:`LogReplayPlant` reads a traffic log (any python-can format) and feeds its frames, cycle
by cycle, through the same :class:`~breaker.plants.can.watchdog.Watchdog` the live driver used,
so a controller stepped on it sees exactly the samples (values, times, faults) it saw live.
Cycles are cut where the live driver cut them: a cycle's sample holds the frames received
after its SYNC and before the controller's command; frames between the command and the next
SYNC count for the next cycle. The commands the controller writes now are kept beside the
commands recorded in the log, so a replay can prove it reproduces the run.
"""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np

from breaker.errors import MalformedFrame, PlantError
from breaker.model import Boom
from breaker.plants.can.config import CanConfig
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.log import read_log
from breaker.plants.can.watchdog import Watchdog
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample


class LogReplayPlant(Plant):
    """A recorded run as a plant.

    Args:
        boom: The boom model.
        path: The traffic log (``.blf``, ``.asc``, ``.log`` ...).
        database: The message database; the one the boom's URDF names when None.
        config: The watchdog settings of the live run.

    Attributes:
        recorded: The commands of the log, one per cycle (the last one sent in each cycle).
        written: The commands written to this plant, one per cycle.

    Raises:
        PlantError: The log cannot be read or holds no SYNC.
    """

    def __init__(
        self,
        boom: Boom,
        path: str | Path,
        database: CanDatabase | None = None,
        config: CanConfig | None = None,
    ):
        self.database = database or CanDatabase.for_boom(boom)
        super().__init__(boom, self.database.period)
        self.config = config or CanConfig()
        self.frames: list[can.Message] = list(read_log(path))
        self.watchdog = Watchdog(self.database, self.config)
        self.recorded: list[Command] = []
        self.written: list[Command] = []
        self._tx = {m.frame_id for m in self.database.transmitted}
        self._sync_id = self.database.sync.frame_id
        self._cmd_id = self.database.command.frame_id
        self._i = 0
        syncs = [i for i, f in enumerate(self.frames) if self._is_tx(f) and f.arbitration_id == self._sync_id]
        if not syncs:
            raise PlantError(f"CAN log {str(path)!r} holds no SYNC frame")
        self._last_sync = syncs[-1]
        self._read_phase()
        self.watchdog.started = True  # as the live driver after its first complete cycle

    @property
    def finished(self) -> bool:
        """Whether the log has no further cycle."""
        return self._i > self._last_sync

    def _is_tx(self, f: can.Message) -> bool:
        return not f.is_extended_id and f.arbitration_id in self._tx

    def _sync(self, f: can.Message) -> None:
        try:
            d = self.database.decode(f.arbitration_id, f.data)
        except MalformedFrame:
            return
        self.watchdog.begin_cycle(int(d.values[self.database.sync_counter_signal]))

    def _read_phase(self) -> None:
        """Consume up to (not including) the next command frame; then judge the cycle."""
        while self._i < len(self.frames):
            f = self.frames[self._i]
            if self._is_tx(f):
                if f.arbitration_id == self._cmd_id and self.watchdog.cycle >= 0:
                    break
                if f.arbitration_id == self._sync_id:
                    self._sync(f)
            else:
                self.watchdog.on_frame(f)
            self._i += 1
        self.watchdog.end_cycle()

    def _command_of(self, f: can.Message) -> Command:
        d = self.database.decode(f.arbitration_id, f.data)
        v = d.values
        enable = v[str(self.database.enable_signal)] == 1
        spool = np.array([v[s] for s in self.database.spool_signals])
        return Command(spool, hammer_on=v[str(self.database.hammer_signal)] == 1, enable=enable)

    # ------------------------------------------------------------ Plant hooks
    def _read(self) -> SensorSample:
        return self.watchdog.sample()

    def _write(self, command: Command) -> None:
        self.written.append(command)

    def _advance(self) -> None:
        last: Command | None = None
        while self._i < len(self.frames):
            f = self.frames[self._i]
            self._i += 1
            if self._is_tx(f):
                if f.arbitration_id == self._cmd_id:
                    last = self._command_of(f)
                    self.watchdog.note_command(last.enable, last.hammer_on)
                elif f.arbitration_id == self._sync_id:
                    self._sync(f)
                    break
            else:
                self.watchdog.on_frame(f)
        else:
            if last is not None:
                self.recorded.append(last)
            raise PlantError("the CAN log has no further cycle")
        if last is not None:
            self.recorded.append(last)
        self._read_phase()
