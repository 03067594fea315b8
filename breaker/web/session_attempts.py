"""Autopilot attempts served by the operator session's control loop (a part of :class:`~breaker.web.session.Session`).

The autopilot (:mod:`breaker.runs.autopilot`) drives the session's plant through these: each
attempt's sequence is handed to the loop thread, which runs it in place of the page's sequence
until it is done, holds or runs out of time, under the same STOP as every motion.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from breaker.control.sequence import BreakingSequence, Operator
from breaker.errors import BreakerError, SessionError
from breaker.plants.plant import Plant
from breaker.plants.sim import ConvexRock, SimTruth, Simulator
from breaker.runs.autopilot_attempt import POINT_CELL, AttemptEnd, AttemptHook, attempt_end, plant_q

if TYPE_CHECKING:
    from breaker.runs.autopilot_attempt import Executor


@dataclass
class _Attempt:
    """An autopilot attempt the loop serves in place of the page's sequence."""

    seq: BreakingSequence
    cycles: int
    hook: Callable[[], None] | None
    done: Future[AttemptEnd] = field(default_factory=Future)
    t0: float = 0.0
    before: SimTruth | None = None



#: How long a refused handover waits for the autopilot's stop event to say it was a STOP (s).
STOP_GRACE_S = 1.0


class AttemptServing:
    """The session's autopilot side: an :class:`~breaker.runs.autopilot_attempt.Executor`
    (:meth:`run_attempt`, :meth:`set_rocks`) on the session's plant."""

    plant: Plant
    backend: Operator
    _attempt: _Attempt | None
    _hold: bool
    _stop_flag: threading.Event

    @property
    def alive(self) -> bool:
        """Whether the loop thread runs."""
        raise NotImplementedError

    def request_stop(self, reason: str = "operator stop") -> None:
        """Safe hold now (the session's)."""
        raise NotImplementedError

    def _call(self, fn: Callable[[], None], what: str, timeout: float) -> None:
        raise NotImplementedError

    def executor(self) -> Executor:
        """This session as the autopilot's executor."""
        return _SessionExecutor(self)

    def run_attempt(
        self, seq: BreakingSequence, limit_s: float, on_attempt: AttemptHook | None,
        stop_event: threading.Event | None = None, timeout: float = 30.0,
    ) -> AttemptEnd:
        """An autopilot attempt on this session's plant: the loop runs ``seq`` (started on the
        point cell) in place of the page's sequence until it is done, holds, or ``limit_s`` of
        plant time passed; STOP (the page's, or ``stop_event``) holds it like any motion. The
        page's sequence sees no sample meanwhile. An autopilot executor
        (:class:`~breaker.runs.autopilot_attempt.Executor`, with :meth:`set_rocks`).

        Raises:
            SessionError: The loop is not running, the boom is busy or in the hold (but for a
                STOP of this attempt: then it ends at once, unstarted), or the attempt faulted
                (the loop left the plant safe).
        """
        hook = on_attempt(self.plant, seq) if on_attempt is not None else None
        job = _Attempt(seq, max(1, round(limit_s / seq.config.dt)), hook)
        try:
            self._call(lambda: self._do_attempt(job), "autopilot attempt", timeout)
        except SessionError:
            # a STOP between the approval and the handover: the attempt never starts (the page's
            # STOP holds the session first, then stops the autopilot: its event follows at once)
            if not (self._hold and stop_event is not None and stop_event.wait(STOP_GRACE_S)):
                raise
            return AttemptEnd(0.0, self.plant_q(), None)
        while True:
            try:
                return job.done.result(timeout=0.1)
            except TimeoutError:
                if stop_event is not None and stop_event.is_set() and not self._stop_flag.is_set():
                    self.request_stop("operator stop")
                if not self.alive:
                    raise SessionError("autopilot attempt: the control loop stopped") from None
            except BreakerError as err:
                raise SessionError(f"autopilot attempt: {err}") from err

    def plant_q(self, timeout: float = 30.0) -> np.ndarray:
        """The boom's joint positions now (rad), read in the loop thread."""
        out: list[np.ndarray] = []
        self._call(lambda: out.append(plant_q(self.plant)), "autopilot posture", timeout)
        return out[0]

    def set_rocks(self, rocks: list[ConvexRock], timeout: float = 30.0) -> None:
        """A simulated plant gets the autopilot world's rocks (nothing on another plant)."""
        plant = self.plant
        if isinstance(plant, Simulator):
            self._call(lambda: plant.set_rocks(rocks), "autopilot world update", timeout)

    def _do_attempt(self, job: _Attempt) -> None:
        if self._hold:
            raise SessionError("the boom is in the safe hold: resume first")
        if self.backend.busy or self._attempt is not None:
            raise SessionError("busy: the boom is moving; wait until it is idle, or STOP")
        sample = self.plant.read()
        job.t0 = sample.time
        job.before = self.plant.truth if isinstance(self.plant, Simulator) else None
        job.seq.start(POINT_CELL)
        self._stop_flag.clear()
        self._attempt = job

    def _end_attempt(self, error: BreakerError | None = None) -> None:
        job, self._attempt = self._attempt, None
        if job is None:
            return
        if error is not None:
            job.done.set_exception(error)
        else:
            job.done.set_result(attempt_end(self.plant, job.t0, job.before))



class _SessionExecutor:
    def __init__(self, session: AttemptServing):
        self.session = session

    def set_rocks(self, rocks: list[ConvexRock]) -> None:
        self.session.set_rocks(rocks)

    def q(self) -> np.ndarray:
        return np.asarray(self.session.plant_q(), float)

    def __call__(
        self, seq: BreakingSequence, limit_s: float, on_attempt: AttemptHook | None, stop_event: threading.Event | None,
    ) -> AttemptEnd:
        return self.session.run_attempt(seq, limit_s, on_attempt, stop_event)
