"""One operator protocol: the sequence and the web page's backend both implement it, and the
operator session drives either."""

from __future__ import annotations

import inspect

import pytest

from breaker.control import BreakingSequence, Operator, Phase
from breaker.model import load_boom
from breaker.model.site import default_site
from breaker.web import session as session_module
from breaker.web.operator import SequenceOperator, simulated_machine

BOOM = "mc_compact"

#: What the protocol promises: commands and state.
COMMANDS = {"step", "start", "stop", "resume", "return_to_rest", "reachability"}
STATE = {"phase", "target", "busy", "hammer_on", "force_estimate", "faults", "events", "result", "report"}


def _members(cls: type) -> set[str]:
    return {n for n in dir(cls) if not n.startswith("_")}


def test_the_protocol_is_the_operator_api() -> None:
    assert _members(Operator) >= COMMANDS | STATE
    extra = _members(Operator) - COMMANDS - STATE
    assert not extra, extra


@pytest.fixture(scope="module")
def machine() -> tuple[BreakingSequence, SequenceOperator]:
    sim, op = simulated_machine(load_boom(BOOM), default_site(BOOM), cells=())
    sim.close()
    return op.sequence, op


def test_the_sequence_and_the_web_backend_satisfy_it(machine: tuple[BreakingSequence, SequenceOperator]) -> None:
    seq, op = machine
    assert isinstance(seq, Operator)
    assert isinstance(op, Operator)
    for name in COMMANDS | STATE:
        assert hasattr(seq, name) and hasattr(op, name), name


def test_no_aliases_remain(machine: tuple[BreakingSequence, SequenceOperator]) -> None:
    seq, op = machine
    for obj in (seq, op):
        for alias in ("state", "state_name", "rest"):
            assert not hasattr(obj, alias), alias
    # the session drives the protocol (not a protocol of its own)
    assert "SequenceBackend" not in vars(session_module)
    hints = inspect.signature(session_module.Session).parameters["backend"].annotation
    assert "Operator" in str(hints)


def test_the_backend_passes_the_sequence_state_through(machine: tuple[BreakingSequence, SequenceOperator]) -> None:
    seq, op = machine
    assert op.phase is seq.phase is Phase.REST and op.phase == "rest"
    assert op.busy is seq.busy is False
    assert op.hammer_on is seq.hammer_on is False
    assert op.faults == seq.faults == [] and op.result is seq.result is None
    assert (op.force_estimate == seq.force_estimate).all() and seq.force_estimate.shape == (3,)
    reach_op, reach_seq = op.reachability(), seq.reachability()
    assert set(reach_op) == set(reach_seq) == set(seq.site.cell_numbers())
    assert {c for c, r in reach_op.items() if r is None} == {c for c, r in reach_seq.items() if r is None}
