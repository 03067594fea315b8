"""The valve and analog EDS files of the booms with their own DBC (ql_twin, pc_pedestal,
rs_sidetilt) are derived from those DBCs and the shared templates; the controller then configures
and checks those nodes by SDO as it does the shared ones.

References: the shipped files against their derivation (the tool's output, so a hand edit is
found); the derivation against the hand-written shared templates (deriving them from the shared
DBC gives them back); the configured devices against the DBC read by cantools and the EDS read
by configparser, not by the module under test."""

from __future__ import annotations

import configparser
import logging
import math
import shutil
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from can_support import ScriptedPlant, channel, no_open_buses  # noqa: F401

import breaker
from breaker.errors import ModelError, NodeMismatch
from breaker.plants.can import CanConfig, CanDatabase, CanPlant, VirtualBoomNode, nmt
from breaker.plants.can.eds_derive import derive_eds, main, shipped
from breaker.signals import Command

ROOT = Path(__file__).resolve().parents[1] / "urdf"
TABLE = ROOT / "eds_derived.toml"
OWN = ("ql_twin", "pc_pedestal", "rs_sidetilt")


def _eds(text: str) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(interpolation=None)
    cp.optionxform = str  # type: ignore[assignment,method-assign]
    cp.read_string(text)
    return cp


def test_the_shipped_files_are_the_derivation() -> None:
    files = shipped(TABLE)
    assert sorted(p.name for p, _ in files) == sorted(f"{b}_{k}.eds" for b in OWN for k in ("valve", "analog"))
    for path, text in files:
        assert path.read_text() == text, f"{path.name} differs from its derivation: run python -m breaker.plants.can.eds_derive {TABLE}"
    assert main(["--check", str(TABLE)]) == 0


def test_a_hand_edited_file_is_found(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for f in ROOT.iterdir():
        if f.suffix in (".dbc", ".eds", ".toml"):
            shutil.copy(f, tmp_path / f.name)
    eds = tmp_path / "ql_twin_valve.eds"
    eds.write_text(eds.read_text().replace("Spool counts per full travel", "Spool counts"))
    assert main(["--check", str(tmp_path / TABLE.name)]) == 1
    assert "ql_twin_valve.eds" in capsys.readouterr().err


@pytest.mark.parametrize(("node", "template", "product"), [("ValveNode", "breaker_valve.eds", 0xA001), ("AnalogNode", "breaker_analog.eds", 0x401)])
def test_deriving_the_shared_dbc_gives_the_hand_written_templates_back(node: str, template: str, product: int) -> None:
    dbc = ROOT / "breaker_canopen.dbc"
    got = _eds(derive_eds(dbc, node, ROOT / template, dbc, product))
    want = _eds((ROOT / template).read_text())
    assert set(got.sections()) == set(want.sections())
    names = {"FileName", "Description", "ProductName"}  # the derived file's own name
    for s in want.sections():
        assert {k: v for k, v in got[s].items() if k not in names} == {k: v for k, v in want[s].items() if k not in names}, s


@pytest.mark.parametrize("boom", OWN)
def test_every_signal_of_the_nodes_is_mapped_bit_for_bit(boom: str) -> None:
    """Each PDO of the derived EDS covers its DBC message: every signal's bits, in place, and
    the gaps with dummies; array objects have one element per signal mapped to them."""
    db = cantools.database.load_file(str(ROOT / f"{boom}.dbc"))
    for node, kind in (("ValveNode", "valve"), ("AnalogNode", "analog")):
        cp = _eds((ROOT / f"{boom}_{kind}.eds").read_text())
        nid = int(db.get_node_by_name(node).dbc.attributes["NodeId"].value)
        msgs = [m for m in db.messages if 0x180 <= m.frame_id - nid < 0x580 and m.frame_id - nid in (0x180, 0x200, 0x280, 0x300, 0x380, 0x400, 0x480, 0x500)
                and (node in m.senders or any(node in s.receivers for s in m.signals))]
        comms = [s for s in cp.sections() if len(s) == 4 and s[:2] in ("14", "18")]
        assert len(comms) == len(msgs)
        per_index: dict[int, set[int]] = {}
        for comm in comms:
            cob = nid + int(cp[f"{comm}sub1"]["DefaultValue"].split("+")[1], 0)
            m = db.get_message_by_frame_id(cob)
            mp = f"{int(comm, 16) + 0x200:04X}"
            entries = [int(cp[f"{mp}sub{k:X}"]["DefaultValue"], 0) for k in range(1, int(cp[f"{mp}sub0"]["DefaultValue"]) + 1)]
            bits, start = {}, 0
            for e in entries:
                if e >> 16 >= 0x20:
                    bits[start] = e & 0xFF
                    per_index.setdefault(e >> 16, set()).add((e >> 8) & 0xFF)
                start += e & 0xFF
            assert bits == {s.start: s.length for s in m.signals}, (node, m.name)
            assert start <= 8 * m.length
        for index, subs in per_index.items():
            if cp[f"{index:04X}"]["ObjectType"] == "0x8":  # an array: one element per signal
                assert subs == set(range(1, len(subs) + 1)) and int(cp[f"{index:04X}sub0"]["DefaultValue"]) == len(subs), (node, hex(index))


def test_a_role_the_template_lacks_is_refused(tmp_path: Path) -> None:
    text = (ROOT / "ql_twin.dbc").read_text()
    (tmp_path / "odd.dbc").write_text(text.replace('BA_ "BreakerRole" SG_ 1200 PressureALiftRight "p1:lift_cylinder_right";',
                                                   'BA_ "BreakerRole" SG_ 1200 PressureALiftRight "flow:lift_cylinder_right";'))
    with pytest.raises(ModelError, match=r"ChamberPressures4.PressureALiftRight.*flow:lift_cylinder_right"):
        derive_eds(tmp_path / "odd.dbc", "AnalogNode", ROOT / "breaker_analog.eds", ROOT / "breaker_canopen.dbc", 0x402)


def _cfg() -> CanConfig:
    return CanConfig(channel=channel(), realtime=False)


@pytest.mark.parametrize("name", OWN)
def test_the_nodes_of_the_boom_are_configured_by_sdo_at_start(name: str) -> None:
    boom = breaker.load_boom(name)
    db = cantools.database.load_file(str(ROOT / f"{name}.dbc"))
    cfg = _cfg()
    n = len(boom.actuators)
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg) as node, CanPlant(boom, cfg) as plant:
        for _ in range(3):
            plant.write(Command.neutral(n))
            plant.advance()
        assert plant.fault is None and node.nmt.state == nmt.OPERATIONAL
        dev = node.devices
        for kind, who in (("valve", "ValveNode"), ("analog", "AnalogNode")):
            cp = _eds((ROOT / f"{name}_{kind}.eds").read_text())
            ident = plant.devices.identities[who]
            assert ident["product"] == int(cp["DeviceInfo"]["ProductNumber"], 0)
            assert ident["vendor"] == int(cp["DeviceInfo"]["VendorNumber"], 0)
            assert ident["serial"] == int(db.get_node_by_name(who).dbc.attributes["NodeId"].value)
            assert dev.value(who, 0x1017) == db.get_message_by_name(f"Heartbeat{who}").cycle_time
        # resolutions as the DBC's scales say (CiA 301 counts per unit)
        cmd = db.get_message_by_name("ValveCommand")
        spools = [s for s in cmd.signals if s.name.startswith("Spool")]
        assert len(spools) == n
        assert dev.value("ValveNode", 0x2300) == round(1 / spools[0].scale)
        actual = db.get_message_by_name("ValveSpoolActual").signals[0]
        res = 0x2301 if actual.scale != spools[0].scale else 0x2300
        assert dev.value("ValveNode", res) == round(1 / actual.scale)
        assert dev.value("ValveNode", 0x1016, 1) == (1 << 16) | round(cfg.heartbeat_timeout_s * 1e3)
        if name == "rs_sidetilt":
            roll = db.get_message_by_name("ChamberPressures4").get_signal_by_name("PositionRoll")
            assert dev.value("AnalogNode", 0x2431) == round(2 * math.pi / roll.scale)
            assert dev.value("AnalogNode", 0x2432) == pytest.approx(roll.offset, abs=1e-6)
        # every spool reaches the node through the configured valve
        target = np.linspace(-0.3, 0.3, n)
        for _ in range(20):
            plant.write(Command(target, enable=True))
            plant.advance()
        assert plant.fault is None and node.applied.enable
        np.testing.assert_allclose(node.applied.spool, target, atol=spools[0].scale)


