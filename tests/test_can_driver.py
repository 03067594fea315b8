"""The CAN driver against a virtual boom node on python-can's in-process virtual bus."""

from __future__ import annotations

import itertools
import re
import threading
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from can_support import (  # noqa: F401
    ScriptedPlant,
    SineController,
    channel,
    close_leaked,
    no_open_buses,
    open_buses,
)

import breaker
from breaker.cli import main as cli_main
from breaker.errors import InvalidParameter, PlantError, PlantFault
from breaker.model import boom_names, default_site
from breaker.plants import run_loop
from breaker.plants.can import CanConfig, CanDatabase, CanPlant, VirtualBoomNode, bus_load, read_log
from breaker.plants.can.database import dbc_path
from breaker.plants.sim import Simulator
from breaker.signals import Command

BOOMS = boom_names()


def _lockstep(**kw: object) -> CanConfig:
    return CanConfig(channel=channel(), realtime=False, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", BOOMS)
def test_lockstep_loop_matches_direct_loop(name: str) -> None:
    """Same controller, same plant: over CAN the samples differ only by the frames' quantisation."""
    boom = breaker.load_boom(name)
    # lock-step waits for the answers; a loaded machine can stall the node's thread for longer
    # than the default reply timeout, after which a command would reach the node a cycle late
    cfg = _lockstep(reply_timeout_s=5.0)
    n = 200
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        over_can = run_loop(plant, SineController(boom.nq), n)
        assert plant.fault is None
        assert plant.ignored == {}
    direct = run_loop(ScriptedPlant(boom), SineController(boom.nq), n)
    db = CanDatabase.for_boom(boom)
    count = max(abs(db.message(m).get_signal_by_name(s).scale) for m, s in db.q_signals)
    spool_lsb = abs(db.command.get_signal_by_name(db.spool_signals[0]).scale)
    # each cycle the spool is rounded to half an LSB; joints integrate spool * v_max * dt
    bound = n * 0.5 * spool_lsb * float(np.max(boom.v_max)) * 0.01 + 2 * count
    for a, b in zip(over_can.samples, direct.samples, strict=True):
        assert a.time == pytest.approx(b.time)
        np.testing.assert_allclose(a.q, b.q, atol=bound)
        np.testing.assert_allclose(a.p1, b.p1, atol=0.06e5 + 2e5 * bound)
        np.testing.assert_allclose(a.p2, b.p2, atol=0.06e5 + 2e5 * bound)
        assert a.extra["supply_pressure_pa"] == pytest.approx(b.extra["supply_pressure_pa"], abs=2000)


def test_lockstep_with_the_simulator() -> None:
    boom = breaker.load_boom("x88_540r")
    cfg = _lockstep(reply_timeout_s=5.0)  # see test_lockstep_loop_matches_direct_loop
    n = 150
    with VirtualBoomNode(Simulator(boom, seed=3), config=cfg), CanPlant(boom, cfg) as plant:
        over_can = run_loop(plant, SineController(boom.nq, 0.6), n)
        assert plant.fault is None
    direct = run_loop(Simulator(boom, seed=3), SineController(boom.nq, 0.6), n)
    dq = max(float(np.max(np.abs(a.q - b.q))) for a, b in zip(over_can.samples, direct.samples, strict=True))
    dp = max(float(np.max(np.abs(a.p1 - b.p1))) for a, b in zip(over_can.samples, direct.samples, strict=True))
    assert dq < 1e-3  # rad: a few encoder counts of the simulator's own resolution
    assert dp < 1e5  # Pa: 1 bar, against the 0.1 bar frame resolution and 0.3 bar sensor noise


def test_time_freshness_and_counts() -> None:
    boom = breaker.load_boom("x88_540r")
    cfg = _lockstep()
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg) as node, CanPlant(boom, cfg) as plant:
        for k in range(25):
            s = plant.read()
            assert s.time == pytest.approx(k * plant.control_period)
            plant.write(Command(np.full(4, 0.1)))
            plant.advance()
        fresh = plant.freshness()
        db = plant.database
        for m in db.on_sync:
            assert fresh[m.name].age_cycles == 0
            assert fresh[m.name].timestamp is not None
        assert fresh["Hydraulics"].age_cycles is not None and fresh["Hydraulics"].age_cycles < 10
        assert fresh["HeartbeatValveNode"].age_cycles is not None
        assert fresh["EmcyValveNode"].age_cycles is None  # never sent
        per_signal = plant.signal_freshness()
        for j in boom.joint_names:
            assert per_signal[f"q:{j}"].age_s == 0.0
        for a in boom.actuator_names:
            assert per_signal[f"p1:{a}"].age_cycles == per_signal[f"p2:{a}"].age_cycles == 0
        assert per_signal["extra:supply_pressure_pa"].age_cycles == fresh["Hydraulics"].age_cycles
        assert node.syncs == 26
        assert node.applied.enable and node.applied.spool[0] == pytest.approx(0.1)


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_traffic_log_formats(tmp_path: Path, suffix: str) -> None:
    """Every frame sent and received is in the log; python-can and cantools both read it."""
    boom = breaker.load_boom("x88_540r")
    path = tmp_path / f"run{suffix}"
    cfg = _lockstep(log_path=str(path))
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        run_loop(plant, SineController(boom.nq), 30)
    sent, received = plant.sent, plant.watchdog.frames
    frames = list(read_log(path))
    assert len(frames) == sent + received
    ids = [f.arbitration_id for f in frames]
    assert ids.count(0x080) == 31  # the start-up SYNC and one per advance
    db = cantools.database.load_file(str(plant.database.path))
    for f in frames:
        db.decode_message(f.arbitration_id, bytes(f.data))
    if suffix == ".log":
        # cantools' own log parser (what `cantools decode` uses) reads candump text
        from cantools.logreader import Parser

        with open(path) as fh:
            parsed = [frame for _, frame in Parser(fh).iterlines() if frame is not None]
        assert len(parsed) == len(frames)
        assert [p.frame_id for p in parsed] == ids


