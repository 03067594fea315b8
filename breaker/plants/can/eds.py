"""The boom's CANopen devices: their EDS files beside the DBC, read by the ``canopen`` package.

Each DBC node names its device's electronic data sheet in the node attribute ``EdsFile``
(relative to the DBC). The EDS says what the device is (identity 1018h, device type 1000h) and
how its PDOs are mapped; the DBC says what the bus carries (COB-IDs, periods, signal layout and
scaling). They describe the same frames twice, so they must agree: :func:`pdo_layouts` lays
every PDO mapping of an EDS over the DBC message with its COB-ID (each mapped object's bits are
one signal, a dummy entry a gap), and :func:`check_node` refuses a disagreement.

:func:`expected_settings` is what the controller writes by SDO at start and reads back: the
heartbeat producer time (the DBC heartbeat's period), the heartbeat consumer entry (where the node
receives the controller's heartbeat), every PDO (disabled, mapped as the EDS says, its transmission
type from the DBC period, enabled under the DBC's COB-ID) and the resolution objects (from the
DBC's scale and offset, :data:`SCALINGS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen.objectdictionary import ObjectDictionary, ODRecord, ODVariable
from cantools.database.can import Message, Signal

from breaker.errors import ModelError
from breaker.plants.can.database import CONTROLLER, CanDatabase

#: CANopen data types that are signed (CiA 301 7.1.4).
_SIGNED_TYPES = frozenset({0x2, 0x3, 0x4, 0x10, 0x12, 0x13, 0x14, 0x15})
#: A PDO's COB-ID with this bit set is disabled (CiA 301).
PDO_DISABLED = 0x80000000
#: Transmission type of an event-driven PDO (manufacturer-specific event).
EVENT_DRIVEN = 255
#: Objects whose resolution the DBC's scale sets, by the mapped object's index: (resolution
#: object, kind, zero object or None, unit factor). Kinds: ``"per_turn"`` (scale = 2 pi / value,
#: CiA 406 6001h), ``"per_unit"`` (scale = 1 / value), ``"unit"`` (scale = value x factor).
#: The zero object holds the physical value at count 0 (value x factor).
SCALINGS: dict[int, tuple[int, str, int | None, float]] = {
    0x6004: (0x6001, "per_turn", 0x2001, 1.0),  # encoder position value, counts per revolution
    0x2200: (0x2300, "per_unit", None, 1.0),  # spool set-points, counts per full travel
    0x2210: (0x2301, "per_unit", None, 1.0),  # spool actual positions (2300h when no 2301h)
    0x2410: (0x2400, "unit", 0x2401, 1.0),  # chamber pressures, Pa per count
    0x2420: (0x2404, "unit", None, 1.0),  # line pressures, Pa per count
    0x2421: (0x2405, "unit", 0x2406, 1e-3),  # oil temperature, mK per count
    0x2430: (0x2431, "per_turn", 0x2432, 1.0),  # angle inputs of an analog node, counts per revolution
}
#: A resolution object a device may lack, and the one that then stands for it.
_RESOLUTION_FALLBACK = {0x2301: 0x2300}


def scaling_spec(od: ObjectDictionary, index: int) -> tuple[int, str, int | None, float] | None:
    """:data:`SCALINGS` of a mapped object as this dictionary has it (None: no resolution object)."""
    spec = SCALINGS.get(index)
    if spec is None:
        return None
    res = spec[0] if spec[0] in od else _RESOLUTION_FALLBACK.get(spec[0], spec[0])
    return (res, *spec[1:]) if res in od else None


def resolution_value(kind: str, scale: float, factor: float) -> float:
    """The resolution object's value giving a DBC ``scale`` (kinds as in :data:`SCALINGS`)."""
    return 2 * math.pi / scale if kind == "per_turn" else 1.0 / scale if kind == "per_unit" else scale / factor


@dataclass(frozen=True)
class MappedSignal:
    """One entry of a PDO mapping and the DBC signal carrying it.

    Attributes:
        index: Object index (a dummy's data type index below 0x20).
        subindex: Object sub-index.
        bits: Mapped length (bit).
        start: Bit offset in the frame.
        signal: The DBC signal, or None for a dummy entry.
    """

    index: int
    subindex: int
    bits: int
    start: int
    signal: Signal | None

    @property
    def dummy(self) -> bool:
        """Whether the entry only fills bits (CiA 301 dummy mapping)."""
        return self.index < 0x20


