"""The operator session without a browser: faults go to the safe hold, stop is always reachable.

The machine is the real sequence on the simulator; faults are injected into the sequence's
cycle (a model error, then a crash of the control loop itself).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest

from breaker import load_boom
from breaker.errors import ModelError, SessionError
from breaker.model import boom_names, default_site
from breaker.plants.sim import Simulator
from breaker.signals import Command, SensorSample
from breaker.web import Session
from breaker.web.operator import SequenceOperator, simulated_machine


class Injected(SequenceOperator):
    """The real sequence, with a fault raised from its cycle once ``when`` says so."""

    def __init__(self, base: SequenceOperator, when: Callable[[SequenceOperator], bool], error: Exception):
        super().__init__(base.sequence, base.sim, base.rock_of)
        self.when = when
        self.error = error

    def step(self, sample: SensorSample) -> Command:
        if self.when(self):
            raise self.error
        return super().step(sample)


def _until(cond: Callable[[], bool], timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("condition not met in time")
        time.sleep(0.01)


def _machine(name: str) -> tuple[Simulator, SequenceOperator]:
    """The simulator with no rocks (the faults here come before any contact) and the sequence."""
    return simulated_machine(load_boom(name), default_site(name), cells=())


@pytest.mark.parametrize("name", boom_names())
def test_a_fault_in_the_cycle_goes_to_the_safe_hold(name: str) -> None:
    sim, base = _machine(name)
    site = base.sequence.site
    cell = next(n for n, why in base.reachability().items() if why is None)
    backend = Injected(base, lambda op: op.phase == "move_above", ModelError("joint", 1.0, "injected"))
    with Session(sim, backend, site, speed=0.0) as session:
        session.request_start(cell)
        _until(lambda: session.status()["hold"])
        t_fault = sim.truth.time
        _until(lambda: sim.truth.time > t_fault + 1.0)
        status = session.status()
        assert status["fault"] is not None and "injected" in status["fault"]
        kinds = [(e.kind, e.text) for e in session.events()]
        assert any(k == "fault" and "injected" in t for k, t in kinds)
        command = sim.last_command
        assert not command.enable and not command.hammer_on and not np.any(command.spool)
        assert not sim.truth.hammer_on
        # stop is still accepted in the hold
        session.request_stop("again")
    assert sim.closed


def test_a_crashed_loop_leaves_the_plant_safe_and_stop_still_works() -> None:
    sim, base = _machine("x88_540r")
    site = base.sequence.site
    cell = next(n for n, why in base.reachability().items() if why is None)
    backend = Injected(base, lambda op: op.phase == "move_above", RuntimeError("bug in a controller"))
    session = Session(sim, backend, site, speed=0.0)
    session.start_loop()
    try:
        session.request_start(cell)
        _until(lambda: not session.alive)
        status = session.status()
        assert "control loop failed: bug in a controller" in (status["fault"] or "")
        assert not status["alive"]
        assert not sim.last_command.enable
        session.request_stop("operator stop")  # never refused, even with no loop
        assert not sim.last_command.enable
        with pytest.raises(SessionError, match="not running"):
            session.request_start(cell)
    finally:
        session.close()
        session.close()
    assert sim.closed


def test_bad_requests_are_refused_with_the_reason() -> None:
    sim, base = _machine("mc_compact")
    site = base.sequence.site
    with pytest.raises(SessionError, match="speed must be"):
        Session(sim, base, site, speed=-1.0)
    bad = [n for n, why in base.reachability().items() if why is not None]
    with Session(sim, base, site, speed=0.0) as session:
        with pytest.raises(SessionError, match="no cell 99"):
            session.request_start(99)
        if bad:
            with pytest.raises(SessionError, match=f"cell {bad[0]} is unreachable"):
                session.request_start(bad[0])
        cells = session.cells()
        assert len(cells) == site.rows * site.columns
        assert all((c["reason"] is None) == c["reachable"] for c in cells)
        for c in cells:
            np.testing.assert_allclose(c["center_m"], site.cell_center(c["number"]))
