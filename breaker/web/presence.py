"""Operator presence: while the boom moves, the page must keep saying the operator is there.

The page sends a heartbeat a few times a second. While the session is busy (the boom moves on
its own) and not in the safe hold, a gap longer than the timeout (page closed, network lost,
browser frozen) sends the session to the safe hold, exactly as the STOP button does.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from types import TracebackType

from breaker.errors import InvalidParameter
from breaker.web.autopilot import AutopilotRunner
from breaker.web.session import Session


class Presence:
    """Watches the operator's heartbeats and holds the boom when they stop while it moves.

    A context manager: the watching thread runs inside it; :meth:`close` is safe twice.

    Args:
        session: The session to hold.
        timeout_s: Longest gap between heartbeats while the boom moves (s).
        period_s: How often the watcher looks (s).
        on_lost: Called with the stop reason when presence is lost (the audit log).
        autopilot: An autopilot whose approved attempts count as moving too (stopped with the session).

    Raises:
        InvalidParameter: A time that is not a finite positive number, or a period not shorter
            than the timeout.
    """

    def __init__(
        self,
        session: Session,
        *,
        timeout_s: float = 1.5,
        period_s: float = 0.02,
        on_lost: Callable[[str], None] | None = None,
        autopilot: AutopilotRunner | None = None,
    ):
        if not 0.0 < timeout_s < 3600.0:
            raise InvalidParameter("heartbeat timeout", timeout_s, "0 < timeout < 3600 s")
        if not 0.0 < period_s < timeout_s:
            raise InvalidParameter("presence check period", period_s, f"0 < period < timeout ({timeout_s} s)")
        self.session = session
        self.timeout_s = float(timeout_s)
        self.period_s = float(period_s)
        self.on_lost = on_lost
        self.autopilot = autopilot
        self._last = time.monotonic()
        self._lock = threading.Lock()
        self._quit = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="breaker-presence", daemon=True)
        self._thread.start()
        #: Monotonic time (s) of the last hold presence loss caused, and of the heartbeat before.
        self.lost_at: float | None = None
        self.last_beat_before_loss: float | None = None

    def beat(self) -> None:
        """The operator is there (a heartbeat, or any operator request)."""
        with self._lock:
            self._last = time.monotonic()

    @property
    def since_last_s(self) -> float:
        """Time since the last heartbeat (s)."""
        with self._lock:
            return time.monotonic() - self._last

    def _watch(self) -> None:
        while not self._quit.wait(self.period_s):
            status = self.session.status(since=1 << 62)
            auto = self.autopilot is not None and self.autopilot.moving
            if not auto and (not status["busy"] or status["hold"]):
                continue
            with self._lock:
                last = self._last
            gap = time.monotonic() - last
            if gap > self.timeout_s:
                reason = f"operator presence lost: no heartbeat for {gap:.1f} s (limit {self.timeout_s:g} s)"
                self.session.request_stop(reason)
                if self.autopilot is not None:
                    self.autopilot.stop(reason)
                self.last_beat_before_loss, self.lost_at = last, time.monotonic()
                if self.on_lost is not None:
                    self.on_lost(reason)
                with self._lock:  # one stop per loss: a later start arms it again
                    self._last = time.monotonic()

    def close(self) -> None:
        """Stop watching. Safe to call twice."""
        self._quit.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def __enter__(self) -> Presence:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
