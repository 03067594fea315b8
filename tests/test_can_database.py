"""The boom's DBC: roles bound to the boom, encoding round trips, CRC, malformed frames, bus load."""

from __future__ import annotations

import math
import random

import cantools
import pytest
from can_support import no_open_buses  # noqa: F401
from hypothesis import given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import InvalidParameter, MalformedFrame, ModelError
from breaker.model import Boom, boom_names, urdf_path
from breaker.plants.can import CanDatabase, bus_load
from breaker.plants.can.busload import frame_bits
from breaker.plants.can.crc import crc8, frame_crc
from breaker.plants.can.database import dbc_path, physical_range, plausible_range, raw_range
from tests.conftest import Xml

BOOMS = boom_names()
_DB = {name: CanDatabase.for_boom(breaker.load_boom(name)) for name in BOOMS}
REF = _DB["x88_540r"]
MESSAGES = [m.name for m in REF.db.messages]


@pytest.mark.parametrize("name", BOOMS)
def test_every_joint_and_actuator_is_bound(name: str) -> None:
    db = _DB[name]
    boom = db.boom
    assert len(db.q_signals) == boom.nq
    assert len(db.p1_signals) == len(db.p2_signals) == len(db.spool_signals) == len(boom.actuators)
    # each encoder signal is in radians and can represent the whole joint range
    for (msg, sig), lo, hi in zip(db.q_signals, boom.q_lower, boom.q_upper, strict=True):
        s = db.message(msg).get_signal_by_name(sig)
        a, b = physical_range(s)
        assert s.unit == "rad"
        assert a <= lo and hi <= b, (msg, a, b, lo, hi)
    assert db.period == pytest.approx(0.01)
    assert db.bitrate == 250_000
    can = Xml(name).root.find(f"{Xml.NS}can")
    assert can is not None and dbc_path(boom) == urdf_path(name).parent / str(can.get("dbc"))


def _strategy_for(sig: cantools.database.can.Signal) -> st.SearchStrategy[float]:
    lo_raw, hi_raw = raw_range(sig)
    lo, hi = plausible_range(sig)
    raw_lo = max(lo_raw, math.ceil((lo - sig.offset) / sig.scale - 1e-9))
    raw_hi = min(hi_raw, math.floor((hi - sig.offset) / sig.scale + 1e-9))
    return st.integers(raw_lo, raw_hi)


@settings(max_examples=25, deadline=None)
@given(data=st.data(), name=st.sampled_from(MESSAGES))
def test_encode_decode_round_trip_every_message(data: st.DataObject, name: str) -> None:
    """Every signal at any raw value in its DBC range survives encode -> bytes -> decode."""
    m = REF.message(name)
    counter = data.draw(st.integers(0, 15))
    phys = {}
    for s in m.signals:
        raw = data.draw(_strategy_for(s), label=s.name)
        phys[s.name] = raw * s.scale + s.offset
    frame = REF.encode(m, phys, counter)
    assert len(frame) == m.length
    # cantools itself, on a fresh load of the file, agrees with our decoder
    fresh = cantools.database.load_file(str(REF.path)).get_message_by_frame_id(m.frame_id)
    theirs = fresh.decode(frame)
    d = REF.decode(m.frame_id, frame)
    assert d.crc_ok
    for s in m.signals:
        role = REF.signal_role(m.name, s.name)
        if role is not None and role.role in ("crc", "counter"):
            continue
        assert d.values[s.name] == pytest.approx(phys[s.name], abs=abs(s.scale) * 1e-6 + 1e-12), s.name
        assert theirs[s.name] == pytest.approx(d.values[s.name])
    if REF.has_counter(m):
        assert d.counter == counter


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(MESSAGES), seed=st.integers(0, 2**32 - 1), length=st.integers(0, 8))
def test_random_frames_never_crash(name: str, seed: int, length: int) -> None:
    """Random bytes under any known identifier: decoded, or rejected as malformed; never an error."""
    m = REF.message(name)
    data = bytes(random.Random(seed).getrandbits(8) for _ in range(length))
    if length != m.length:
        with pytest.raises(MalformedFrame) as err:
            REF.decode(m.frame_id, data)
        assert err.value.kind == "length"
    else:
        d = REF.decode(m.frame_id, data)
        assert set(d.values) == {s.name for s in m.signals}


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from([m.name for m in REF.db.messages if REF.has_counter(m)]),
       bit=st.integers(0, 63), counter=st.integers(0, 15))
