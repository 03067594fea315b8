"""The phase table: every phase has one handler, transitions go only where a handler declares,
and the control cycle names no phase of the work itself (adding a phase touches the enum and
the table only)."""

from __future__ import annotations

import inspect
import itertools
import re

import numpy as np
import pytest

from breaker.control.sequence import FREE_MOTION, PHASES, BreakingSequence, Phase, breaking_sequence
from breaker.model import BoomState, load_boom
from breaker.model.site import default_site
from breaker.runs.report import FREE
from breaker.runs.scenario import run_target

BOOM = "mc_compact"


def test_every_phase_has_its_handler() -> None:
    assert set(PHASES) == set(Phase)
    for phase, handler in PHASES.items():
        assert handler.phase is phase
        assert callable(handler.enter) and callable(handler.step)


def test_successors_are_phases_with_handlers_and_everything_is_reachable_from_rest() -> None:
    for handler in PHASES.values():
        assert handler.successors, f"{handler.phase} leads nowhere"
        assert all(isinstance(p, Phase) and p in PHASES for p in handler.successors)
    # breadth-first from rest; the safe hold is entered from any phase (stop, faults)
    seen, todo = {Phase.REST, Phase.HOLD}, [Phase.REST, Phase.HOLD]
    while todo:
        for nxt in PHASES[todo.pop()].successors:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    assert seen == set(Phase)


def test_traits_are_declared_on_the_phases() -> None:
    assert tuple(p for p in Phase if p.free_motion) == FREE_MOTION
    # the report's free motion is the sequence's plus the stop after the break (issue 12)
    assert set(FREE) == {p.value for p in FREE_MOTION} | {Phase.STOP.value}
    assert {p for p in Phase if p.neutral} == {Phase.REST, Phase.HOLD}
    assert Phase("move_above") is Phase.MOVE and Phase.MOVE == "move_above"


def test_the_control_cycle_has_no_if_chain_over_phases() -> None:
    """Only the idle poses and the safe hold are named by the cycle; the work is in the table."""
    source = inspect.getsource(breaking_sequence)
    named = set(re.findall(r"Phase\.([A-Z]+)", source))
    assert named <= {"REST", "STANDBY", "HOLD"}, named


def test_a_run_changes_phase_only_along_declared_transitions() -> None:
    boom, site = load_boom(BOOM), default_site(BOOM)
    run = run_target(boom, site, 34, seed=1)
    # the sequence starts at rest (the boom does) and logs every change of phase as an event
    phases = [Phase.REST] + [Phase(text[len("phase ") :]) for _, text in run.sequence.events if text.startswith("phase ")]
    changes = list(itertools.pairwise(phases))
    assert all(a is not b for a, b in changes)
    logged = [Phase(p) for p in run.sequence.log.phase]
    assert [p for k, p in enumerate(logged) if k == 0 or p is not logged[k - 1]] == phases[1:]
    assert changes, "the run never changed phase"
    for a, b in changes:
        assert b in PHASES[a].successors, (a, b)
    visited = {p for pair in changes for p in pair}
    assert visited == set(Phase) - {Phase.HOLD, Phase.FOLD}


def test_an_undeclared_transition_is_a_fault(monkeypatch: pytest.MonkeyPatch) -> None:
    boom, site = load_boom(BOOM), default_site(BOOM)
    rest = PHASES[Phase.REST]

    class Rogue:
        phase = Phase.REST
        successors = rest.successors

        def enter(self, ctx: object, t: float) -> None:
            pass

        def step(self, ctx: object, t: float, state: BoomState) -> Phase | None:
            return Phase.HAMMER

    monkeypatch.setitem(PHASES, Phase.REST, Rogue())  # type: ignore[arg-type]
    seq = BreakingSequence(boom, site, record=False)
    from breaker.plants.sim import Simulator

    with Simulator(boom, q0=site.rest_q) as sim:
        cmd = seq.step(sim.read())
    assert seq.phase is Phase.HOLD and not cmd.enable and not seq.hammer_on
    assert len(seq.faults) == 1 and "rest led to hammering" in seq.faults[0]
    assert np.all(cmd.spool == 0.0)
