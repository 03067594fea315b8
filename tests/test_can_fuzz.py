"""Bounded fuzz of the CAN driver's reception: every latched fault sends the controller's EMCY
and the safe state; garbage under the spool feedback identifier is caught; malformed frames that
repeat under one of the boom's identifiers latch a fault.

Each example is a short lock-step run on the virtual bus (tests/test_can_faults.py's harness)
with one injection at a drawn cycle; the reply timeout is generous so that a loaded machine (the
reception thread starved for a cycle or two) does not turn into a missing-answer fault, and the
fault must come within two cycles of the injection.
"""

from __future__ import annotations

from pathlib import Path

import can
from can_support import no_open_buses  # noqa: F401
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_can_faults import DB, Run, _check_safe_and_logged, _run

from breaker.errors import MalformedFrame
from breaker.plants.can import CanConfig, read_log
from breaker.plants.can.database import NMT_OPERATIONAL

FUZZ = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
SPOOL_FEEDBACK = DB.message("ValveSpoolActual")


def _emcy_sent_once_after_the_fault(run: Run) -> None:
    emcy = DB.controller_emcy
    assert emcy is not None
    wd = run.plant.watchdog
    sent = [f for f in read_log(run.log_path) if f.arbitration_id == emcy.frame_id and not f.is_rx]
    assert len(sent) == 1, f"{len(sent)} controller EMCY frames for fault {wd.fault!r}"
    assert sent[0].timestamp >= (wd.fault_log_time or 0)
    code = next(v for k, v in DB.decode(emcy.frame_id, sent[0].data).values.items() if k != "CRC")
    assert code != 0


def _frame(name: str, values: dict[str, float]) -> can.Message:
    m = DB.message(name)
    return can.Message(arbitration_id=m.frame_id, data=DB.encode(m, values), is_extended_id=False)


@FUZZ
@given(
    kind=st.sampled_from(["bad_crc", "nmt_state", "node_emcy"]),
    at=st.integers(3, 25),
    node=st.sampled_from(range(len(DB.heartbeats))),
    value=st.integers(1, 0xFFFF),
    data=st.binary(min_size=8, max_size=8),
)
def test_reception_thread_faults_send_emcy_and_the_safe_state(
    tmp_path: Path, kind: str, at: int, node: int, value: int, data: bytes
) -> None:
    if kind == "bad_crc":
        target = DB.message("ChamberPressures1")
        assume(not DB.decode(target.frame_id, data).crc_ok)
        msg = can.Message(arbitration_id=target.frame_id, data=data, is_extended_id=False)
        want = "bad CRC"
    elif kind == "nmt_state":
        hb = DB.heartbeats[node]
        state = value & 0x7F
        assume(state != NMT_OPERATIONAL)
        msg = _frame(hb.name, {s.name: state for s in hb.signals})
        want = "NMT state"
    else:
        em = DB.emergencies[node % len(DB.emergencies)]
        code = next(b.signal for b in DB.bindings if b.message == em.name and b.role == "emcy_code")
        msg = _frame(em.name, {code: value})
        want = "emergency"

    def inject(r: Run) -> None:
        r.node_bus.send_garbage(msg.arbitration_id, bytes(msg.data))

    run = _run(tmp_path, inject, at=at, cycles=at + 12, reply_timeout_s=0.3)
    assert want in str(run.plant.fault), run.plant.fault
    _check_safe_and_logged(run, within=2)
    _emcy_sent_once_after_the_fault(run)


@FUZZ
@given(data=st.binary(min_size=8, max_size=8), at=st.integers(3, 25))
def test_garbage_on_the_spool_feedback_is_caught(tmp_path: Path, data: bytes, at: int) -> None:
    assume(not DB.decode(SPOOL_FEEDBACK.frame_id, data).crc_ok)
    # the garbage, then (as a node keeps sending) valid frames: the fault stays latched
    run = _run(
        tmp_path, lambda r: r.node_bus.send_garbage(SPOOL_FEEDBACK.frame_id, data), at=at, cycles=at + 12,
        reply_timeout_s=0.3,
    )
    assert f"0x{SPOOL_FEEDBACK.frame_id:03X}" in str(run.plant.fault) and "CRC" in str(run.plant.fault)
    _check_safe_and_logged(run, within=2)
    _emcy_sent_once_after_the_fault(run)


@FUZZ
@given(
    frame=st.sampled_from([m for m in DB.received if not 0x580 <= m.frame_id < 0x600]),  # SDO: canopen's, not watched
    lengths=st.lists(st.integers(0, 8), min_size=CanConfig().malformed_limit + 1, max_size=8),
    at=st.integers(3, 20),
)
def test_repeated_malformed_frames_on_a_real_id_latch_a_fault(
    tmp_path: Path, frame: object, lengths: list[int], at: int
) -> None:
    m = DB.message(frame.name)
    bad = [n for n in lengths if n != m.length]
    assume(len(bad) > CanConfig().malformed_limit)
    for n in bad:  # really malformed: the database refuses every one
        try:
            DB.decode(m.frame_id, bytes(n))
        except MalformedFrame:
            continue
        raise AssertionError(f"{m.name}: a {n}-byte frame decoded")

    def inject(r: Run) -> None:
        for n in bad:
            r.node_bus.send_garbage(m.frame_id, bytes(range(n)))

    run = _run(tmp_path, inject, at=at, cycles=at + 12, reply_timeout_s=0.3)
    assert "malformed frames" in str(run.plant.fault) and m.name in str(run.plant.fault), run.plant.fault
    _check_safe_and_logged(run, within=2)
    _emcy_sent_once_after_the_fault(run)
