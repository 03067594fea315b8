"""The operator session: one thread closes the control loop, the web page reads and commands it.

The loop thread is the only one that touches the plant, the sequence and the meshcat preview.
The web server's threads hand it operator requests through a queue and read a status snapshot.
Stop is special: it sets a flag the loop checks before every cycle (and, should the loop have
died, drives the plant's safe state itself), so it is always reachable.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import numpy as np

from breaker.control.sequence import Operator
from breaker.errors import BreakerError, SessionError
from breaker.model import Site
from breaker.plants.loop import run_loop
from breaker.plants.pacing import Pacer
from breaker.plants.plant import Plant
from breaker.runs.autopilot_attempt import attempt_done
from breaker.signals import Command, SensorSample
from breaker.viz import Preview
from breaker.web.live_view import LiveView
from breaker.web.session_attempts import AttemptServing, _Attempt

log = logging.getLogger(__name__)

#: Longest stop reason kept (characters).
MAX_REASON = 200


@dataclass
class Event:
    """Something the operator sees in the history, in order.

    Attributes:
        n: Sequence number (1, 2, ...).
        time: Plant time (s).
        kind: ``"state"``, ``"hammer"``, ``"fault"``, ``"operator"``, ``"report"``.
        text: What happened.
    """

    n: int
    time: float
    kind: str
    text: str


@dataclass
class Status:
    """A snapshot of the session for the page."""

    time: float = 0.0
    state: str = "starting"
    target: int | None = None
    busy: bool = False
    hammer_on: bool = False
    force: list[float] | None = None
    fault: str | None = None
    q: list[float] = field(default_factory=list)
    report: dict[str, Any] | None = None
    cycles: int = 0


class Session(AttemptServing):
    """Runs one sequence against one plant in a background thread, for the operator page.

    A context manager: leaving it stops the loop, drives the plant's safe state and closes the
    plant and the preview.

    Args:
        plant: The plant (simulator now, CAN driver later).
        backend: The sequence in front of it (any :class:`~breaker.control.sequence.Operator`).
        site: The site (grid layout for the page).
        preview: A meshcat preview to update live, or None.
        speed: Plant seconds per wall second (simulator only); 0 runs as fast as the machine
            allows while the boom works and at real time while it is idle.
        viz_period: Wall time between preview updates (s).
    """

    def __init__(
        self,
        plant: Plant,
        backend: Operator,
        site: Site,
        *,
        preview: Preview | None = None,
        speed: float = 1.0,
        viz_period: float = 0.1,
    ):
        if not (speed >= 0.0 and np.isfinite(speed)):
            raise SessionError(f"speed must be a finite number >= 0 (0: as fast as possible), got {speed!r}")
        self.plant = plant
        self.backend = backend
        self.site = site
        self.preview = preview
        self.speed = float(speed)
        self.viz_period = float(viz_period)
        self.boom = plant.boom
        self._requests: queue.Queue[tuple[Callable[[], None], Future[None], str]] = queue.Queue()
        self._stop_flag = threading.Event()
        self._wake = threading.Event()  # ends the pacing sleep early (a stop)
        self._stop_reason = ""
        self._quit = threading.Event()
        self._lock = threading.Lock()
        self._events: list[Event] = []
        self._status = Status()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._hold = False
        self._view: LiveView | None = None
        self._reachability = {int(k): v for k, v in backend.reachability().items()}
        self._attempt: _Attempt | None = None

    # ------------------------------------------------------------------ lifecycle
    def start_loop(self) -> None:
        """Start the control loop thread."""
        if self._thread is not None:
            return
        if self.preview is not None:
            self._view = LiveView(
                self.preview, self.boom, self.backend, min_force_n=0.05 * self.site.feed_force_n,
                on_error=lambda err: self._event(self._status.time, "fault", f"3-D view stopped: {err}"),
            )
        self._thread = threading.Thread(target=self._run, name="breaker-session", daemon=True)
        self._thread.start()

    @property
    def alive(self) -> bool:
        """Whether the loop thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def close(self) -> None:
        """Stop the loop, drive the safe state, close plant and preview. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._quit.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        if self._view is not None:
            self._view.close()
        try:
            if not self.plant.closed:
                self.plant.safe_stop("operator session closed")
                self.plant.close()
        finally:
            if self.preview is not None:
                self.preview.close()

    def __enter__(self) -> Session:
        self.start_loop()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ for the page
    def cells(self) -> list[dict[str, Any]]:
        """The grid cells: number, row, column, centre (m), reachable, reason."""
        out = []
        for n in self.site.cell_numbers():
            reason = self._reachability.get(n, "not reported by the sequence")
            x, y = self.site.cell_center(n)
            out.append(
                {"number": n, "row": n // 10, "column": n % 10, "center_m": [x, y],
                 "reachable": reason is None, "reason": reason}
            )
        return out

    def status(self, since: int = 0) -> dict[str, Any]:
        """The status snapshot plus the events after number ``since``."""
        with self._lock:
            s = self._status
            events = [e for e in self._events if e.n > since]
            force = s.force
            return {
                "time": s.time, "state": s.state, "target": s.target, "busy": s.busy,
                "hammer_on": s.hammer_on, "force": force,
                "force_n": None if force is None else float(force[2]),
                "fault": s.fault, "q": s.q, "report": s.report, "cycles": s.cycles,
                "hold": self._hold, "alive": self.alive,
                "events": [e.__dict__ for e in events],
            }

    def events(self) -> list[Event]:
        """Every event so far, in order."""
        with self._lock:
            return list(self._events)

    def request_start(self, cell: int, timeout: float = 5.0) -> None:
        """Start the sequence on ``cell``.

        Raises:
            SessionError: Unknown or unreachable cell, or the sequence refused (message says why).
        """
        if cell not in self._reachability:
            raise SessionError(f"no cell {cell}; cells are {sorted(self._reachability)}")
        reason = self._reachability[cell]
        if reason is not None:
            raise SessionError(f"cell {cell} is unreachable: {reason}")
        self._call(lambda: self._do_start(cell), f"start on cell {cell}", timeout)

    def request_rest(self, timeout: float = 5.0) -> None:
        """Return to the rest pose.

        Raises:
            SessionError: The sequence refused.
        """
        self._call(self._do_rest, "return to rest", timeout)

    def request_resume(self, timeout: float = 5.0) -> None:
        """Leave the safe hold: the boom returns to standby from where it stands (it moves).

        Raises:
            SessionError: Not in the hold, or the sequence refused.
        """
        self._call(self._do_resume, "resume", timeout)

    def request_stop(self, reason: str = "operator stop") -> None:
        """Safe hold now: valves neutral, hammer off. Never refused, never waits on the loop.

        The reason is kept to its first :data:`MAX_REASON` characters.
        """
        reason = str(reason)[:MAX_REASON]
        self._stop_reason = reason
        self._stop_flag.set()
        self._wake.set()
        if not self.alive and not self.plant.closed:
            self.plant.safe_stop(f"{reason} (control loop not running)")
            self._hold = True

    def _call(self, fn: Callable[[], None], what: str, timeout: float) -> None:
        if not self.alive:
            raise SessionError(f"{what}: the control loop is not running")
        done: Future[None] = Future()
        self._requests.put((fn, done, what))
        try:
            done.result(timeout=timeout)
        except BreakerError as err:
            raise SessionError(f"{what} refused: {err}") from err
        except TimeoutError as err:
            raise SessionError(f"{what}: the control loop did not answer within {timeout} s") from err

    def _do_start(self, cell: int) -> None:
        if self.backend.busy and not self._hold:  # one target at a time: nothing queues unseen
            target = self.backend.target
            doing = f"serving cell {target}" if target is not None else f"moving ({self.backend.phase})"
            raise SessionError(f"busy: the boom is {doing}; wait until it is idle, or STOP")
        self.backend.start(cell)
        self._hold = False
        self._stop_flag.clear()
        if self.preview is not None:
            for n in self.site.cell_numbers():
                if self._reachability.get(n) is None:
                    self.preview.mark_cell(str(n), "selected" if n == cell else "cell")

    def _do_resume(self) -> None:
        if not self._hold:
            raise SessionError("not in the safe hold: nothing to resume")
        self.backend.resume()
        self._hold = False
        self._stop_flag.clear()

    def _do_rest(self) -> None:
        self.backend.return_to_rest()
        self._hold = False
        self._stop_flag.clear()

    # ------------------------------------------------------------------ the loop
    def _event(self, t: float, kind: str, text: str) -> None:
        with self._lock:
            self._events.append(Event(len(self._events) + 1, t, kind, text))
        log.info("%8.2f s %s: %s", t, kind, text)

    def _run(self) -> None:
        """The loop thread: :func:`~breaker.plants.run_loop` until the session closes."""
        cycle = _SessionCycle(self)
        pacer = Pacer(self._pace_speed, sleep=self._pace_sleep)
        result = run_loop(
            self.plant, cycle, stop_event=self._quit, record=False, on_cycle=cycle.after, pacer=pacer
        )
        if result.error is not None:  # the loop died: run_loop left the machine safe
            err = result.error
            log.error("operator session loop failed", exc_info=err)
            with self._lock:
                self._status.fault = f"control loop failed: {err}"
            self._event(self._status.time, "fault", f"control loop failed: {err}")
            self._hold = True

    def _pace_sleep(self, seconds: float) -> None:
        """The pacer's sleep, cut short by a stop: the next cycle holds at once."""
        self._wake.wait(seconds)
        self._wake.clear()

    def _pace_speed(self) -> float:
        """The pacing speed: as configured; "as fast as possible" only while the boom works
        (idle, it runs at real time rather than spin)."""
        busy = self.backend.busy or self._attempt is not None
        return self.speed if (self.speed > 0.0 or (busy and not self._hold)) else 1.0

    def _serve_requests(self, t: float) -> None:
        while True:
            try:
                fn, done, what = self._requests.get_nowait()
            except queue.Empty:
                return
            try:
                fn()
            except BreakerError as err:
                self._event(t, "operator", f"{what} refused: {err}")
                done.set_exception(err)
            else:
                self._event(t, "operator", what)
                done.set_result(None)