def test_realtime_paces_the_cycle(tmp_path: Path) -> None:
    boom = breaker.load_boom("mc_compact")
    # generous staleness: this test is about pacing, on a machine that may be busy
    # and overruns tolerated: the overrun policy is a timing matter (benchmarks/), this test's
    # assertions are about logic
    cfg = CanConfig(channel=channel(), realtime=True, stale_cycles=10, overrun_limit=1000,
                    log_path=str(tmp_path / "rt.asc"))
    n = 30
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        result = run_loop(plant, SineController(boom.nq), n)
        assert plant.fault is None, plant.fault
        sync_id = plant.database.sync.frame_id
    # waits for the cycle, never runs ahead: every cycle answered a SYNC of its own (the wall time
    # is python-can's periodic timer's, which catches up in bursts on a loaded machine)
    assert result.cycles == n
    times = [s.time for s in result.samples]
    assert all(b > a for a, b in itertools.pairwise(times))
    # the controller heartbeat goes out from python-can's periodic task, and is logged too
    ids = [f.arbitration_id for f in read_log(tmp_path / "rt.asc")]
    assert ids.count(sync_id) >= n
    assert ids.count(0x701) >= 2


@pytest.mark.parametrize(
    ("name", "said"),
    [
        # CANopen devices (EDS files): the first SDO of the configuration goes unanswered
        ("x88_540r", r"node ValveNode \(0x10\) does not answer SDO \(object 1000h"),
        # a boom's own DBC: its valve node's EDS is derived from it (urdf/eds_derived.toml)
        ("ql_twin", r"node ValveNode \(0x10\) does not answer SDO \(object 1000h"),
    ],
)
def test_no_node_fails_at_startup_and_closes_the_bus(name: str, said: str) -> None:
    boom = breaker.load_boom(name)
    with pytest.raises(PlantFault, match=said):
        CanPlant(boom, _lockstep(startup_timeout_s=0.1, sdo_timeout_s=0.1))


def test_no_node_without_eds_fails_on_the_first_sync(tmp_path: Path) -> None:
    """A DBC naming no EDS files: no SDO configuration, the first SYNC goes unanswered."""
    boom = breaker.load_boom("ql_twin")
    text = dbc_path(boom).read_text()
    stripped = "\n".join(line for line in text.splitlines() if not line.startswith('BA_ "EdsFile" BU_'))
    (tmp_path / "plain.dbc").write_text(stripped + "\n")
    db = CanDatabase.from_file(tmp_path / "plain.dbc", boom)
    with pytest.raises(PlantFault, match=r"no complete answer to the first SYNC.*Encoder"):
        CanPlant(boom, _lockstep(startup_timeout_s=0.1, sdo_timeout_s=0.1), database=db)


