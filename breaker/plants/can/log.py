"""Recording all bus traffic in python-can's log formats, and reading it back.

The writer is chosen by python-can from the file suffix: ``.blf`` (Vector binary), ``.asc``
(Vector ASCII), ``.log`` (candump / can-utils), ``.csv``, ``.trc``, ``.mf4`` where available.
The files open in python-can's own tools (``python -m can.logconvert``, ``can.player``) and in
cantools (``cantools decode urdf/breaker_canopen.dbc`` on candump text).
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Iterator
from pathlib import Path

import can

from breaker.errors import PlantError

log = logging.getLogger(__name__)

#: The clocks a log can be stamped in.
CLOCKS = {
    "bus": "lock-step run: SYNC k at k SYNC periods, each further frame one frame time later",
    "wall": "real-time run: the wall clock (time.time(), s since the epoch)",
}


class TrafficLog(can.Listener):
    """A thread-safe python-can writer for received and sent frames.

    Args:
        path: The log file; the suffix picks the format.

    Raises:
        PlantError: python-can has no writer for the suffix, or the file cannot be opened.
    """

    def __init__(self, path: str | Path, clock: str = "wall", period_s: float | None = None):
        if clock not in CLOCKS:
            raise PlantError(f"CAN log clock {clock!r}: one of {', '.join(CLOCKS)}")
        self.path = str(path)
        self.clock = clock
        try:
            self._writer = can.Logger(self.path)
        except (ValueError, OSError) as err:
            raise PlantError(f"cannot log CAN traffic to {self.path!r}: {err}") from err
        self._lock = threading.Lock()
        self._stopped = False
        self.frames = 0
        try:
            Path(_clock_path(self.path)).write_text(
                json.dumps({"clock": clock, "meaning": CLOCKS[clock], "sync_period_s": period_s}) + "\n",
                encoding="utf-8",
            )
        except OSError as err:
            self._writer.stop()
            raise PlantError(f"cannot write {_clock_path(self.path)!r}: {err}") from err

    def on_message_received(self, msg: can.Message, timestamp: float | None = None) -> None:
        """Write one frame (received, or sent with ``is_rx=False``), at ``timestamp`` when given.

        Bus names (a virtual channel's string) are dropped: the binary formats number channels.
        """
        if timestamp is not None or (msg.channel is not None and not isinstance(msg.channel, int)):
            msg = can.Message(
                timestamp=msg.timestamp if timestamp is None else timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame,
                dlc=msg.dlc,
                data=msg.data,
                is_rx=msg.is_rx,
                check=False,
            )
        with self._lock:
            if self._stopped:
                return
            self._writer.on_message_received(msg)
            self.frames += 1

    def stop(self) -> None:
        """Flush and close the file. Safe to call twice."""
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
            self._writer.stop()


class LogStamps:
    """The time each frame of a run is logged at, in the run's clock (:data:`CLOCKS`).

    ``"wall"``: the frame's own wall-clock stamp, never before the one logged last (a frame
    held back past a later one keeps its place after it). ``"bus"``: SYNC ``k`` (the SYNC of
    cycle ``k - 1`` going out) at ``k`` periods, each further frame one frame's bit time after
    the one before, never past the next SYNC, never backwards.

    Args:
        clock: ``"wall"`` or ``"bus"``.
        period_s: The SYNC period (s).
        frame_s: Bit time of each frame identifier on the wire (s).
        sync_id: The SYNC frame's identifier.

    Attributes:
        bus_time: The bus-time stamp given last (s).
    """

    def __init__(self, clock: str, period_s: float, frame_s: dict[int, float], sync_id: int):
        if clock not in CLOCKS:
            raise PlantError(f"CAN log clock {clock!r}: one of {', '.join(CLOCKS)}")
        self.clock = clock
        self.period_s = period_s
        self.frame_s = frame_s
        self.sync_id = sync_id
        self.bus_time = 0.0
        self._last_wall = 0.0

    def stamp(self, msg: can.Message, cycle: int) -> float:
        """The log time of ``msg`` (s), received or sent in cycle ``cycle``."""
        if self.clock == "wall":
            self._last_wall = max(self._last_wall, float(msg.timestamp))
            return self._last_wall
        if not msg.is_rx and msg.arbitration_id == self.sync_id and not msg.is_extended_id:
            t = (cycle + 1) * self.period_s
        else:
            t = self.bus_time + self.frame_s.get(msg.arbitration_id, 111 / 250_000)
        self.bus_time = max(self.bus_time, min(t, (cycle + 2) * self.period_s - 1e-6))
        return self.bus_time


def _clock_path(path: str) -> str:
    return path + ".json"


def log_clock(path: str | Path) -> str | None:
    """The clock a log of this project was stamped in (``"bus"`` or ``"wall"``, from its side
    file ``<log>.json``), or None for a log without one."""
    try:
        info = json.loads(Path(_clock_path(str(path))).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    clock = info.get("clock") if isinstance(info, dict) else None
    return clock if clock in CLOCKS else None


def read_log(path: str | Path) -> Iterator[can.Message]:
    """The frames of a log file in order, through python-can's ``LogReader``.

    A log that ends early (a truncated or damaged tail, or a BLF file shorter than its header
    says) yields the frames before the damage and logs a warning naming the file.

    Raises:
        PlantError: python-can cannot read the file at all (missing, empty, not a log of its
            suffix); the message names the file.
    """
    name = str(path)
    try:
        if Path(name).is_file() and Path(name).stat().st_size == 0:
            raise PlantError(f"CAN log {name!r} is empty")
        reader = can.LogReader(name)
    except PlantError:
        raise
    except Exception as err:  # python-can raises struct, parse, value and OS errors by format
        raise PlantError(f"cannot read CAN log {name!r}: {_describe(err)}") from err
    frames = 0
    with reader:
        try:
            for msg in reader:
                frames += 1
                yield msg
        except Exception as err:  # a damaged tail: what came before still replays
            log.warning("CAN log %r is damaged after %d frames (%s): replaying those only", name, frames, _describe(err))
            return
        declared = getattr(reader, "file_size", None)
        if isinstance(declared, int) and 0 < Path(name).stat().st_size < declared:
            log.warning(
                "CAN log %r is truncated (%d of %d bytes): replaying its first %d frames",
                name, Path(name).stat().st_size, declared, frames,
            )


def _describe(err: BaseException) -> str:
    text = str(err).strip()
    kind = type(err).__name__ if type(err).__name__ != "error" else f"{type(err).__module__}.error"
    return f"{kind}: {text}" if text else kind
