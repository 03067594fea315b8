"""The autopilot's breaking attempts on the plant it is given, and their collision monitor.

An attempt is the breaking sequence closed loop on a plant, from where the boom stands, until
the sequence is back at standby with an outcome (or holds). :class:`PlantExecutor` runs the
attempts one after another on one plant through :func:`~breaker.plants.run_loop`: the
simulator or the CAN driver alike (the :class:`~breaker.plants.Plant` interface the sequence
uses everywhere). The operator page runs them through its session's control loop instead
(:meth:`breaker.web.session.Session.run_attempt`), so the autopilot drives the session's plant.
Any callable with the signature of :meth:`PlantExecutor.__call__` is an executor.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np

from breaker.control.sequence import BreakingSequence, Phase
from breaker.kinematics.collision import CollisionModel
from breaker.plants.loop import run_loop
from breaker.plants.plant import Plant
from breaker.plants.sim import ConvexRock, SimTruth, Simulator
from breaker.runs.autopilot_collision import TravelGuard

#: The one cell of a point site.
POINT_CELL = 11
#: The monitor's distances are exact below this (m); beyond, a lower bound (the broad phase).
MONITOR_CUTOFF_M = 1.0

#: Called with the plant and the sequence before an attempt; may return a per-cycle hook.
AttemptHook = Callable[[Plant, BreakingSequence], Callable[[], None] | None]


class AttemptEnd(NamedTuple):
    """How an attempt ended.

    Attributes:
        duration_s: Plant time the attempt took (s).
        q: The boom's joint positions at its end (rad): the truth on a simulator, else measured.
        truth: The simulator's truth at its end, or None on a plant without one (CAN).
        blank_firing_s: Hammer on touching nothing during the attempt (s) (truth; 0 without).
        grid_impacts: Touches of the grid by the tool during the attempt (truth; 0 without).
    """

    duration_s: float
    q: np.ndarray
    truth: SimTruth | None
    blank_firing_s: float = 0.0
    grid_impacts: int = 0


def attempt_end(plant: Plant, t0: float, before: SimTruth | None) -> AttemptEnd:
    """The end of an attempt that started at plant time ``t0`` (s) with truth ``before``."""
    truth = plant.truth if isinstance(plant, Simulator) else None
    if truth is None or before is None:
        return AttemptEnd(plant.read().time - t0, plant_q(plant), truth)
    blank = truth.blank_firing_time - before.blank_firing_time
    return AttemptEnd(plant.read().time - t0, plant_q(plant), truth, blank, truth.grid_impacts - before.grid_impacts)


class Executor(Protocol):
    """Runs one attempt (see :meth:`PlantExecutor.__call__`), and gives a simulated plant the
    world's new rocks (:meth:`PlantExecutor.set_rocks`)."""

    def set_rocks(self, rocks: list[ConvexRock]) -> None:
        """The world's rocks changed."""
        ...

    def q(self) -> np.ndarray:
        """The boom's joint positions now (rad)."""
        ...

    def __call__(
        self, seq: BreakingSequence, limit_s: float, on_attempt: AttemptHook | None, stop_event: threading.Event | None,
    ) -> AttemptEnd:
        """One attempt of ``seq`` (started on :data:`POINT_CELL`)."""
        ...


def attempt_done(seq: BreakingSequence) -> bool:
    """Whether an attempt is over: the sequence holds, or it is back at standby with an outcome."""
    res = seq.result
    return seq.phase is Phase.HOLD or (
        res is not None and res.outcome is not None and res.standby_at is not None and not seq.busy
    )


def plant_q(plant: Plant) -> np.ndarray:
    """The boom's joint positions now (rad): the truth on a simulator, else the measured ones."""
    return np.asarray(plant.truth.q if isinstance(plant, Simulator) else plant.read().q, float)


class Monitor:
    """The per-cycle hook of an attempt: the travel guard's phase switch, the least distance
    in free travel every ``every`` cycles, and the caller's hook.

    The distance is the truth's when ``truth`` is given (the plant's own boom and the true
    rocks, at the true joints: a simulator), else the guard's estimate (the controller's boom
    and the seen pile) at the measured joints.
    """

    def __init__(self, guard: TravelGuard | None, every: int, user: AttemptHook | None,
                 truth: CollisionModel | None = None):
        self.guard, self.every, self.user = guard, every, user
        self.truth = truth
        self.closest = math.inf
        #: The pair of the least distance (boom shape, obstacle) and the phase it was met in.
        self.closest_at: tuple[str, str, str] | None = None

    def __call__(self, plant: Plant, seq: BreakingSequence) -> Callable[[], None] | None:
        inner = self.user(plant, seq) if self.user is not None else None
        guard = self.guard
        if guard is None:
            return inner
        count = [0]

        def hook() -> None:
            guard.follow(seq)
            if guard.limit.active:
                count[0] += 1
                if count[0] % self.every == 0:
                    model = self.truth if self.truth is not None else guard.model
                    d, pair = model.min_distance(plant_q(plant), cutoff=MONITOR_CUTOFF_M)
                    if d < self.closest:
                        self.closest, self.closest_at = d, (*pair, str(seq.phase))
            if inner is not None:
                inner()

        return hook


class PlantExecutor:
    """The autopilot's attempts, one after another, closed loop on one plant.

    Args:
        plant: The plant (a :class:`~breaker.plants.sim.Simulator` of the pile, or the CAN
            driver); it stays open between attempts: the boom goes on from where it stands.
    """

    def __init__(self, plant: Plant):
        self.plant = plant

    def set_rocks(self, rocks: list[ConvexRock]) -> None:
        """The world changed between attempts (fragments, slides): a simulator gets the new rocks."""
        if isinstance(self.plant, Simulator):
            self.plant.set_rocks(rocks)

    def q(self) -> np.ndarray:
        """The boom's joint positions now (rad) (:func:`plant_q`)."""
        return plant_q(self.plant)

    def __call__(
        self, seq: BreakingSequence, limit_s: float, on_attempt: AttemptHook | None, stop_event: threading.Event | None,
    ) -> AttemptEnd:
        """One attempt of ``seq`` from where the boom stands.

        Raises:
            BreakerError: The loop faulted (the plant was left safe).
        """
        plant = self.plant
        dt = seq.config.dt
        hook = on_attempt(plant, seq) if on_attempt is not None else None
        t0 = plant.read().time
        before = plant.truth if isinstance(plant, Simulator) else None
        seq.start(POINT_CELL)
        result = run_loop(
            plant, seq, round(limit_s / dt), stop=lambda _: attempt_done(seq),
            on_cycle=None if hook is None else (lambda s, c: hook()), record=False, stop_event=stop_event,
        )
        result.raise_error()
        if stop_event is not None and stop_event.is_set():  # STOP: hold where it stands
            seq.stop("operator stop")
            plant.safe_stop("operator stop")
        return attempt_end(plant, t0, before)