@dataclass(frozen=True)
class PdoLayout:
    """One PDO of a device laid over its DBC message.

    Attributes:
        communication: Index of the communication parameter (1400h.. receive, 1800h.. transmit).
        mapping: Index of the mapping parameter (1600h.. / 1A00h..).
        message: The DBC message with the PDO's COB-ID.
        transmission_type: From the DBC: n for every n-th SYNC, 255 for event-driven.
        entries: The mapping, in frame order.
    """

    communication: int
    mapping: int
    message: Message
    transmission_type: int
    entries: tuple[MappedSignal, ...]


@dataclass(frozen=True)
class Setting:
    """One object the controller writes (or only reads) at start and expects back.

    Attributes:
        index: Object index.
        subindex: Object sub-index.
        value: The value (raw integer, or float for REAL32 objects).
        what: The object's name, for messages.
        write: Written by the controller (False: only read and compared).
    """

    index: int
    subindex: int
    value: int | float
    what: str
    write: bool = True

    @property
    def where(self) -> str:
        """``"1018h sub 2 (Product code)"``."""
        return f"{self.index:04X}h sub {self.subindex} ({self.what})"


@dataclass(frozen=True)
class DeviceNode:
    """One DBC node standing for a CANopen device.

    Attributes:
        name: The DBC node name.
        node_id: Its CANopen node id.
        eds: Path of its EDS file.
        od: Its object dictionary (the EDS read for this node id).
    """

    name: str
    node_id: int
    eds: Path
    od: ObjectDictionary

    @property
    def label(self) -> str:
        """``"EncoderLift (0x22)"``."""
        return f"{self.name} (0x{self.node_id:02X})"


def device_nodes(db: CanDatabase) -> dict[str, DeviceNode]:
    """The DBC's nodes that name an EDS (``EdsFile``), each with its object dictionary.

    Raises:
        ModelError: An EDS is missing or unreadable, a node has no ``NodeId``, or an EDS
            disagrees with the DBC (:func:`check_node`).
    """
    out: dict[str, DeviceNode] = {}
    base = Path(db.path).resolve().parent if db.path else Path(".")
    for node in db.db.nodes:
        attr = node.dbc.attributes.get("EdsFile") if node.dbc is not None else None
        if attr is None or not str(attr.value):
            continue
        if node.name not in db.node_ids:
            raise ModelError(f"DBC node '{node.name}'", None, "names an EDS but has no NodeId", db.path)
        path = base / str(attr.value)
        nid = db.node_ids[node.name]
        try:
            od = canopen.import_od(str(path), nid)
        except FileNotFoundError as err:
            raise ModelError(f"EDS of node '{node.name}'", str(path), "no such file", db.path) from err
        except Exception as err:  # canopen raises configparser, ValueError and its own errors
            raise ModelError(f"EDS of node '{node.name}'", str(path), f"canopen cannot read it: {err}", db.path) from err
        dev = DeviceNode(node.name, nid, path, od)
        check_node(db, dev)
        out[node.name] = dev
    return out


def _entry(od: ObjectDictionary, index: int, sub: int) -> ODVariable:
    obj = od[index]
    return obj if isinstance(obj, ODVariable) else obj[sub]


def _default(od: ObjectDictionary, index: int, sub: int = 0) -> int:
    return int(_entry(od, index, sub).default or 0)