class _SessionCycle:
    """The session's side of one control cycle, as the controller and the hook of the loop.

    :meth:`step` (the controller) serves the stop flag and the operator's requests, then asks
    the sequence; a refused cycle or the hold sends only neutral commands. :meth:`after` (the
    hook) turns the cycle into events, the status snapshot and the preview.
    """

    def __init__(self, session: Session):
        self.s = session
        self.neutral = Command.neutral(len(session.boom.actuators))
        self.last_viz = -1e9
        self.last_state: str | None = None
        self.last_hammer = False
        self.last_fault: str | None = None
        self.reported: Mapping[str, Any] | None = None

    def step(self, sample: SensorSample) -> Command:
        """This cycle's command."""
        s = self.s
        if s._stop_flag.is_set() and not s._hold:
            s._stop_flag.clear()
            s.backend.stop(s._stop_reason)
            if s._attempt is not None:
                s._attempt.seq.stop(s._stop_reason)
            s.plant.safe_stop(s._stop_reason)
            s._hold = True
            s._event(sample.time, "operator", f"stop: {s._stop_reason}")
        s._serve_requests(sample.time)
        job = s._attempt
        if job is not None:
            return self._attempt_step(job, sample)
        try:
            # in the hold the sequence still sees every sample (it holds too and stays
            # consistent), but only neutral commands reach the valves
            command = s.backend.step(sample)
            return self.neutral if s._hold else command
        except BreakerError as err:
            reason = f"sequence fault: {err}"
            s.plant.safe_stop(reason)
            s._hold = True
            s._event(sample.time, "fault", reason)
            with s._lock:
                s._status.fault = reason
            return self.neutral

    def _attempt_step(self, job: _Attempt, sample: SensorSample) -> Command:
        """A cycle of an autopilot attempt: its sequence's command, or its end."""
        s = self.s
        if s._hold or job.cycles <= 0 or attempt_done(job.seq):
            s._end_attempt()
            return self.neutral
        job.cycles -= 1
        try:
            return job.seq.step(sample)
        except BreakerError as err:
            reason = f"autopilot sequence fault: {err}"
            s.plant.safe_stop(reason)
            s._hold = True
            s._event(sample.time, "fault", reason)
            s._end_attempt(err)
            return self.neutral

    def after(self, sample: SensorSample, command: Command) -> None:
        """Events, status and preview after the command went out."""
        s = self.s
        job = s._attempt
        if job is not None and job.hook is not None:
            job.hook()
        state = str(s.backend.phase if job is None else job.seq.phase)
        if state != self.last_state:
            s._event(sample.time, "state", state)
            self.last_state = state
        if sample.hammer_on != self.last_hammer:
            s._event(sample.time, "hammer", "on" if sample.hammer_on else "off")
            self.last_hammer = sample.hammer_on
        if sample.fault != self.last_fault:
            if sample.fault is not None:
                s._event(sample.time, "fault", sample.fault)
            self.last_fault = sample.fault
        report = s.backend.report
        if report is not None and report is not self.reported:
            self.reported = report
            keys = [k for k in ("completed", "outcome", "reason") if k in report]
            summary = ", ".join(f"{k}={report[k]}" for k in keys) or f"{len(report)} values"
            s._event(sample.time, "report", summary)
        force = s.backend.force_estimate
        with s._lock:
            st = s._status
            st.time = sample.time
            st.state = state
            st.target = s.backend.target
            st.busy = (s.backend.busy or job is not None) and not s._hold
            st.hammer_on = bool(sample.hammer_on)
            st.force = None if force is None else [float(f) for f in force]
            st.fault = sample.fault or (st.fault if s._hold else None)
            st.q = [float(v) for v in sample.q]
            st.report = None if self.reported is None else _plain(self.reported)
            st.cycles += 1
        now = time.monotonic()
        if s._view is not None and now - self.last_viz >= s.viz_period:
            self.last_viz = now
            s._view.offer(sample.q, force)  # drawn on the view's own thread


def _plain(value: Any) -> Any:
    """JSON-friendly copy: numpy scalars and arrays to Python numbers and lists."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Sequence) and not isinstance(value, str):
        return [_plain(v) for v in value]
    return value