def test_crc_catches_every_single_bit_error(name: str, bit: int, counter: int) -> None:
    m = REF.message(name)
    frame = bytearray(REF.encode(m, {}, counter))
    bit %= 8 * m.length
    frame[bit // 8] ^= 1 << (bit % 8)
    assert not REF.decode(m.frame_id, bytes(frame)).crc_ok


def test_crc_under_another_identifier_fails() -> None:
    enc = [m for m in REF.db.messages if m.name.startswith("Encoder")]
    frame = REF.encode(enc[0], {}, 3)
    assert REF.decode(enc[0].frame_id, frame).crc_ok
    assert not REF.decode(enc[1].frame_id, frame).crc_ok


def test_crc8_catalogue_check_value() -> None:
    # CRC-8/SAE-J1850 (Williams/Rocksoft catalogue): check value 0x4B for "123456789"
    assert crc8(b"123456789") == 0x4B
    assert crc8(b"") == 0x00  # 0xFF ^ 0xFF
    assert frame_crc(0x100, b"\x00\x11\x22", 1) == crc8(b"\x00\x01\x00\x22")


def test_unknown_and_extended_identifiers_are_malformed() -> None:
    with pytest.raises(MalformedFrame) as err:
        REF.decode(0x555, b"\x00")
    assert err.value.kind == "unknown_id"
    with pytest.raises(MalformedFrame):
        REF.decode(REF.sync.frame_id, b"\x01", is_extended=True)


def test_encode_refuses_unrepresentable_flags_saturation_and_keeps_implausible() -> None:
    m = REF.message("ChamberPressures1")
    sig = m.signals[0]
    _, hi = plausible_range(sig)
    d = REF.decode(m.frame_id, REF.encode(m, {sig.name: hi + 5e6}))
    assert d.values[sig.name] > hi  # an implausible reading still goes on the wire
    with pytest.raises(InvalidParameter, match=f"{m.name}.{sig.name}"):
        REF.encode(m, {sig.name: 1e12})
    before = REF.saturated.get(f"{m.name}.{sig.name}", 0)
    d = REF.decode(m.frame_id, REF.encode(m, {sig.name: 1e12}, saturate=True))
    assert d.values[sig.name] == physical_range(sig)[1]
    assert REF.saturated[f"{m.name}.{sig.name}"] == before + 1


def test_a_joint_range_the_encoder_signal_cannot_carry_is_refused_naming_it() -> None:
    """Issue 14: the breaker encoder covers [-2 pi, 0]; a range -0.05..1.25 went out as 0xFFFFFF."""
    text = urdf_path("x88_540r").read_text()
    old = '<limit lower="-3.46" upper="-1.659"'
    assert text.count(old) == 1
    b = Boom.from_xml(text.replace(old, '<limit lower="-0.05" upper="1.25"'))
    with pytest.raises(ModelError, match=r"EncoderBreakerPosition.*Position.*joint 'breaker' range") as err:
        CanDatabase.from_file(urdf_path("x88_540r").parent / "breaker_canopen.dbc", b)
    assert "\n" not in str(err.value)


def test_a_pressure_range_the_signal_cannot_carry_is_refused_naming_it() -> None:
    text = urdf_path("x88_540r").read_text().replace('relief_pressure="23.0e6"', 'relief_pressure="35.0e6"')
    b = Boom.from_xml(text)
    with pytest.raises(ModelError, match=r"signal 'PressureA.*pressure range tank..relief"):
        CanDatabase.from_file(urdf_path("x88_540r").parent / "breaker_canopen.dbc", b)


# ------------------------------------------------------------------ bus load
def _stuffed_length(frame_id: int, data: bytes) -> int:
    """Bits of a standard data frame on the wire, stuffing simulated bit by bit (CAN 2.0A)."""
    bits = [0]  # SOF
    bits += [(frame_id >> (10 - i)) & 1 for i in range(11)]
    bits += [0, 0, 0]  # RTR, IDE, r0
    bits += [(len(data) >> (3 - i)) & 1 for i in range(4)]
    for b in data:
        bits += [(b >> (7 - i)) & 1 for i in range(8)]
    crc = 0
    for bit in bits:  # CRC-15, polynomial 0x4599
        nxt = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    bits += [(crc >> (14 - i)) & 1 for i in range(15)]
    stuffed, run, last = 0, 0, None
    for bit in bits:
        if bit == last:
            run += 1
        else:
            run, last = 1, bit
        if run == 5:
            stuffed += 1
            last = 1 - bit  # the stuff bit is the complement and starts a new run
            run = 1
    return len(bits) + stuffed + 1 + 2 + 7 + 3  # CRC delimiter, ACK slot + delimiter, EOF, IFS


@settings(max_examples=60, deadline=None)
@given(frame_id=st.integers(0, 0x7FF), data=st.binary(min_size=0, max_size=8))
def test_frame_bits_bounds_simulated_stuffing(frame_id: int, data: bytes) -> None:
    assert _stuffed_length(frame_id, data) <= frame_bits(len(data))


def test_frame_bits_published_values() -> None:
    # Davis et al. (2007): 11-bit identifiers, 8 data bytes -> 135 bits; 0 bytes -> 55 bits;
    # the unstuffed frame is 47 + 8 n bits
    assert frame_bits(8) == 135
    assert frame_bits(0) == 55
    assert frame_bits(8, extended=True) == 160
    assert _stuffed_length(0x7FF, b"") >= 47
    assert _stuffed_length(0x000, b"\x00" * 8) > 47 + 64  # zeros stuff
    with pytest.raises(InvalidParameter, match="data_bytes"):
        frame_bits(9)


@pytest.mark.parametrize("name", BOOMS)
def test_layout_bus_load_below_half(name: str) -> None:
    load = bus_load(_DB[name])
    manual = sum(frame_bits(m.length) / (m.cycle_time / 1000) for m in _DB[name].db.messages if m.cycle_time)
    assert load.total == pytest.approx(manual / 250_000)
    assert load.total < 0.5
    assert "EmcyValveNode" in load.event_messages
    assert bus_load(_DB[name], 125_000).total == pytest.approx(2 * load.total)


# ------------------------------------------------------------------ bad databases
_MINI = """VERSION ""
BS_:
BU_: Controller Node
BO_ 128 SYNC: 1 Controller
 SG_ SyncCounter : 0|8@1+ (1,0) [1|240] "" Node
BA_DEF_ SG_ "BreakerRole" STRING ;
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_ "BreakerRole" "";
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 128 10;
BA_ "BreakerRole" SG_ 128 SyncCounter "{role}";
"""


def _db(text: str) -> CanDatabase:
    return CanDatabase(cantools.database.load_string(text, "dbc"), REF.boom, "mini.dbc")  # type: ignore[arg-type]


def test_unknown_role_names_signal_and_allowed_roles() -> None:
    with pytest.raises(ModelError, match=r"message 'SYNC' signal 'SyncCounter'.*allowed: .*q:<name>"):
        _db(_MINI.format(role="wobble"))


def test_missing_bindings_are_named() -> None:
    with pytest.raises(ModelError, match=r"q:slew"):
        _db(_MINI.format(role="sync_counter"))


def test_role_naming_unknown_joint() -> None:
    with pytest.raises(ModelError, match=r"no joint of that name.*valid: slew, lift"):
        _db(_MINI.format(role="q:elbow"))


def test_urdf_without_can_element(tmp_path: object) -> None:
    boom = REF.boom
    xml = boom.description.xml.replace('<breaker:can dbc="breaker_canopen.dbc"/>', "")
    with pytest.raises(ModelError, match=r"<breaker:can"):
        CanDatabase.for_boom(breaker.Boom.from_xml(xml))


def test_missing_dbc_file() -> None:
    with pytest.raises(ModelError, match=r"no such file"):
        CanDatabase.from_file("/nonexistent/x.dbc", REF.boom)