def pdo_layouts(db: CanDatabase, dev: DeviceNode) -> tuple[PdoLayout, ...]:
    """Every PDO of the device's EDS laid over the DBC message with its COB-ID.

    Raises:
        ModelError: No DBC message has the PDO's COB-ID, it is sent by the wrong node, or the
            mapping and the message's signals differ in place, length or signedness.
    """
    out = []
    period_ms = db.period * 1e3
    for comm in sorted(i for i in dev.od.indices if 0x1400 <= i < 0x1600 or 0x1800 <= i < 0x1A00):
        receive = comm < 0x1800
        cob = _default(dev.od, comm, 1) & 0x7FF
        where = f"EDS of {dev.label}, {comm:04X}h"
        try:
            m = db.message(cob)
        except Exception as err:
            raise ModelError(where, f"COB-ID 0x{cob:03X}", "no DBC message has this identifier", db.path) from err
        sender = CONTROLLER if receive else dev.name
        if sender not in m.senders:
            raise ModelError(where, m.name, f"the DBC message must be sent by {sender}", db.path)
        mapping = comm + 0x200
        n = _default(dev.od, mapping, 0)
        signals = {s.start: s for s in m.signals}
        entries, start = [], 0
        for k in range(1, n + 1):
            raw = _default(dev.od, mapping, k)
            index, sub, bits = raw >> 16, (raw >> 8) & 0xFF, raw & 0xFF
            sig = None if index < 0x20 else signals.get(start)
            what = f"{mapping:04X}h sub {k} (maps {index:04X}h sub {sub}, {bits} bit at bit {start})"
            if index >= 0x20:
                if sig is None or sig.length != bits:
                    got = "no signal" if sig is None else f"signal {sig.name} of {sig.length} bit"
                    raise ModelError(f"EDS of {dev.label}, {what}", got, f"message {m.name} must have a signal there", db.path)
                signed = _entry(dev.od, index, sub).data_type in _SIGNED_TYPES
                if signed != sig.is_signed:
                    raise ModelError(f"EDS of {dev.label}, {what}", sig.name,
                                     f"signedness differs from the DBC's ({'signed' if sig.is_signed else 'unsigned'})", db.path)
            entries.append(MappedSignal(index, sub, bits, start, sig))
            start += bits
        covered = {e.signal.name for e in entries if e.signal is not None}
        extra = [s.name for s in m.signals if s.name not in covered]
        if extra or start > 8 * m.length:
            raise ModelError(f"EDS of {dev.label}, {mapping:04X}h", f"{start} bit mapped",
                             f"message {m.name} ({8 * m.length} bit) has signals the mapping lacks: {extra}", db.path)
        ttype = EVENT_DRIVEN if not m.cycle_time else round(m.cycle_time / period_ms)
        out.append(PdoLayout(comm, mapping, m, ttype, tuple(entries)))
    return tuple(out)


def scaling_of(od: ObjectDictionary, index: int, value_of: dict[int, float] | None = None) -> tuple[float, float] | None:
    """(scale, offset) of a mapped object as the device's resolution objects say, or None.

    Args:
        od: The object dictionary.
        index: The mapped object's index.
        value_of: Current values of the resolution objects by index (the EDS defaults for
            those not given).
    """
    spec = scaling_spec(od, index)
    if spec is None:
        return None
    res_index, kind, zero_index, factor = spec
    vals = value_of or {}

    def get(i: int) -> float:
        return float(vals[i]) if i in vals else float(_entry(od, i, 0).default or 0.0)

    res = get(res_index)
    if res == 0:
        return (math.inf, 0.0)
    scale = 2 * math.pi / res if kind == "per_turn" else 1.0 / res if kind == "per_unit" else res * factor
    offset = 0.0 if zero_index is None or zero_index not in od else get(zero_index) * factor
    return scale, offset


