"""Recording all bus traffic in python-can's log formats, and reading it back.

The writer is chosen by python-can from the file suffix: ``.blf`` (Vector binary), ``.asc``
(Vector ASCII), ``.log`` (candump / can-utils), ``.csv``, ``.trc``, ``.mf4`` where available.
The files open in python-can's own tools (``python -m can.logconvert``, ``can.player``) and in
cantools (``cantools decode urdf/breaker_canopen.dbc`` on candump text).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import can

from breaker.errors import PlantError


class TrafficLog(can.Listener):
    """A thread-safe python-can writer for received and sent frames.

    Args:
        path: The log file; the suffix picks the format.

    Raises:
        PlantError: python-can has no writer for the suffix, or the file cannot be opened.
    """

    def __init__(self, path: str | Path):
        self.path = str(path)
        try:
            self._writer = can.Logger(self.path)
        except (ValueError, OSError) as err:
            raise PlantError(f"cannot log CAN traffic to {self.path!r}: {err}") from err
        self._lock = threading.Lock()
        self._stopped = False
        self.frames = 0

    def on_message_received(self, msg: can.Message) -> None:
        """Write one frame (received, or sent with ``is_rx=False``).

        Bus names (a virtual channel's string) are dropped: the binary formats number channels.
        """
        if msg.channel is not None and not isinstance(msg.channel, int):
            msg = can.Message(
                timestamp=msg.timestamp,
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


def read_log(path: str | Path) -> Iterator[can.Message]:
    """The frames of a log file in order, through python-can's ``LogReader``.

    Raises:
        PlantError: python-can cannot read the file.
    """
    try:
        reader = can.LogReader(str(path))
    except (ValueError, OSError) as err:
        raise PlantError(f"cannot read CAN log {str(path)!r}: {err}") from err
    with reader:
        yield from reader
