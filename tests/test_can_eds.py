"""The EDS files beside the DBC describe the frames the DBC describes (read independently here:
the EDS with configparser, the DBC with cantools), and :mod:`breaker.plants.can.eds` refuses EDS
files that disagree."""

from __future__ import annotations

import configparser
import math
import shutil
from pathlib import Path

import cantools
import pytest

from breaker.errors import ModelError
from breaker.model import boom_names, load_boom
from breaker.plants.can import CanDatabase
from breaker.plants.can.eds import device_nodes, expected_settings

ROOT = Path(__file__).resolve().parents[1] / "urdf"
DBC = ROOT / "breaker_canopen.dbc"


def _eds(path: Path) -> configparser.ConfigParser:
    cp = configparser.ConfigParser()
    cp.optionxform = str  # type: ignore[assignment,method-assign]
    cp.read(path)
    return cp


def _value(text: str, node_id: int) -> int:
    text = text.strip()
    if "$NODEID" in text:
        return node_id + int(text.replace("$NODEID", "").replace("+", ""), 0)
    return int(text, 0)


#: Every shipped DBC, and the DBC of every shipped boom; the other booms' own carry the
#: encoders' EDS and their own valve and analog EDS files (derived from them,
#: tests/test_can_eds_derived.py).
DBCS = sorted(set(ROOT.glob("*.dbc")) | {Path(CanDatabase.for_boom(load_boom(n)).path).resolve() for n in boom_names()})
DEVICES = {"ValveNode", "EncoderSlew", "EncoderLift", "EncoderTilt", "EncoderBreaker", "AnalogNode"}


def _nodes(dbc: Path = DBC) -> dict[str, tuple[int, Path]]:
    db = cantools.database.load_file(str(dbc))
    out = {}
    for n in db.nodes:
        eds = n.dbc.attributes.get("EdsFile")
        if eds is not None and eds.value:
            out[n.name] = (int(n.dbc.attributes["NodeId"].value), ROOT / eds.value)
    return out


@pytest.mark.parametrize("dbc", DBCS, ids=lambda p: p.stem)
def test_every_device_node_names_an_eds_that_exists(dbc: Path) -> None:
    nodes = _nodes(dbc)
    assert set(nodes) == DEVICES
    for _, path in nodes.values():
        cp = _eds(path)
        # identity, heartbeat producer and the DeviceInfo the identity must match
        for section in ("1018sub1", "1018sub2", "1018sub3", "1017", "1000"):
            assert cp.has_section(section), (path, section)
        assert int(cp["1018sub1"]["DefaultValue"], 0) == int(cp["DeviceInfo"]["VendorNumber"], 0)
        assert int(cp["1018sub2"]["DefaultValue"], 0) == int(cp["DeviceInfo"]["ProductNumber"], 0)


def test_the_own_dbcs_name_their_own_valve_and_analog_eds() -> None:
    for dbc in DBCS:
        nodes = _nodes(dbc)
        for name, suffix in (("ValveNode", "valve"), ("AnalogNode", "analog")):
            own = ROOT / f"{dbc.stem}_{suffix}.eds"
            assert nodes[name][1] == (ROOT / f"breaker_{suffix}.eds" if dbc == DBC else own)
            assert _eds(nodes[name][1])["FileInfo"]["FileName"] == nodes[name][1].name


