"""Fault injection on the transmit side of a bus: lost, delayed and garbage frames.

:class:`FaultyBus` wraps any python-can bus. Frames sent through it are dropped at random,
delayed, or passed on; every frame actually put on the wire is recorded in :attr:`delivered`, so
a test can compare a traffic log against what really crossed the bus.
"""

from __future__ import annotations

import contextlib
import heapq
import random
import threading
import time
from typing import Any

import can

from breaker.errors import InvalidParameter


class FaultyBus(can.BusABC):
    """A bus whose transmissions suffer the faults set on it.

    Args:
        inner: The real bus (owned: shut down with this one).
        drop_rate: Probability that a frame is lost, in [0, 1].
        delay_s: Every frame is put on the wire this much later (s); order is kept.
        seed: Seed of the random frame loss.

    Attributes:
        delivered: Every frame put on the wire, in order.
        dropped: Every frame lost.
        history: Every frame given to :meth:`send`, in order, and whether it was passed on.
    """

    def __init__(self, inner: can.BusABC, drop_rate: float = 0.0, delay_s: float = 0.0, seed: int = 0, **kwargs: Any):
        if not 0.0 <= drop_rate <= 1.0:
            raise InvalidParameter("drop_rate", drop_rate, "a probability in [0, 1]")
        if not delay_s >= 0.0:
            raise InvalidParameter("delay_s", delay_s, "a delay >= 0 (s)")
        self.inner = inner
        self.drop_rate = float(drop_rate)
        self.delay_s = float(delay_s)
        self.delivered: list[can.Message] = []
        self.dropped: list[can.Message] = []
        self.history: list[tuple[can.Message, bool]] = []
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._queue: list[tuple[float, int, can.Message]] = []
        self._seq = 0
        self._wake = threading.Condition(self._lock)
        self._stop = False
        self._thread: threading.Thread | None = None
        super().__init__(channel=getattr(inner, "channel_info", "faulty"), **kwargs)
        self.channel_info = f"faulty({getattr(inner, 'channel_info', '?')})"

    # ------------------------------------------------------------ python-can hooks
    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send, subject to the faults set."""
        with self._lock:
            if self._rng.random() < self.drop_rate:
                self.dropped.append(msg)
                self.history.append((msg, False))
                return
            self.history.append((msg, True))
            if self.delay_s <= 0.0:
                self._put(msg)
                return
            if self._thread is None:
                self._thread = threading.Thread(target=self._delayed, name="FaultyBus-delay", daemon=True)
                self._thread.start()
            self._seq += 1
            heapq.heappush(self._queue, (time.monotonic() + self.delay_s, self._seq, msg))
            self._wake.notify()

    def _put(self, msg: can.Message) -> None:
        msg.timestamp = time.time()
        self.inner.send(msg)
        self.delivered.append(msg)

    def _delayed(self) -> None:
        with self._lock:
            while not self._stop:
                if not self._queue:
                    self._wake.wait(0.1)
                    continue
                due, _, msg = self._queue[0]
                left = due - time.monotonic()
                if left > 0:
                    self._wake.wait(left)
                    continue
                heapq.heappop(self._queue)
                with contextlib.suppress(can.CanError):
                    self._put(msg)

    def send_garbage(self, frame_id: int, data: bytes) -> None:
        """Put one arbitrary frame on the wire now, bypassing the faults."""
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=frame_id > 0x7FF)
        with self._lock:
            self._put(msg)

    def shutdown(self) -> None:
        """Stop the delay thread and shut the inner bus down."""
        with self._lock:
            self._stop = True
            self._wake.notify_all()
        if self._thread is not None:
            self._thread.join(1.0)
        self.inner.shutdown()
        super().shutdown()
