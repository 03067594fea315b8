"""The boom's nodes as CANopen devices (python-canopen): the simulator's nodes are SDO servers
holding their EDS object dictionaries, the controller checks and configures them by SDO at start
and refuses to start them when one is not what the boom's description says."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import can
import canopen
import cantools
import numpy as np
import pytest
from can_support import ScriptedPlant, channel, no_open_buses  # noqa: F401
from canopen.sdo.exceptions import SdoAbortedError

import breaker
from breaker.errors import NodeMismatch
from breaker.plants.can import CanConfig, CanDatabase, CanPlant, VirtualBoomNode, nmt, read_log
from breaker.signals import Command

BOOM = breaker.load_boom("x88_540r")
ROOT = Path(__file__).resolve().parents[1] / "urdf"
DBC = cantools.database.load_file(str(ROOT / "breaker_canopen.dbc"))


def _cfg(**kw: object) -> CanConfig:
    return CanConfig(channel=channel(), realtime=False, **kw)  # type: ignore[arg-type]


def test_a_fresh_node_is_an_sdo_server_that_canopen_itself_can_read() -> None:
    """An independent client (canopen's own Network on the same virtual bus) reads the identity."""
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as node:
        net = canopen.Network()
        net.connect(interface="virtual", channel=cfg.channel)
        try:
            rn = net.add_node(0x22, str(ROOT / "breaker_encoder.eds"))
            assert rn.sdo[0x1018][2].raw == 0x406  # the CiA 406 product of the EDS
            assert rn.sdo[0x1018][4].raw == 0x22  # the serial number: the node id
            assert rn.sdo[0x1000].raw & 0xFFFF == 406  # CiA 406 device profile
            assert rn.sdo[0x1017].raw == 0  # the EDS default: no heartbeat until configured
        finally:
            net.disconnect()
        assert node.nmt.state == nmt.PRE_OPERATIONAL


def test_the_controller_configures_every_node_as_the_dbc_says(tmp_path: Path) -> None:
    cfg = _cfg(log_path=str(tmp_path / "run.asc"))
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as node, CanPlant(BOOM, cfg) as plant:
        for _ in range(3):
            plant.write(Command.neutral(len(BOOM.actuators)))
            plant.advance()
        assert plant.fault is None
        dev = node.devices
        for m in DBC.messages:
            if m.name.startswith("Heartbeat") and m.senders[0] != "Controller":
                assert dev.value(m.senders[0], 0x1017) == m.cycle_time  # the DBC's period, ms
        assert dev.value("ValveNode", 0x1016, 1) == (1 << 16) | round(cfg.heartbeat_timeout_s * 1e3)
        assert dev.value("EncoderBreaker", 0x2001) == pytest.approx(
            DBC.get_message_by_name("EncoderBreakerPosition").get_signal_by_name("Position").offset, abs=1e-6)
        assert {k: v["serial"] for k, v in plant.devices.identities.items()} == {
            "ValveNode": 0x10, "EncoderSlew": 0x21, "EncoderLift": 0x22, "EncoderTilt": 0x23,
            "EncoderBreaker": 0x24, "AnalogNode": 0x30}
        assert node.nmt.state == nmt.OPERATIONAL
    # the SDO exchange is on the log and every frame of it is a message of the DBC
    frames = list(read_log(tmp_path / "run.asc"))
    sdo = [f for f in frames if 0x580 <= f.arbitration_id < 0x680]
    assert len(sdo) > 100 and all(DBC.get_message_by_frame_id(f.arbitration_id) for f in sdo)


def test_unconfigured_encoders_would_send_wrong_angles() -> None:
    """The zero angle (2001h) is configured per node: before, the DBC decodes q - offset."""
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as node:
        m = DBC.get_message_by_name("EncoderLiftPosition")
        off = m.get_signal_by_name("Position").offset
        sent = node.devices.to_wire(m.frame_id, {"Position": 0.3})
        assert sent["Position"] == pytest.approx(0.3 + off)  # counts from 0 rad, read from -pi


def _other_product(tmp_path: Path) -> CanDatabase:
    for f in ROOT.iterdir():
        if f.suffix in (".dbc", ".eds"):
            shutil.copy(f, tmp_path / f.name)
    eds = tmp_path / "breaker_analog.eds"
    eds.write_text(eds.read_text().replace("0x00000401", "0x00000402"))  # DeviceInfo and 1018h sub 2
    return CanDatabase.from_file(tmp_path / "breaker_canopen.dbc", BOOM)


def _refused(node: VirtualBoomNode, cfg: CanConfig, caplog: pytest.LogCaptureFixture) -> NodeMismatch:
    spy = can.Bus(interface="virtual", channel=cfg.channel)
    try:
        with caplog.at_level(logging.ERROR), pytest.raises(NodeMismatch) as err:
            CanPlant(BOOM, cfg)
        seen = []
        while (msg := spy.recv(0.0)) is not None:
            seen.append(msg)
    finally:
        spy.shutdown()
    # never started, never enabled: no NMT start, no SYNC, no valve command, no enable request
    ids = [m.arbitration_id for m in seen]
    assert [m.data[0] for m in seen if m.arbitration_id == 0] == [nmt.RESET_COMMUNICATION]
    assert 0x080 not in ids and 0x210 not in ids and 0x310 not in ids
    assert node.nmt.state == nmt.PRE_OPERATIONAL and not node.applied.enable
    assert "refuses to start the nodes" in caplog.text and str(err.value) in caplog.text
    return err.value


def test_another_product_is_refused(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(BOOM), database=_other_product(tmp_path), config=cfg) as node:
        err = _refused(node, cfg, caplog)
    assert err.node == "AnalogNode (0x30)" and err.obj.startswith("1018h sub 2")
    assert err.value == 0x402 and err.expected == 0x401


def test_a_refused_resolution_is_refused(caplog: pytest.LogCaptureFixture) -> None:
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as node:
        def no_resolution_change(index: int, **_: object) -> None:
            if index == 0x6001:
                raise SdoAbortedError(0x06090030)  # value range exceeded

        node.devices.nodes["EncoderTilt"].add_write_callback(no_resolution_change)
        err = _refused(node, cfg, caplog)
    assert err.node == "EncoderTilt (0x23)" and err.obj.startswith("6001h")
    assert "0x06090030" in str(err.value)


def test_a_value_not_kept_is_refused(caplog: pytest.LogCaptureFixture) -> None:
    """A node that takes the write but holds another value (read back differs)."""
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as node:
        def keeps_its_own(index: int, subindex: int, od: object) -> int | None:
            return 250 if index == 0x1017 else None

        node.devices.nodes["ValveNode"].add_read_callback(keeps_its_own)
        err = _refused(node, cfg, caplog)
    assert err.node == "ValveNode (0x10)" and err.obj.startswith("1017h")
    assert (err.value, err.expected) == (250, 100)


def test_a_disabled_pdo_is_not_sent() -> None:
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as node, CanPlant(BOOM, cfg) as plant:
        plant.advance()
        assert plant.fault is None
        # the controller (or a tool) disables the analog node's TPDO3 (Hydraulics) by SDO
        rn = plant.devices.nodes["AnalogNode"]
        rn.sdo[0x1802][1].raw = 0x3B0 | 0x80000000
        before = plant.freshness()["Hydraulics"].age_cycles
        for _ in range(25):
            plant.write(Command.neutral(len(BOOM.actuators)))
            plant.advance()
        assert node.devices.tpdo_every(0x3B0, 10) is None
        assert plant.freshness()["Hydraulics"].age_cycles >= 20 > (before or 0)


def test_a_restarted_node_is_configured_again_and_recovered() -> None:
    """A node that lost power comes back with its EDS defaults (no heartbeat, only its boot-up
    message): the controller sees the boot-up, resets, configures and starts it again."""
    cfg = _cfg(reply_timeout_s=0.05, sdo_timeout_s=0.05)
    first = VirtualBoomNode(ScriptedPlant(BOOM), config=cfg)
    n = len(BOOM.actuators)
    with CanPlant(BOOM, cfg) as plant:
        for _ in range(20):
            plant.write(Command.neutral(n))
            plant.advance()
        first.kill()
        first.close()
        for _ in range(5):
            plant.write(Command.neutral(n))
            plant.advance()
        assert plant.fault is not None
        assert not plant.recover()  # nobody answers SDO: still safe
        with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg) as second:
            assert second.devices.value("EncoderLift", 0x1017) == 0
            for _ in range(40):
                plant.write(Command.neutral(n))
                plant.advance()
                if plant.recover():
                    break
            assert plant.fault is None
            for _ in range(30):
                plant.write(Command(np.full(n, 0.1), enable=True))
                plant.advance()
            assert plant.fault is None and second.applied.enable
            assert second.devices.value("EncoderLift", 0x1017) == 100
