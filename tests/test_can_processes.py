"""The controller and the boom's nodes in two real processes over a real transport.

``breaker can-bus`` (python-can-remote on 127.0.0.1) is the wire; ``breaker sim-node`` plays
the nodes in one process, ``breaker run --can --interface remote`` or ``breaker drive`` is the
controller in another. Killing either brings the other to its safe state within three cycles
(counted in the survivor's own cycles), a restarted node is recovered through NMT, and the two
sides' traffic logs agree frame for frame.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from can_processes import Proc, Procs

from breaker.model import load_boom
from breaker.plants.can import CanDatabase, read_log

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
    node = procs.node("node", "--rock", str(TARGET), "--sync-timeout", "200")
    ctrl = procs.start("ctrl", "run", "--target", str(TARGET), "--can", "--interface", "remote",
                       "--channel", procs.url, "--can-log", str(tmp_path / "ctrl.blf"), "--report",
                       str(tmp_path / "report.json"), "--max-time", "120")
    status = ctrl.finish(900.0)
    node.stop()
    end = node.json_line("; end ")
    assert status == 0, "\n".join(ctrl.lines()[-10:])
    assert end["rocks_broken"] == [True] and end["grid_impacts"] == 0 and end["fault"] is None
    assert end["nmt_state"] == 127  # the controller's clean end: pre-operational, not a lost SYNC
    _agree(tmp_path / "ctrl.blf", tmp_path / "node.blf")


def _drive(procs: Procs, name: str, *extra: str) -> None:
    procs.start(name, "drive", "--interface", "remote", "--channel", procs.url,
                "--can-log", str(procs.tmp / f"{name}.blf"), *extra)


def test_killed_node_gives_the_controller_safe_state_within_three_cycles(procs: Procs) -> None:
    procs.bus()
    node = procs.node()
    _drive(procs, "ctrl", "--cycles", "600")
    ctrl = procs.all[-1]
    ctrl.wait_for('"started"')
    node.wait_for('"state": "operational"')
    ctrl.wait_for('"cycle": 100')
    node.kill()
    fault = ctrl.wait_for('"event": "fault"')
    assert ctrl.finish(120.0) == 1
    ev = ctrl.events("drive event ")
    f = next(e for e in ev if e["event"] == "fault")
    assert "missing for 3 cycles" in f["reason"], fault
    assert f["cycle"] - f["last_complete"] <= 3
    _safe_after_emcy(procs.tmp / "ctrl.blf")


def _safe_after_emcy(log: Path) -> None:
    """The controller's command that goes with its EMCY, and every one after: valves disabled,
    spools neutral, hammer off."""
    frames = [fr for fr in read_log(log) if not fr.is_rx]
    emcy = DB.controller_emcy
    assert emcy is not None
    i = next(i for i, fr in enumerate(frames) if fr.arbitration_id == emcy.frame_id)
    cmds = [fr for fr in frames[:i] if fr.arbitration_id == DB.command.frame_id][-1:]
    cmds += [fr for fr in frames[i:] if fr.arbitration_id == DB.command.frame_id]
    assert len(cmds) >= 2
    for fr in cmds:
        v = DB.decode(fr.arbitration_id, fr.data).values
        assert v[str(DB.enable_signal)] == 0 and v[str(DB.hammer_signal)] == 0
        assert all(v[s] == 0 for s in DB.spool_signals)


def test_killed_controller_gives_the_node_safe_state_within_three_cycles(procs: Procs) -> None:
    procs.bus()
    node = procs.node()
    # this test is about the node: the controller tolerates overruns (a loaded machine) and
    # recovers its own faults, so that it holds the valves enabled when it is killed
    _drive(procs, "ctrl", "--cycles", "3000", "--overrun-limit", "100", "--recover")
    ctrl = procs.all[-1]
    ctrl.wait_for('"cycle": 100')
    ctrl.kill()
    ctrl_events = ctrl.events("drive event ")
    faults = [e for e in ctrl_events if e["event"] in ("fault", "recovered")]
    held = not faults or faults[-1]["event"] == "recovered"
    line = node.wait_for('"event": "safe"', timeout_s=60.0)
    node.stop()
    safe = next(e for e in node.events("sim-node event ") if e["event"] == "safe")
    assert "SYNC lost" in safe["reason"], line
    assert safe["ticks_since_sync"] <= 3  # the node's own cycles since the last SYNC
    end = node.json_line("; end ")
    assert end["fault"] is not None and end["nmt_state"] == 5
    # the node sent its EMCY exactly once, for this trip (its place among the received frames is
    # not asserted: under load a SYNC the bus server still held can be read after the trip)
    frames = list(read_log(procs.tmp / "node.blf"))
    emcy = DB.message("EmcyValveNode").frame_id
    sent = [i for i, f in enumerate(frames) if f.arbitration_id == emcy and not f.is_rx]
    assert len(sent) == 1
    # the node's last status before its EMCY said what the controller last commanded: enabled,
    # unless the controller was in a fault of its own when it was killed (then disabled)
    status = DB.message("ValveStatus")
    last_status = [f for f in frames[:sent[0]] if f.arbitration_id == status.frame_id and not f.is_rx][-1]
    assert DB.decode(status.frame_id, last_status.data).values["ValveEnabled"] == (1 if held else 0), faults


def test_restarted_node_is_recovered_through_nmt(procs: Procs) -> None:
    procs.bus()
    first = procs.node("node1")
    # bounded by events, not by a cycle budget: a restarted sim-node takes 10-40 s to import on a
    # loaded machine; the controller runs until it has driven the recovered node for 200 cycles
    # (60000 cycles, 10 min, only as the outer bound). Overruns and the new node's SYNC-lost
    # watchdog are not this test's subject (test_killed_* and test_can_driver hold them): under
    # load they would end the run on another fault than the one under test.
    _drive(procs, "ctrl", "--cycles", "60000", "--recover", "--overrun-limit", "100")
    ctrl = procs.all[-1]
    ctrl.wait_for('"cycle": 100')
    first.kill()
    ctrl.wait_for('"event": "fault"')
    second = procs.node("node2", "--sync-timeout", "100")
    recovered = ctrl.wait_for('"event": "recovered"')
    at = json.loads(recovered.split("drive event ", 1)[1])["cycle"]
    _wait_cycles(ctrl, at + 200)
    assert ctrl.stop() == 0, "\n".join(ctrl.lines()[-10:])  # SIGTERM: a clean end, the fault recovered
    second.stop()
    ev = ctrl.events("drive event ")
    fault = next(e for e in ev if e["event"] == "fault")
    assert "missing for 3 cycles" in fault["reason"], fault
    assert fault["cycle"] - fault["last_complete"] <= 3  # in the controller's own cycles
    commands = [e["command"] for e in second.events("sim-node event ") if e["event"] == "nmt"]
    assert commands[:2] == ["reset communication", "start"]
    assert second.json_line("; end ")["fault"] is None
    # after the recovery the valves follow the controller again: the new node reports enabled
    status = DB.message("ValveStatus")
    enabled = [DB.decode(status.frame_id, f.data).values["ValveEnabled"]
               for f in read_log(procs.tmp / "node2.blf") if f.arbitration_id == status.frame_id and not f.is_rx]
    assert enabled and enabled[-1] == 1


def _wait_cycles(ctrl: Proc, cycle: int, timeout_s: float = 120.0) -> None:
    """Until the controller reports a cycle event at or past ``cycle`` (its plant cycle is at
    least its loop count, so this is a bound from below), bounded by ``timeout_s``."""
    k = (cycle + 99) // 100 * 100
    ctrl.wait_for(f'"event": "cycle", "cycle": {k}}}', timeout_s=timeout_s)