@pytest.mark.parametrize("dbc", DBCS, ids=lambda p: p.stem)
def test_dbc_and_eds_agree_on_cob_ids_lengths_and_scaling(dbc: Path) -> None:
    db = cantools.database.load_file(str(dbc))
    by_id = {m.frame_id: m for m in db.messages}
    period_ms = db.get_message_by_name("SYNC").cycle_time
    seen = set()
    nodes = _nodes(dbc)
    for name, (nid, path) in nodes.items():
        cp = _eds(path)
        assert by_id[0x580 + nid].senders == [name] and by_id[0x600 + nid].senders == ["Controller"]  # SDO
        assert by_id[0x700 + nid].senders == [name]  # heartbeat
        assert by_id[0x80 + nid].senders == [name]  # EMCY
        assert _value(cp["1014"]["DefaultValue"], nid) == 0x80 + nid
        for comm in [s for s in cp.sections() if len(s) == 4 and (s.startswith("14") or s.startswith("18"))]:
            cob = _value(cp[f"{comm}sub1"]["DefaultValue"], nid)
            m = by_id[cob]
            seen.add(m.name)
            assert (name in m.senders) == comm.startswith("18")
            mapping = f"{int(comm, 16) + 0x200:04X}"
            n = int(cp[f"{mapping}sub0"]["DefaultValue"], 0)
            entries = [int(cp[f"{mapping}sub{k:X}"]["DefaultValue"], 0) for k in range(1, n + 1)]
            signals = sorted(m.signals, key=lambda s: s.start)
            real = [(e >> 16, (e >> 8) & 0xFF, e & 0xFF) for e in entries if e >> 16 >= 0x20]
            assert [b for _, _, b in real] == [s.length for s in signals], (name, m.name)
            assert sum(e & 0xFF for e in entries) == signals[-1].start + signals[-1].length
            ttype = int(cp[f"{comm}sub2"]["DefaultValue"], 0)
            assert ttype == (255 if not m.cycle_time else m.cycle_time // period_ms), (name, m.name)
            for (index, _sub, _), s in zip(real, signals, strict=True):
                if index == 0x6004:  # CiA 406 position value: counts per revolution in 6001h
                    assert s.scale == pytest.approx(2 * math.pi / int(cp["6001"]["DefaultValue"], 0), rel=1e-12)
                elif index == 0x2210 and cp.has_section("2301"):  # spool actuals at their own resolution
                    assert s.scale == pytest.approx(1 / int(cp["2301"]["DefaultValue"], 0), rel=1e-12)
                elif index in (0x2200, 0x2210):
                    assert s.scale == pytest.approx(1 / int(cp["2300"]["DefaultValue"], 0), rel=1e-12)
                elif index == 0x2420:
                    assert s.scale == int(cp["2404"]["DefaultValue"], 0)
                elif index == 0x2430:  # angle inputs: counts per revolution
                    assert s.scale == pytest.approx(2 * math.pi / int(cp["2431"]["DefaultValue"], 0), rel=1e-12)
                elif index == 0x2410:
                    assert s.scale == int(cp["2400"]["DefaultValue"], 0)
                    assert s.offset == int(cp["2401"]["DefaultValue"], 0)
                elif index == 0x2421:
                    assert s.scale == pytest.approx(int(cp["2405"]["DefaultValue"], 0) / 1000)
                    assert s.offset == pytest.approx(int(cp["2406"]["DefaultValue"], 0) / 1000)
    # every process-data message of the DBC is some device's PDO
    pdo_like = {m.name for m in db.messages if 0x180 <= m.frame_id < 0x580 and m.senders[0] in nodes}
    assert pdo_like <= seen, pdo_like - seen


@pytest.mark.parametrize("name", boom_names())
def test_every_boom_has_the_nmt_command_and_the_heartbeats_of_its_devices(name: str) -> None:
    """The controller is the NMT master of every boom (CiA 301 NMT command, 0x000, two bytes:
    command and node) and consumes a heartbeat of each device node; the valve node consumes
    the controller's."""
    path = Path(CanDatabase.for_boom(load_boom(name)).path).resolve()
    assert path in DBCS
    db = cantools.database.load_file(str(path))
    by_id = {m.frame_id: m for m in db.messages}
    nmt = by_id[0x000]
    assert nmt.senders == ["Controller"] and nmt.length == 2
    assert [(s.start, s.length) for s in sorted(nmt.signals, key=lambda s: s.start)] == [(0, 8), (8, 8)]
    for n in db.nodes:
        if n.name == "Controller":
            continue
        nid = int(n.dbc.attributes["NodeId"].value)
        hb = by_id[0x700 + nid]
        assert hb.senders == [n.name] and hb.length == 1 and hb.cycle_time, (name, n.name)
    ctrl = int(db.get_node_by_name("Controller").dbc.attributes["NodeId"].value)
    assert by_id[0x700 + ctrl].senders == ["Controller"]


def test_the_module_accepts_the_shipped_files_and_plans_the_configuration() -> None:
    db = CanDatabase.for_boom(load_boom("x88_540r"))
    nodes = device_nodes(db)
    enc = expected_settings(db, nodes["EncoderBreaker"], 0.3)
    values = {(s.index, s.subindex): s.value for s in enc}
    assert values[(0x1017, 0)] == 100  # the DBC heartbeat period
    assert values[(0x1800, 1)] == 0x1A4  # enabled, last written
    assert values[(0x6001, 0)] == 1 << 24
    assert values[(0x2001, 0)] == pytest.approx(-2 * math.pi)
    valve = {(s.index, s.subindex): s.value for s in expected_settings(db, nodes["ValveNode"], 0.3)}
    assert valve[(0x1016, 1)] == (1 << 16) | 300  # consumer of the controller (node 1), 300 ms
    assert (0x1016, 1) not in values  # the encoders do not receive the controller heartbeat


def _copy(tmp_path: Path) -> Path:
    for f in ROOT.iterdir():
        if f.suffix in (".dbc", ".eds", ".urdf"):
            shutil.copy(f, tmp_path / f.name)
    return tmp_path


@pytest.mark.parametrize(
    ("boom", "eds", "old", "new", "said"),
    [
        ("x88_540r", "breaker_encoder.eds", "DefaultValue=0x60040018", "DefaultValue=0x60040010", r"EncoderSlew \(0x21\), 1A00h sub 1"),
        ("x88_540r", "breaker_encoder.eds", "DefaultValue=16777216", "DefaultValue=8192", "resolution of 6004h"),
        ("x88_540r", "breaker_analog.eds", "DefaultValue=$NODEID+0x380", "DefaultValue=$NODEID+0x390", r"AnalogNode \(0x30\), 1802h"),
        ("x88_540r", "breaker_valve.eds", "DefaultValue=0x2210040C", "DefaultValue=0x2210040B", r"ValveNode \(0x10\), 1A00h sub 4"),
        # the own EDS files of the other booms: a fifth spool one bit short, a fourth pressure
        # frame on another COB-ID, the spool actuals' own resolution, the roll angle's resolution
        ("ql_twin", "ql_twin_valve.eds", "DefaultValue=0x2210050A", "DefaultValue=0x22100509", r"ValveNode \(0x10\), 1A00h sub 5"),
        ("ql_twin", "ql_twin_analog.eds", "DefaultValue=$NODEID+0x480", "DefaultValue=$NODEID+0x490", r"AnalogNode \(0x30\), 1803h"),
        ("pc_pedestal", "pc_pedestal_valve.eds", "DefaultValue=10000", "DefaultValue=2000", r"ValveNode \(0x10\), resolution of 2210h"),
        ("rs_sidetilt", "rs_sidetilt_analog.eds", "DefaultValue=1048576", "DefaultValue=524288", r"AnalogNode \(0x30\), resolution of 2430h"),
        ("rs_sidetilt", "rs_sidetilt_valve.eds", "DefaultValue=0x22010408", "DefaultValue=0x22010407", r"ValveNode \(0x10\), 1600h sub 9"),
    ],
)
def test_a_disagreeing_eds_is_refused_naming_node_and_object(tmp_path: Path, boom: str, eds: str, old: str, new: str, said: str) -> None:
    d = _copy(tmp_path)
    text = (d / eds).read_text()
    assert text.count(old) == 1
    (d / eds).write_text(text.replace(old, new, 1))
    dbc = "breaker_canopen.dbc" if eds.startswith("breaker_") else eds.split("_", 2)[0] + "_" + eds.split("_", 2)[1] + ".dbc"
    db = CanDatabase.from_file(d / dbc, load_boom(boom))
    with pytest.raises(ModelError, match=said):
        device_nodes(db)
