"""One breaking attempt of the autopilot, closed loop on a simulator of the pile, and its monitor."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence

import numpy as np

from breaker.control.sequence import BreakingSequence, Phase
from breaker.model import Boom
from breaker.model.site import Site
from breaker.plants.loop import run_loop
from breaker.plants.sim import ConvexRock, SimConfig, SimTruth, Simulator
from breaker.runs.autopilot_collision import TravelGuard

#: The one cell of a point site.
POINT_CELL = 11
#: The monitor's distances are exact below this (m); beyond, a lower bound (the broad phase).
MONITOR_CUTOFF_M = 1.0


class Monitor:
    """The per-cycle hook of an attempt: the travel guard's phase switch, the true least distance
    in free travel every ``every`` cycles, and the caller's hook."""

    def __init__(self, guard: TravelGuard | None, every: int, user: Callable[[Simulator, BreakingSequence], Callable[[], None] | None] | None):
        self.guard, self.every, self.user = guard, every, user
        self.closest = math.inf

    def __call__(self, sim: Simulator, seq: BreakingSequence) -> Callable[[], None] | None:
        inner = self.user(sim, seq) if self.user is not None else None
        guard = self.guard
        if guard is None:
            return inner
        count = [0]

        def hook() -> None:
            guard.follow(seq)
            if guard.limit.active:
                count[0] += 1
                if count[0] % self.every == 0:
                    d, _ = guard.model.min_distance(sim.truth.q, cutoff=MONITOR_CUTOFF_M)
                    self.closest = min(self.closest, d)
            if inner is not None:
                inner()

        return hook


def attempt(
    plant: Boom, site: Site, seq: BreakingSequence, rocks: Sequence[ConvexRock], q: np.ndarray, seed: int,
    limit_s: float, on_attempt: Callable[[Simulator, BreakingSequence], Callable[[], None] | None] | None,
    own_copy: bool, stop_event: threading.Event | None = None,
) -> SimTruth:
    """One breaking attempt, closed loop on a simulator of the pile, from ``q``; its final truth."""
    dt = seq.config.dt
    # the plant gets a model instance of its own (a shared Pinocchio Data would couple them)
    sim = Simulator(
        Boom(plant.description) if own_copy else plant, SimConfig(grid_top_z=site.grid_top_z_m),
        rocks=rocks, seed=seed, q0=q, control_period=dt,
    )
    hook = on_attempt(sim, seq) if on_attempt is not None else None
    seq.start(POINT_CELL)

    def done(_: object = None) -> bool:
        res = seq.result
        return seq.phase is Phase.HOLD or (
            res is not None and res.outcome is not None and res.standby_at is not None and not seq.busy
        )

    with sim:
        result = run_loop(
            sim, seq, round(limit_s / dt), stop=done, on_cycle=None if hook is None else (lambda s, c: hook()), record=False,
            stop_event=stop_event,
        )
        result.raise_error()
        if stop_event is not None and stop_event.is_set():  # STOP: hold where it stands
            seq.stop("operator stop")
            sim.safe_stop("operator stop")
        return sim.truth
