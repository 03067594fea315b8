"""The valve node takes commands only from the controller that opened its session.

A third party on the bus (a foreign sender, a replayed recording, a second controller) is
refused and logged, and where it could move the boom the node latches its safe state. The
reference is what the valve node applies (``node.applied``: what the spools would do) and its
own account of refused frames, never the controller's view.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import can
import numpy as np
import pytest
from can_support import ScriptedPlant, channel, no_open_buses  # noqa: F401

import breaker
from breaker.model import boom_names
from breaker.plants.can import CanConfig, CanDatabase, CanPlant, VirtualBoomNode, nmt
from breaker.signals import Command

BOOM = breaker.load_boom("x88_540r")
DB = CanDatabase.for_boom(BOOM)
CMD = DB.command
REQ = DB.enable_request
MOVE = Command(np.full(len(BOOM.actuators), 0.3), hammer_on=True, enable=True)


def _command_frame(counter: int, key: int | None, enable: bool = True) -> can.Message:
    values = {s: 0.5 for s in DB.spool_signals}
    values[str(DB.enable_signal)] = 1.0 if enable else 0.0
    values[str(DB.hammer_signal)] = 1.0
    return can.Message(arbitration_id=CMD.frame_id, data=DB.encode(CMD, values, counter, key=key), is_extended_id=False)


def _request_frame(session: int, controller_id: int) -> can.Message:
    assert REQ is not None
    return can.Message(arbitration_id=REQ.frame_id, is_extended_id=False,
                       data=DB.encode(REQ, {"Session": session, "ControllerId": controller_id}))


def _until(cond: Callable[[], bool], polls: int = 200) -> bool:
    """Bounded wait for the node's reception thread (polls of 10 ms)."""
    import time

    for _ in range(polls):
        if cond():
            return True
        time.sleep(0.01)
    return cond()


@contextmanager
def _bus(with_controller: bool = True, boom: breaker.Boom = BOOM, database: CanDatabase = DB,
         ) -> Iterator[tuple[VirtualBoomNode, CanPlant | None, can.BusABC]]:
    ch = channel()
    cfg = CanConfig(channel=ch, realtime=False, reply_timeout_s=0.3)
    attacker = can.Bus(interface="virtual", channel=ch)
    try:
        with VirtualBoomNode(ScriptedPlant(boom), database=database, config=cfg) as node:
            if not with_controller:
                yield node, None, attacker
                return
            with CanPlant(boom, cfg, database=database) as plant:
                yield node, plant, attacker
    finally:
        attacker.shutdown()


def _cycle(plant: CanPlant, command: Command = MOVE, between: Callable[[], None] | None = None) -> None:
    plant.read()
    plant.write(command)
    if between is not None:
        between()
    plant.advance()


def test_without_the_handshake_no_command_moves_the_valves() -> None:
    """A foreign master starts the node and sends commands: no session, nothing applied; a
    session request from another node id latches the safe state."""
    with _bus(with_controller=False) as (node, _, attacker):
        nmt_m = DB.nmt
        assert nmt_m is not None
        attacker.send(can.Message(arbitration_id=nmt_m.frame_id, is_extended_id=False,
                                  data=DB.encode(nmt_m, {"NMTCommand": nmt.START, "NMTNodeId": 0})))
        assert _until(lambda: node.nmt.operational)
        # two cycles: fewer than the command watchdog's limit (refused commands count as missing)
        for k in range(2):
            attacker.send(can.Message(arbitration_id=DB.sync.frame_id, data=bytes([k + 1]), is_extended_id=False))
            attacker.send(_command_frame(k + 1, key=None))
        assert _until(lambda: node.guard.refused["no_session"] == 2 and node.syncs == 2)
        assert not node.applied.enable and not np.any(node.applied.spool) and not node.applied.hammer_on
        assert node.fault is None  # refused, and safe anyway: the valves never moved
        attacker.send(_request_frame(1234, controller_id=5))
        assert _until(lambda: node.fault is not None)
        assert "node id 5" in str(node.fault) and node.guard.session is None
        assert [e["why"] for e in node.events if e["event"] == "refused"] == ["no_session", "foreign_controller_id"]


def test_the_enabled_controller_moves_the_valves() -> None:
    with _bus() as (node, plant, _):
        assert plant is not None
        for _ in range(5):
            _cycle(plant)
        assert node.guard.session == plant.session is not None
        assert node.applied.enable and node.applied.hammer_on
        np.testing.assert_allclose(node.applied.spool, 0.3, atol=5e-4)
        assert node.fault is None and sum(node.guard.refused.values()) == 0


def test_a_frame_of_another_session_latches_the_safe_state() -> None:
    """A foreign sender that does not know the session (or a recording of an earlier one)."""
    with _bus() as (node, plant, attacker):
        assert plant is not None and plant.session is not None
        for _ in range(3):
            _cycle(plant)
        other = plant.session % 0xFFFF + 1
        _cycle(plant, between=lambda: attacker.send(_command_frame(plant._sync_counter & 0x0F, key=other)))
        _cycle(plant)
        assert node.fault is not None and "bad CRC" in node.fault
        assert not node.applied.enable and not node.applied.hammer_on and not np.any(node.applied.spool)
        assert plant.fault is not None  # the node's EMCY reached the controller


