"""Fault injection on the virtual bus: the right fault, the safe state within three cycles, and a
log holding every frame up to the fault."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
from can_support import ScriptedPlant, SineController, channel, no_open_buses  # noqa: F401

import breaker
from breaker.plants.can import (
    CanConfig,
    CanDatabase,
    CanPlant,
    FaultyBus,
    VirtualBoomNode,
    read_log,
)
from breaker.plants.can.node import ERROR_RPDO_TIMEOUT
from breaker.signals import Command

BOOM = breaker.load_boom("x88_540r")
DB = CanDatabase.for_boom(BOOM)


@dataclass
class Run:
    plant: CanPlant
    node: VirtualBoomNode
    node_bus: FaultyBus
    log_path: Path
    inject_cycle: int
    #: Frames the node delivered before the controller listened (its first boot-up heartbeats).
    before_controller: int = 0


def _run(
    tmp_path: Path,
    inject: Callable[[Run], None],
    *,
    at: int = 20,
    cycles: int = 40,
    realtime: bool = False,
    reply_timeout_s: float = 0.3,  # s; generous: a loaded machine delays the node thread past 50 ms
    drop_rate: float = 0.0,
    seed: int = 0,
    hammer: bool = True,
    skip_write: Callable[[int], bool] | None = None,
    overrun_limit: int = 3,
) -> Run:
    """Run a loop whose controller asks for motion and the hammer; inject a fault at cycle ``at``."""
    ch = channel()
    log_path = tmp_path / "run.blf"
    cfg = CanConfig(channel=ch, realtime=realtime, reply_timeout_s=reply_timeout_s, log_path=str(log_path),
                    overrun_limit=overrun_limit)
    # the loss starts once the controller has configured the nodes (SDO) and they answer SYNC
    node_bus = FaultyBus(can.Bus(interface="virtual", channel=ch), drop_rate=0.0, seed=seed)
    ctrl = SineController(BOOM.nq, 0.3)
    with VirtualBoomNode(ScriptedPlant(BOOM), database=DB, config=cfg, bus=node_bus) as node:
        try:
            unheard = len(node_bus.delivered)
            with CanPlant(BOOM, cfg, database=DB) as plant:
                node_bus.drop_rate = drop_rate
                run = Run(plant, node, node_bus, log_path, at, unheard)
                for k in range(cycles):
                    if k == at:
                        inject(run)
                    fc = plant.watchdog.fault_cycle
                    if fc is not None and plant.watchdog.cycle > fc + 5:
                        break  # the safe state has been held for five cycles
                    s = plant.read()
                    cmd = ctrl.step(s)
                    if skip_write is None or not skip_write(k):
                        plant.write(Command(cmd.spool, hammer_on=hammer, enable=True))
                    plant.advance()
        finally:
            node_bus.shutdown()
    return run


def _check_safe_and_logged(run: Run, within: int = 3) -> None:
    wd = run.plant.watchdog
    assert wd.fault is not None
    assert wd.fault_cycle is not None
    assert wd.fault_cycle - run.inject_cycle <= within, (wd.fault_cycle, run.inject_cycle, wd.fault)
    frames = list(read_log(run.log_path))
    cmd = DB.command
    after = [f for f in frames if f.arbitration_id == cmd.frame_id and not f.is_rx and f.timestamp >= (wd.fault_log_time or 0)]
    assert after, "no command was sent after the fault"
    for f in after:
        v = DB.decode(f.arbitration_id, f.data).values
        assert v[str(DB.enable_signal)] == 0 and v[str(DB.hammer_signal)] == 0
        assert all(v[s] == 0 for s in DB.spool_signals)
    if not run.node.closed:  # a live node has applied the neutral command
        assert not run.node.applied.enable and not run.node.applied.hammer_on
    assert wd.sample().fault == wd.fault
    # every frame the node put on the wire before the fault is in the log, in order
    rx = [(f.arbitration_id, bytes(f.data)) for f in frames if f.is_rx]
    sent = [
        (m.arbitration_id, bytes(m.data))
        for m in run.node_bus.delivered[run.before_controller:]
        if m.timestamp < (wd.fault_time or 0)
    ]
    assert sent, "nothing was delivered before the fault"
    it = iter(rx)
    assert all(any(x == y for y in it) for x in sent), "the log misses frames delivered before the fault"


def test_killed_node(tmp_path: Path) -> None:
    run = _run(tmp_path, lambda r: r.node.kill())
    assert "missing for 3 cycles (limit 2)" in str(run.plant.fault)
    _check_safe_and_logged(run)


def test_stuck_encoder(tmp_path: Path) -> None:
    run = _run(tmp_path, lambda r: r.node.frozen.add("EncoderLiftPosition"))
    assert "EncoderLiftPosition (0x1A2): alive counter stopped" in str(run.plant.fault)
    _check_safe_and_logged(run)


def test_pressure_sensor_offset(tmp_path: Path) -> None:
    # the rod side of the lift cylinder sits near tank pressure: a -10 bar offset reads below the
    # -5 bar a 4..20 mA sensor can deliver while healthy
    run = _run(tmp_path, lambda r: r.node.offsets.update({"ChamberPressures1.PressureBLift": -10e5}))
    assert "ChamberPressures1.PressureBLift" in str(run.plant.fault)
    assert "outside the plausible range" in str(run.plant.fault)
    _check_safe_and_logged(run, within=1)


def test_encoder_jump(tmp_path: Path) -> None:
    run = _run(tmp_path, lambda r: r.node.offsets.update({"EncoderTiltPosition.Position": 0.05}))
    assert "encoder of joint 'tilt' jumped" in str(run.plant.fault)
    _check_safe_and_logged(run, within=1)


def test_garbage_frames_are_counted_not_fatal(tmp_path: Path) -> None:
    rng = random.Random(1)

    def garbage(r: Run) -> None:
        for _ in range(50):
            r.node_bus.send_garbage(rng.choice([0x123, 0x7FF, 0x1FFFFFFF]), bytes(rng.getrandbits(8) for _ in range(8)))
        for _ in range(DB_CFG_LIMIT):  # a few on a known identifier, wrong length: tolerated
            r.node_bus.send_garbage(0x1A1, b"\x00\x01")
        r.node_bus.inner.send(can.Message(is_error_frame=True, arbitration_id=0, is_extended_id=False))

    run = _run(tmp_path, garbage)
    assert run.plant.fault is None
    ig = run.plant.ignored
    assert ig["unknown_id"] == 50 and ig["length"] == DB_CFG_LIMIT and ig["error_frame"] == 1


DB_CFG_LIMIT = CanConfig().malformed_limit


def test_garbage_under_a_sensor_identifier_fails_the_crc(tmp_path: Path) -> None:
    def garbage(r: Run) -> None:
        data = bytes([0x12, 0x34, 0x56, 0x00, 0x00])
        assert not DB.decode(0x1A3, data).crc_ok
        r.node_bus.send_garbage(0x1A3, data)

    run = _run(tmp_path, garbage)
    assert "EncoderTiltPosition (0x1A3): bad CRC" in str(run.plant.fault)
    _check_safe_and_logged(run, within=1)


def test_emergency_message(tmp_path: Path) -> None:
    emcy = DB.message("EmcyEncoderBreaker")

    def send(r: Run) -> None:
        r.node_bus.send_garbage(emcy.frame_id, DB.encode(emcy, {"EmcyErrorCode": 0x7305, "ErrorRegister": 1}))

    run = _run(tmp_path, send)
    assert "EmcyEncoderBreaker (0x0A4): emergency, error code 0x7305" in str(run.plant.fault)
    _check_safe_and_logged(run, within=1)


def test_lost_heartbeat(tmp_path: Path) -> None:
    run = _run(tmp_path, lambda r: r.node.silent.add("HeartbeatEncoderTilt"), at=5, cycles=60)
    assert "HeartbeatEncoderTilt (0x723): heartbeat lost" in str(run.plant.fault)
    # the consumer time is 300 ms: the last heartbeat came at the latest in cycle 0 (every 10th)
    assert run.plant.watchdog.fault_cycle == 31


def test_controller_silence_trips_the_node(tmp_path: Path) -> None:
    """The valve node's own watchdog: no command for three cycles -> neutral, error code reported."""
    run = _run(tmp_path, lambda r: None, skip_write=lambda k: 20 <= k < 30)
    assert run.node.fault is not None and "missing" in run.node.fault
    assert run.node.error_code == ERROR_RPDO_TIMEOUT
    assert f"error code 0x{ERROR_RPDO_TIMEOUT:04X}" in str(run.plant.fault)
    _check_safe_and_logged(run, within=5)  # three silent cycles at the node, its status one later