@pytest.mark.parametrize(("name", "kind", "who"), [("ql_twin", "valve", "ValveNode"), ("rs_sidetilt", "analog", "AnalogNode"),
                                                   ("pc_pedestal", "valve", "ValveNode")])
def test_another_product_on_an_own_node_is_refused(tmp_path: Path, caplog: pytest.LogCaptureFixture, name: str, kind: str, who: str) -> None:
    boom = breaker.load_boom(name)
    for f in ROOT.iterdir():
        if f.suffix in (".dbc", ".eds"):
            shutil.copy(f, tmp_path / f.name)
    eds = tmp_path / f"{name}_{kind}.eds"
    want = int(_eds(eds.read_text())["DeviceInfo"]["ProductNumber"], 0)
    eds.write_text(eds.read_text().replace(f"0x{want:08X}", f"0x{want + 0x10:08X}"))  # DeviceInfo and 1018h sub 2
    cfg = _cfg()
    with VirtualBoomNode(ScriptedPlant(boom), database=CanDatabase.from_file(tmp_path / f"{name}.dbc", boom), config=cfg) as node:
        spy = can.Bus(interface="virtual", channel=cfg.channel)
        try:
            with caplog.at_level(logging.ERROR), pytest.raises(NodeMismatch) as err:
                CanPlant(boom, cfg)
            seen = []
            while (msg := spy.recv(0.0)) is not None:
                seen.append(msg.arbitration_id)
        finally:
            spy.shutdown()
        # the nodes stay pre-operational (a DBC without NMT would have them operational from
        # power-on: they would stay so, but are never sent a SYNC or a valve command)
        has_nmt = any(m.frame_id == 0 for m in cantools.database.load_file(str(ROOT / f"{name}.dbc")).messages)
        assert node.nmt.state == (nmt.PRE_OPERATIONAL if has_nmt else nmt.OPERATIONAL)
        assert not node.applied.enable
    nid = {"ValveNode": 0x10, "AnalogNode": 0x30}[who]
    assert err.value.node == f"{who} (0x{nid:02X})" and err.value.obj.startswith("1018h sub 2")
    assert (err.value.value, err.value.expected) == (want + 0x10, want)
    assert 0x080 not in seen and 0x210 not in seen  # never started: no SYNC, no valve command
    assert "refuses to start the nodes" in caplog.text