def test_a_replayed_frame_of_this_session_is_refused() -> None:
    """A frame of this session with an old alive counter (a replay) is refused, not applied,
    and logged; the controller's own frame of the cycle still is."""
    with _bus() as (node, plant, attacker):
        assert plant is not None
        for _ in range(5):
            _cycle(plant)
        old = (plant._sync_counter - 3) & 0x0F
        _cycle(plant, command=Command(np.zeros(len(BOOM.actuators)), enable=True),
               between=lambda: attacker.send(_command_frame(old, key=plant.session)))
        assert _until(lambda: node.guard.refused["stale_counter"] == 1)
        _cycle(plant)
        assert node.fault is None
        assert any(e["event"] == "refused" and e["why"] == "stale_counter" for e in node.events)


def test_a_second_enabling_sender_latches_the_safe_state() -> None:
    """A second sender that even knows the session and the counter: two enabling commands in
    one SYNC cycle."""
    with _bus() as (node, plant, attacker):
        assert plant is not None
        for _ in range(3):
            _cycle(plant)
        _cycle(plant, between=lambda: attacker.send(_command_frame(plant._sync_counter & 0x0F, key=plant.session)))
        _cycle(plant)
        assert node.fault is not None and "second sender" in node.fault
        assert not node.applied.enable and not node.applied.hammer_on


def test_a_second_session_request_latches_the_safe_state() -> None:
    with _bus() as (node, plant, attacker):
        assert plant is not None and plant.session is not None
        _cycle(plant)
        _cycle(plant, between=lambda: attacker.send(_request_frame(plant.session % 0xFFFF + 1, controller_id=1)))
        _cycle(plant)
        assert node.fault is not None and "while session" in node.fault
        assert not node.applied.enable


@pytest.mark.parametrize("name", boom_names())
def test_every_boom_takes_valve_commands_only_from_its_controller(name: str) -> None:
    """On every shipped boom: a command frame with an old alive counter is refused and not
    applied; a corrupted one (one bit flipped: its CRC fails) and a second enabling sender latch
    the safe state, which the controller hears; an enable request from another node id than
    the controller's is refused with the safe state too. The reference is what the valve node
    applies."""
    boom = breaker.load_boom(name)
    db = CanDatabase.for_boom(boom)
    assert db.enable_request is not None, "every boom's valve node binds its commands to a session"
    n = len(boom.actuators)
    hold = Command(np.zeros(n), enable=True)

    def frame(plant: CanPlant, counter: int, flip: bool = False) -> can.Message:
        values = {s: 0.5 for s in db.spool_signals}
        values[str(db.enable_signal)] = 1.0
        values[str(db.hammer_signal)] = 1.0
        data = bytearray(db.encode(db.command, values, counter, key=plant.session))
        if flip:
            data[0] ^= 0x01
        return can.Message(arbitration_id=db.command.frame_id, data=data, is_extended_id=False)

    def bus() -> Any:
        return _bus(boom=boom, database=db)

    with bus() as (node, plant, attacker):  # an old counter: refused, not applied
        assert plant is not None
        for _ in range(3):
            _cycle(plant, hold)
        old = (plant._sync_counter - 3) & 0x0F
        _cycle(plant, hold, between=lambda: attacker.send(frame(plant, old)))
        assert _until(lambda: node.guard.refused["stale_counter"] == 1)
        _cycle(plant, hold)
        assert node.fault is None and node.applied.enable and not node.applied.hammer_on
        assert not np.any(node.applied.spool)
    for kind in ("corrupted", "second sender"):
        with bus() as (node, plant, attacker):
            assert plant is not None
            for _ in range(3):
                _cycle(plant, hold)
            bad = frame(plant, plant._sync_counter & 0x0F, flip=kind == "corrupted")
            _cycle(plant, hold, between=lambda bad=bad: attacker.send(bad))  # type: ignore[misc]
            _cycle(plant, hold)
            assert node.fault is not None, kind
            assert ("bad CRC" if kind == "corrupted" else "second sender") in node.fault
            assert not node.applied.enable and not node.applied.hammer_on and not np.any(node.applied.spool)
            assert _until(lambda: plant.fault is not None)  # the node's EMCY reached the controller
    with bus() as (node, plant, attacker):  # a session request from another node
        assert plant is not None and db.enable_request is not None
        _cycle(plant, hold)
        roles = {b.role: b.signal for b in db.bindings if b.message == db.enable_request.name}
        other = db.node_ids.get("Controller", 1) % 127 + 1
        req = can.Message(arbitration_id=db.enable_request.frame_id, is_extended_id=False,
                          data=db.encode(db.enable_request, {roles["session"]: 7, roles["controller_id"]: other}))
        _cycle(plant, hold, between=lambda: attacker.send(req))
        _cycle(plant, hold)
        assert node.fault is not None and not node.applied.enable