def test_delayed_frames_in_real_time(tmp_path: Path) -> None:
    def delay(r: Run) -> None:
        r.node_bus.delay_s = 0.05

    # the overrun policy is not this test's subject (test_can_driver holds it): under load it
    # would latch first. A run whose answers came late under load before the delay (a fault
    # before the injection, rightly latched) says nothing about the delay: it is run again.
    for _ in range(3):
        run = _run(tmp_path, delay, realtime=True, cycles=30, reply_timeout_s=0.5, overrun_limit=1000)
        if (run.plant.watchdog.fault_cycle or 0) >= run.inject_cycle:
            break
    assert (run.plant.watchdog.fault_cycle or 0) >= run.inject_cycle, run.plant.fault  # nothing before the delay
    assert "(limit 2)" in str(run.plant.fault)
    _check_safe_and_logged(run)


def _expected_first_loss_fault(bus: FaultyBus, stale: int) -> int | None:
    """From the injector's own record: the first cycle in which some frame due on SYNC has been
    lost more than ``stale`` times in a row. The node answers every SYNC once, so the i-th frame
    of an identifier answers the SYNC of cycle i."""
    on_sync = {m.frame_id for m in DB.on_sync}
    per_id: dict[int, list[bool]] = {i: [] for i in on_sync}
    for m, ok in bus.history:
        if m.arbitration_id in on_sync:
            per_id[m.arbitration_id].append(ok)
    first = None
    for flags in per_id.values():
        lost = 0
        for cycle, ok in enumerate(flags):
            lost = 0 if ok else lost + 1
            if lost > stale:
                first = cycle if first is None else min(first, cycle)
                break
    return first