def test_unknown_interface_is_a_plant_error() -> None:
    boom = breaker.load_boom("x88_540r")
    with pytest.raises(PlantError, match=r"cannot open CAN interface 'no_such_iface'"):
        CanPlant(boom, CanConfig(interface="no_such_iface", channel="x"))


def test_close_twice_and_closed_use() -> None:
    boom = breaker.load_boom("x88_540r")
    cfg = _lockstep()
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg) as node:
        plant = CanPlant(boom, cfg)
        plant.close()
        plant.close()
        with pytest.raises(PlantError, match="closed"):
            plant.read()
        node.close()


def test_bad_config_values() -> None:
    with pytest.raises(InvalidParameter, match="stale_cycles"):
        CanConfig(stale_cycles=-1)
    with pytest.raises(InvalidParameter, match="reply_timeout_s"):
        CanConfig(reply_timeout_s=0.0)


def test_cli_can_load(capsys: pytest.CaptureFixture[str]) -> None:
    boom = breaker.load_boom("x88_540r")
    total = bus_load(CanDatabase.for_boom(boom)).total * 100
    assert cli_main(["can-load"]) == 0
    out = capsys.readouterr().out
    assert f"{total:.1f} % of 250 kbit/s" in out
    assert cli_main(["can-load", "mc_compact", "--bitrate", "125000"]) == 1
    assert cli_main(["can-load", "--dbc", "/nonexistent.dbc"]) == 1
    assert "no such file" in capsys.readouterr().err


def test_log_readable_by_python_can_player(tmp_path: Path) -> None:
    """A recorded log replays onto a bus with python-can's MessageSync (what can.player does)."""
    boom = breaker.load_boom("x88_540r")
    path = tmp_path / "run.blf"
    cfg = _lockstep(log_path=str(path))
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg):
        pass
    ch = channel()
    with can.Bus(interface="virtual", channel=ch) as tx, can.Bus(interface="virtual", channel=ch) as rx:
        for msg in can.MessageSync(can.LogReader(str(path)), timestamps=False):
            tx.send(msg)
        got = 0
        while rx.recv(0.0) is not None:
            got += 1
    assert got == len(list(read_log(path)))


def test_cli_sim_node_serves_a_driver(capsys: pytest.CaptureFixture[str]) -> None:
    """`breaker sim-node` on a virtual channel answers a driver in the same process: 20 cycles of
    its simulator, starting from the site's rest pose, one control period apart."""
    ch = channel()
    status: list[int] = []
    th = threading.Thread(
        target=lambda: status.append(cli_main(["sim-node", "--channel", ch, "--duration", "1.5", "--rock", "35",
                                         "--sync-timeout", "100", "--priority", "0"]))
    )
    th.start()
    try:
        boom = breaker.load_boom("x88_540r")
        out = ""
        for _ in range(50):  # bounded in polls: the node announces itself before serving
            out += capsys.readouterr().out
            if "answering SYNC" in out:
                break
            time.sleep(0.02)
        assert "answering SYNC" in out
        with CanPlant(boom, CanConfig(channel=ch, realtime=False, startup_timeout_s=0.5)) as plant:
            result = run_loop(plant, SineController(boom.nq, 0.2), 20)
            assert plant.fault is None
    finally:
        th.join(5.0)
    assert status == [0]
    assert (result.cycles, result.error) == (20, None)
    times = np.array([s.time for s in result.samples])
    np.testing.assert_allclose(np.diff(times), plant.control_period, rtol=0, atol=1e-9)
    # the node's simulator starts at the site's rest pose: the first sample is that pose (encoders)
    np.testing.assert_allclose(result.samples[0].q, default_site("x88_540r").rest_q, rtol=0, atol=2e-3)
    served = re.search(r"sim-node: (\d+) SYNCs served", capsys.readouterr().out)
    assert served is not None and int(served.group(1)) > 20  # the startup SYNC(s) and the 20 cycles


def test_open_bus_guard_sees_a_leak() -> None:
    """The guard behind the autouse fixture notices a bus left open (and closes it)."""
    before = open_buses()
    bus = can.Bus(interface="virtual", channel=channel())
    assert close_leaked(before) == [bus.channel_info]
    assert close_leaked(before) == []
    with can.Bus(interface="virtual", channel=channel()):
        pass
    assert close_leaked(before) == []  # closed by its context manager
