"""The controller and the boom's nodes in two real processes over a real transport.

``breaker can-bus`` (python-can-remote on 127.0.0.1) is the wire; ``breaker sim-node`` plays
the nodes in one process, ``breaker run --can --interface remote`` or ``breaker drive`` is the
controller in another. Killing either brings the other to its safe state within three cycles
(counted in the survivor's own cycles), a restarted node is recovered through NMT, and the two
sides' traffic logs agree frame for frame.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from can_processes import Proc, Procs

from breaker.model import load_boom
from breaker.plants.can import CanDatabase, read_log
from breaker.runs.report import TARGET_KEYS, meets

DB = CanDatabase.for_boom(load_boom("x88_540r"))
TX = {m.frame_id for m in DB.transmitted}
TARGET = 35


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.close()


def _frames(path: Path, controller_sent: bool, rx: bool) -> list[tuple[int, bytes]]:
    """(identifier, data) of the frames of one side in a log, in order."""
    return [
        (f.arbitration_id, bytes(f.data))
        for f in read_log(path)
        if (f.arbitration_id in TX) == controller_sent and f.is_rx == rx
    ]


def _agree(ctrl_log: Path, node_log: Path) -> None:
    """Every frame the controller sent reached the node, in order, and every frame the node
    sent while the controller listened reached the controller, in order."""
    sent = _frames(ctrl_log, controller_sent=True, rx=False)
    heard = _frames(node_log, controller_sent=True, rx=True)
    assert sent and sent == heard
    node_sent = _frames(node_log, controller_sent=False, rx=False)
    ctrl_heard = _frames(ctrl_log, controller_sent=False, rx=True)
    assert ctrl_heard
    n = len(ctrl_heard)
    starts = [i for i, f in enumerate(node_sent) if f == ctrl_heard[0]]
    assert any(node_sent[i:i + n] == ctrl_heard for i in starts), "the controller heard other frames than the node sent"


def test_sequence_over_two_processes_meets_its_target(procs: Procs, tmp_path: Path) -> None:
    procs.bus()
    # lock-step controller: its cycle waits for the answers, not the clock, so the node's
    # SYNC-lost limit is loose here (the kill tests below hold it to 3)
    node = procs.node("node", "--rock", str(TARGET), "--sync-timeout", "1000",
                      "--controller-report", str(tmp_path / "report.json"))
    ctrl = procs.start("ctrl", "run", "--target", str(TARGET), "--can", "--interface", "remote",
                       "--channel", procs.url, "--can-log", str(tmp_path / "ctrl.blf"), "--report",
                       str(tmp_path / "report.json"), "--max-time", "120")
    status = ctrl.finish(900.0)
    node.stop()
    end = node.json_line("; end ")
    assert status == 0, "\n".join(ctrl.lines()[-10:])
    assert end["rocks_broken"] == [True] and end["grid_impacts"] == 0 and end["fault"] is None
    assert end["nmt_state"] == 127  # the controller's clean end: pre-operational, not a lost SYNC
    # the report's metrics, the controller's record joined with the node's truth, against the
    # report's targets (the same run in one process meets every one: test_can_sequence)
    report = end["report"]
    assert "error" not in report, report["error"]
    missed = {k: report[k] for k in TARGET_KEYS if meets(k, report[k]) is not True}
    assert not missed, missed
    assert report["completed"] and report["outcome"] == "broken"
    _agree(tmp_path / "ctrl.blf", tmp_path / "node.blf")


EV = "sim-node event "
DEV = "drive event "


def _drive(procs: Procs, name: str, *extra: str) -> Proc:
    return procs.start(name, "drive", "--interface", "remote", "--channel", procs.url,
                       "--can-log", str(procs.tmp / f"{name}.blf"), *extra)


#: The controller of the kill tests on a loaded machine: overruns tolerated and faults of its own
#: (an answer late under load) recovered, so that the fault judged is the one the kill caused;
#: ended by the test (the cycle budget, 10 min, is only the outer bound).
TOLERANT = ("--cycles", "60000", "--overrun-limit", "100", "--recover")


def _kill_when_held(ctrl: Proc, victim: Proc, timeout_s: float = 120.0) -> int:
    """Kill ``victim`` once the controller holds no fault of its own (under load it may have
    latched one and be recovering it); the number of the controller's output lines before the
    kill, after which the kill's fault is printed."""
    for _ in range(int(timeout_s / 0.05)):
        ev = [e for e in ctrl.events(DEV) if e["event"] in ("fault", "recovered")]
        if not ev or ev[-1]["event"] == "recovered":
            break
        time.sleep(0.05)
    else:
        raise AssertionError("the controller never recovered its own fault:\n" + "\n".join(ctrl.lines()[-30:]))
    after = len(ctrl.lines())
    victim.kill()
    return after