def test_random_frame_loss(tmp_path: Path) -> None:
    """10 % of the node's frames lost: tolerated until a frame due on SYNC is lost three times in a
    row; then exactly that cycle latches the fault. (Seed 1 first loses one three times in a row
    in cycle 223, the loss starting after the SDO configuration; before that about half of all
    cycles lose a frame.)"""
    # the wait bounds a lost frame's cycle; 0.2 s so that a live node's answer delayed by load
    # (seen at load 30 with 0.05 s) still counts in its own cycle, as the expected fault assumes
    run = _run(tmp_path, lambda r: None, at=0, cycles=300, drop_rate=0.1, seed=1, reply_timeout_s=0.2)
    bus = run.node_bus
    assert 0.07 < len(bus.dropped) / (len(bus.dropped) + len(bus.delivered)) < 0.13
    expected = _expected_first_loss_fault(bus, stale=run.plant.config.stale_cycles)
    wd = run.plant.watchdog
    assert expected is not None  # this seed does lose a frame three times in a row
    assert wd.fault is not None and "missing for 3 cycles (limit 2)" in wd.fault
    assert wd.fault_cycle == expected  # not a cycle earlier: one or two losses are tolerated
    run.inject_cycle = expected
    _check_safe_and_logged(run, within=0)


def test_hammer_request_is_dropped_in_the_safe_state(tmp_path: Path) -> None:
    run = _run(tmp_path, lambda r: r.node.kill(), hammer=True)
    frames = list(read_log(run.log_path))
    cmds = [DB.decode(f.arbitration_id, f.data).values for f in frames if f.arbitration_id == DB.command.frame_id]
    assert any(v[str(DB.hammer_signal)] == 1 for v in cmds)  # the controller did ask
    tail = cmds[-5:]
    assert all(v[str(DB.hammer_signal)] == 0 for v in tail)


def test_hammer_running_uncommanded(tmp_path: Path) -> None:
    """The valve node reports the hammer on although the controller never asked: a fault."""
    run = _run(tmp_path, lambda r: r.node.offsets.update({"ValveStatus.HammerOnActual": 1.0}), hammer=False)
    assert "ValveStatus: hammer valve reports on although not commanded" in str(run.plant.fault)
    _check_safe_and_logged(run, within=1)


def test_hammer_feedback_when_commanded_is_healthy(tmp_path: Path) -> None:
    run = _run(tmp_path, lambda r: None, hammer=True)
    assert run.plant.fault is None
    assert run.plant.watchdog.sample().hammer_on  # the node's feedback of the commanded hammer


def test_corrupt_command_trips_the_valve_node(tmp_path: Path) -> None:
    """The valve node checks the command's CRC too: a corrupt frame -> its safe state, reported."""
    from breaker.plants.can.node import ERROR_PROTOCOL

    def corrupt(r: Run) -> None:
        frame = bytearray(DB.encode(DB.command, {str(DB.enable_signal): 1, str(DB.hammer_signal): 1}, 0))
        frame[0] ^= 0x40
        r.plant.bus.send(can.Message(arbitration_id=DB.command.frame_id, data=bytes(frame), is_extended_id=False))

    run = _run(tmp_path, corrupt)
    assert str(run.node.fault).startswith("ValveCommand: bad CRC")
    assert run.node.error_code == ERROR_PROTOCOL
    assert f"error code 0x{ERROR_PROTOCOL:04X}" in str(run.plant.fault)
    _check_safe_and_logged(run, within=2)


def test_a_heartbeat_leaving_operational_is_a_fault_and_the_toggle_bit_is_not(tmp_path: Path) -> None:
    """The heartbeat consumer (python-canopen's NMT master per node): a node reporting stopped
    latches the safe state at once, naming node and state; bit 7 (the node-guarding toggle,
    CiA 301) is masked, so an operational heartbeat with it set is healthy."""
    hb = DB.message("HeartbeatEncoderTilt")

    def toggled(r: Run) -> None:
        r.node_bus.send_garbage(hb.frame_id, bytes([0x80 | 5]))

    run = _run(tmp_path, toggled, cycles=30)
    assert run.plant.fault is None
    assert run.plant.watchdog.heartbeat_consumers["HeartbeatEncoderTilt"].state == "OPERATIONAL"

    def stopped(r: Run) -> None:
        r.node_bus.send_garbage(hb.frame_id, bytes([0x80 | 4]))

    run = _run(tmp_path, stopped)
    assert "HeartbeatEncoderTilt (0x723): node in NMT state 4 (stopped)" in str(run.plant.fault)
    _check_safe_and_logged(run, within=1)