def same_scaling(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether two (scale, offset) agree: the scale to 1 ppm, the offset to half a count."""
    return abs(a[0] - b[0]) <= 1e-6 * abs(b[0]) and abs(a[1] - b[1]) <= 0.5 * abs(b[0])


def resolution_settings(dev: DeviceNode, layouts: tuple[PdoLayout, ...]) -> list[Setting]:
    """The resolution (and zero) objects as the DBC's scale and offset ask for."""
    out: dict[int, Setting] = {}
    for lay in layouts:
        for e in lay.entries:
            spec = scaling_spec(dev.od, e.index)
            if e.signal is None or spec is None:
                continue
            res_index, kind, zero_index, factor = spec
            s = e.signal
            res = resolution_value(kind, float(s.scale), factor)
            out.setdefault(res_index, Setting(res_index, 0, round(res), _entry(dev.od, res_index, 0).name))
            if zero_index is not None and zero_index in dev.od:
                var = _entry(dev.od, zero_index, 0)
                zero: int | float = float(s.offset) / factor
                if var.data_type != 0x8:  # not REAL32
                    zero = round(zero)
                out.setdefault(zero_index, Setting(zero_index, 0, zero, var.name))
    return list(out.values())


def expected_settings(db: CanDatabase, dev: DeviceNode, consumer_time_s: float) -> list[Setting]:
    """Everything the controller configures on the device at start, in the order it writes it.

    The identity and device type come first (read only, from the EDS); then the PDOs (each
    disabled, mapped, typed and enabled, CiA 301's order), the heartbeat producer time, the
    heartbeat consumer entry and the resolutions.

    Args:
        db: The message database.
        dev: The device.
        consumer_time_s: Heartbeat consumer time the device is to watch the controller with (s).
    """
    od, info = dev.od, dev.od.device_information
    out = [Setting(0x1000, 0, _default(od, 0x1000), "Device type", write=False)]
    ident = od[0x1018]
    for sub, expected in ((1, info.vendor_number), (2, info.product_number), (3, info.revision_number)):
        if expected is not None:
            out.append(Setting(0x1018, sub, int(expected), ident[sub].name if isinstance(ident, ODRecord) else "identity", write=False))
    layouts = pdo_layouts(db, dev)
    for lay in layouts:
        cob = lay.message.frame_id
        out.append(Setting(lay.communication, 1, cob | PDO_DISABLED, "COB-ID, disabled"))
        out.append(Setting(lay.mapping, 0, 0, "Number of mapped objects, 0 while mapping"))
        for k, e in enumerate(lay.entries, 1):
            out.append(Setting(lay.mapping, k, (e.index << 16) | (e.subindex << 8) | e.bits, f"Mapped object {k}"))
        out.append(Setting(lay.mapping, 0, len(lay.entries), "Number of mapped objects"))
        out.append(Setting(lay.communication, 2, lay.transmission_type, "Transmission type"))
        out.append(Setting(lay.communication, 1, cob, "COB-ID"))
    hb = next((m for m in db.heartbeats if dev.name in m.senders), None)
    if hb is not None and 0x1017 in od:
        out.append(Setting(0x1017, 0, int(hb.cycle_time or 0), "Producer heartbeat time (ms)"))
    ctl = db.controller_heartbeat
    if ctl is not None and 0x1016 in od and any(dev.name in s.receivers for s in ctl.signals):
        ctl_id = db.node_ids.get(CONTROLLER, 1)
        out.append(Setting(0x1016, 1, (ctl_id << 16) | round(consumer_time_s * 1e3), "Consumer heartbeat time 1"))
    out.extend(resolution_settings(dev, layouts))
    return out


def check_node(db: CanDatabase, dev: DeviceNode) -> None:
    """The EDS and the DBC describe the same device.

    The PDOs lie on the DBC's messages (:func:`pdo_layouts`), the EMCY and heartbeat COB-IDs are
    the node's, each PDO's default transmission type is the DBC period's, and the resolution
    objects' defaults give the DBC's scale (the zero objects, set per node, are configured).

    Raises:
        ModelError: Naming the node, the object and what the DBC says.
    """
    od = dev.od
    where = f"EDS of {dev.label}"
    if 0x1014 in od and _default(od, 0x1014) != 0x80 + dev.node_id:
        raise ModelError(f"{where}, 1014h", hex(_default(od, 0x1014)), f"the EMCY COB-ID 0x{0x80 + dev.node_id:03X}", db.path)
    for kind, cob, sender in (("heartbeat", 0x700, dev.name), ("SDO response", 0x580, dev.name),
                              ("SDO request", 0x600, CONTROLLER)):
        m = next((x for x in db.db.messages if x.frame_id == cob + dev.node_id), None)
        if m is None or sender not in m.senders:
            raise ModelError(f"DBC, node {dev.label}", f"0x{cob + dev.node_id:03X}",
                             f"a {kind} message sent by {sender} (its EDS makes it a CANopen device)", db.path)
    for lay in pdo_layouts(db, dev):
        got = _default(od, lay.communication, 2)
        if got != lay.transmission_type:
            raise ModelError(f"{where}, {lay.communication:04X}h sub 2", got,
                             f"transmission type {lay.transmission_type} (DBC {lay.message.name}, "
                             f"{lay.message.cycle_time} ms)", db.path)
        for e in lay.entries:
            if e.signal is None:
                continue
            sc = scaling_of(od, e.index)
            dbc = (float(e.signal.scale), float(e.signal.offset))
            zero = SCALINGS[e.index][2] if e.index in SCALINGS else None
            if sc is not None and (abs(sc[0] - dbc[0]) > 1e-6 * abs(dbc[0]) or (zero is None and abs(sc[1] - dbc[1]) > 0.5 * abs(dbc[0]))):
                raise ModelError(f"{where}, resolution of {e.index:04X}h", f"scale {sc[0]:.9g}",
                                 f"DBC {lay.message.name}.{e.signal.name}: scale {dbc[0]:.9g}", db.path)