def test_killed_node_gives_the_controller_safe_state_within_three_cycles(procs: Procs) -> None:
    procs.bus()
    node = procs.node()
    ctrl = _drive(procs, "ctrl", *TOLERANT)
    ctrl.wait_for('"started"')
    node.wait_for('"state": "operational"')
    ctrl.wait_for('"cycle": 100')
    after = _kill_when_held(ctrl, node)
    at = max(e["cycle"] for e in ctrl.events(DEV) if e["event"] == "cycle")
    # 300 of the controller's own cycles after the kill (its loop count; bounded in time by START_S)
    _wait_cycles(ctrl, at + 300)
    assert ctrl.stop() == 1  # SIGTERM: the report says the fault, which nothing recovered
    ev = ctrl.events(DEV)
    # the kill's fault: the first after it (one of its own before it was recovered)
    f = ctrl.wait_event(DEV, lambda e: e["event"] == "fault", after=after)
    assert "missing for 3 cycles" in f["reason"], f
    assert f["cycle"] - f["last_complete"] <= 3  # in the controller's own cycles
    assert ev[-1]["event"] != "recovered" and not any(e["event"] == "recovered" and e["cycle"] > f["cycle"] for e in ev)
    _safe_after_emcy(procs.tmp / "ctrl.blf")


def _safe_after_emcy(log: Path) -> None:
    """The controller's command that goes with its last EMCY, and every one after: valves
    disabled, spools neutral, hammer off."""
    frames = [fr for fr in read_log(log) if not fr.is_rx]
    emcy = DB.controller_emcy
    assert emcy is not None
    i = max(i for i, fr in enumerate(frames) if fr.arbitration_id == emcy.frame_id)
    cmds = [fr for fr in frames[:i] if fr.arbitration_id == DB.command.frame_id][-1:]
    cmds += [fr for fr in frames[i:] if fr.arbitration_id == DB.command.frame_id]
    assert len(cmds) >= 2
    for fr in cmds:
        v = DB.decode(fr.arbitration_id, fr.data).values
        assert v[str(DB.enable_signal)] == 0 and v[str(DB.hammer_signal)] == 0
        assert all(v[s] == 0 for s in DB.spool_signals)


def test_killed_controller_gives_the_node_safe_state_within_three_cycles(procs: Procs) -> None:
    """Judged on a kill while the node's valves were enabled (its own word, its ``safe`` event):
    a controller that had disabled them itself (a fault of its own under load) when it was
    killed proves nothing about the node, and the kill is repeated with a fresh pair."""
    procs.bus()
    for attempt in range(3):
        node = procs.node(f"node{attempt}")
        ctrl = _drive(procs, f"ctrl{attempt}", *TOLERANT)
        ctrl.wait_for('"cycle": 100')
        after = len(node.lines())
        ctrl.kill()
        # bounded in the node's own cycles: 10 of its ticks without a SYNC (its limit is 3)
        node.wait_event(EV, lambda e: e["event"] == "clock" and e["ticks_since_sync"] >= 10, after=after)
        node.stop()
        events = node.events(EV)
        last_nmt = max(i for i, e in enumerate(events) if e["event"] in ("boot", "nmt"))
        trips = [e for e in events[last_nmt:] if e["event"] == "safe"]
        if not trips:  # the kill came while the controller was restarting the node through NMT
            state = [e for e in events if e["event"] == "clock"][-1]["state"]
            assert state != "operational", "an operational node without SYNC did not go safe"
            continue
        safe = trips[0]
        if not safe["enabled"]:
            continue
        assert "SYNC lost" in safe["reason"], safe
        assert safe["ticks_since_sync"] <= 3  # the node's own cycles since the last SYNC
        end = node.json_line("; end ")
        assert end["fault"] is not None and end["nmt_state"] == 5
        # one EMCY per trip (its place among the received frames is not asserted: under load a
        # SYNC the bus server still held can be read after the trip)
        frames = list(read_log(procs.tmp / f"node{attempt}.blf"))
        emcy = DB.message("EmcyValveNode").frame_id
        sent = [i for i, f in enumerate(frames) if f.arbitration_id == emcy and not f.is_rx]
        assert len(sent) == sum(e["event"] == "safe" for e in events) >= 1
        # the node's status frames agree: enabled up to the trip's EMCY, disabled after it
        status = DB.message("ValveStatus")
        enabled = [(i, DB.decode(status.frame_id, f.data).values["ValveEnabled"])
                   for i, f in enumerate(frames) if f.arbitration_id == status.frame_id and not f.is_rx]
        assert [v for i, v in enabled if i < sent[-1]][-1] == 1
        assert all(v == 0 for i, v in enabled if i > sent[-1])
        return
    pytest.fail("in 3 kills the controller never held the valves enabled when it was killed")


def test_restarted_node_is_recovered_through_nmt(procs: Procs) -> None:
    procs.bus()
    first = procs.node("node1")
    # bounded by events, not by a cycle budget: a restarted sim-node takes 10-40 s to import on a
    # loaded machine; the controller runs until it has driven the recovered node for 200 of the
    # node's SYNCs. Overruns and the new node's SYNC-lost watchdog are not this test's subject
    # (test_killed_* and test_can_driver hold them): under load they would end the run on
    # another fault than the one under test.
    ctrl = _drive(procs, "ctrl", *TOLERANT)
    ctrl.wait_for('"cycle": 100')
    after = _kill_when_held(ctrl, first)
    second = procs.node("node2", "--sync-timeout", "100")
    start = second.wait_event(EV, lambda e: e["event"] == "nmt" and e["command"] == "start")
    # the node's own word: 200 SYNCs after the controller started it, following it, valves enabled
    second.wait_event(EV, lambda e: e["event"] == "clock" and e["enabled"] and e["sync"] >= start["sync"] + 200,
                      timeout_s=600.0)
    ctrl.stop()
    second.stop()
    # the kill's fault: the first after it (under load the controller may have had its own before)
    fault = ctrl.wait_event(DEV, lambda e: e["event"] == "fault", after=after)
    assert "missing for 3 cycles" in fault["reason"], fault
    assert fault["cycle"] - fault["last_complete"] <= 3  # in the controller's own cycles
    report = ctrl.json_line("drive: report ")
    assert any(f["cycle"] == fault["cycle"] and "recovered" in f for f in report["faults"]), report["faults"]
    commands = [e["command"] for e in second.events(EV) if e["event"] == "nmt"]
    assert commands[:2] == ["reset communication", "start"]


def _wait_cycles(ctrl: Proc, cycle: int, timeout_s: float = 120.0) -> None:
    """Until the controller reports a cycle event at or past ``cycle`` (its plant cycle is at
    least its loop count, so this is a bound from below), bounded by ``timeout_s``."""
    k = (cycle + 99) // 100 * 100
    ctrl.wait_for(f'"event": "cycle", "cycle": {k}}}', timeout_s=timeout_s)
