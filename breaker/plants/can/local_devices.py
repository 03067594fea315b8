"""The simulated boom's devices as ``canopen`` LocalNodes: object dictionaries with SDO servers.

Each DBC node with an EDS (:mod:`breaker.plants.can.eds`) becomes a :class:`canopen.LocalNode`
holding its object dictionary; the virtual boom node feeds it the SDO requests addressed to it,
and its answers go out on the node's bus (and into its log). The dictionary then governs the
node as on a real device: the heartbeat producer time (1017h; 0 = no heartbeat, only the boot-up
message), the heartbeat consumer time (1016h), each TPDO's COB-ID (disabled when bit 31 is set)
and transmission type (every n-th SYNC), and the resolution objects (a device configured to
another resolution sends counts in it, which the DBC then decodes wrongly). An NMT reset
communication restores the communication objects (1000h..1FFFh) to the EDS values, a reset node
all of them (CiA 301). The mappings are static, as on many simple devices: writing another entry
than the EDS's is refused with SDO abort 0x06040041.

canopen's own heartbeat service of the LocalNode is not used (it would send from its own timer
thread): the virtual boom node sends the heartbeats, clocked by SYNC in lock-step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import canopen
from canopen.objectdictionary import ODVariable
from canopen.sdo.exceptions import SdoAbortedError

from breaker.plants.can.database import CanDatabase
from breaker.plants.can.eds import (
    PDO_DISABLED,
    DeviceNode,
    PdoLayout,
    device_nodes,
    pdo_layouts,
    same_scaling,
    scaling_of,
)

#: SDO abort code: object cannot be mapped to the PDO (CiA 301).
ABORT_NOT_MAPPABLE = 0x06040041

Send = Callable[[int, bytes], None]


class BusNetwork(canopen.Network):
    """A canopen network that sends through a callback (our bus, our log) and is fed by
    :meth:`notify` from our own reception thread (no second reader on the bus)."""

    def __init__(self, send: Send):
        super().__init__(None)
        self._send = send

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """Send one frame through the callback."""
        self._send(can_id, bytes(data))


class LocalDevices:
    """Every device of the boom the simulator plays, as canopen LocalNodes on one network.

    Args:
        db: The message database (its DBC names the EDS files).
        send: Sends one frame (identifier, data) on the node's bus.

    Attributes:
        devices: The devices by DBC node name.
        nodes: Their LocalNodes by DBC node name.
    """

    def __init__(self, db: CanDatabase, send: Send):
        self.db = db
        self.devices: dict[str, DeviceNode] = device_nodes(db)
        self.network = BusNetwork(send)
        self.nodes: dict[str, canopen.LocalNode] = {}
        self._layouts: dict[str, tuple[PdoLayout, ...]] = {}
        self._tpdo: dict[int, tuple[str, PdoLayout]] = {}
        self._rx_ids: set[int] = set()
        self._scalings: dict[int, dict[str, tuple[float, float]]] | None = None
        for name, dev in self.devices.items():
            ln = canopen.LocalNode(dev.node_id, dev.od)
            ln.associate_network(self.network)
            ln._write_callbacks.remove(ln.nmt.on_write)  # no heartbeat timer thread of canopen's own
            self._layouts[name] = pdo_layouts(db, dev)
            ln.add_write_callback(self._on_write(name))  # type: ignore[no-untyped-call]
            self.nodes[name] = ln
            for lay in self._layouts[name]:
                if lay.communication >= 0x1800:
                    self._tpdo[lay.message.frame_id] = (name, lay)
            self._rx_ids.add(0x600 + dev.node_id)
        self.reset(communication_only=False)

    def __bool__(self) -> bool:
        return bool(self.devices)

    def _on_write(self, name: str) -> Callable[..., None]:
        allowed = {(lay.mapping, k): (e.index << 16) | (e.subindex << 8) | e.bits
                   for lay in self._layouts[name] for k, e in enumerate(lay.entries, 1)}

        def check(index: int, subindex: int, od: ODVariable, data: bytes) -> None:
            if (index, subindex) in allowed and od.decode_raw(data) != allowed[(index, subindex)]:
                raise SdoAbortedError(ABORT_NOT_MAPPABLE)
            self._scalings = None

        return check

    # ------------------------------------------------------------ the node's side of SDO and NMT
    def handles(self, can_id: int) -> bool:
        """Whether a frame is an SDO request to one of the devices."""
        return can_id in self._rx_ids

    def feed(self, can_id: int, data: bytes, timestamp: float) -> None:
        """Hand one SDO request to its device's server (which answers through ``send``)."""
        self.network.notify(can_id, bytearray(data), timestamp)

    def reset(self, communication_only: bool) -> None:
        """NMT reset: the communication objects (or all) back to the EDS values; the serial
        numbers (1018h sub 4) are the node ids."""
        for name, ln in self.nodes.items():
            for index in list(ln.data_store):
                if index < 0x2000 or not communication_only:
                    del ln.data_store[index]
            if 0x1018 in ln.object_dictionary:
                ln.data_store.setdefault(0x1018, {})[4] = self.devices[name].node_id.to_bytes(4, "little")
        self._scalings = None

    def value(self, name: str, index: int, subindex: int = 0) -> int | float:
        """An object's current value on device ``name``."""
        ln = self.nodes[name]
        obj = ln.object_dictionary[index]
        var = obj if isinstance(obj, ODVariable) else obj[subindex]
        raw = var.decode_raw(ln.get_data(index, subindex))
        return raw if isinstance(raw, (int, float)) else 0

    # ------------------------------------------------------------ what the dictionaries govern
    def heartbeat_every(self, sender: str, period_s: float) -> int | None:
        """SYNC periods between the heartbeats of DBC node ``sender`` (its 1017h), None when it
        sends none; None for nodes without an EDS too (the caller then uses the DBC)."""
        if sender not in self.nodes:
            return None
        ms = int(self.value(sender, 0x1017))
        return None if ms == 0 else max(1, round(ms / 1000.0 / period_s))

    def has(self, sender: str) -> bool:
        """Whether DBC node ``sender`` is one of the devices."""
        return sender in self.nodes

    def consumer_time_s(self, name: str) -> float | None:
        """Heartbeat consumer time (s) device ``name`` watches its first producer with (1016h
        sub 1), None when disabled or not present."""
        dev = self.devices.get(name)
        if dev is None or 0x1016 not in dev.od:
            return None
        ms = int(self.value(name, 0x1016, 1)) & 0xFFFF
        return None if ms == 0 else ms / 1000.0

    def tpdo_every(self, frame_id: int, default: int) -> int | None:
        """SYNCs between transmissions of a frame: for a device's TPDO its transmission type,
        None when the PDO is disabled (or its COB-ID moved); ``default`` for other frames."""
        got = self._tpdo.get(frame_id)
        if got is None:
            return default
        name, lay = got
        cob = int(self.value(name, lay.communication, 1))
        if cob & PDO_DISABLED or cob & 0x7FF != frame_id:
            return None
        ttype = int(self.value(name, lay.communication, 2))
        return ttype if 1 <= ttype <= 240 else None

    def _scaling_table(self) -> dict[int, dict[str, tuple[float, float]]]:
        """Per frame, the signals whose device resolution differs from the DBC's: their
        device (scale, offset)."""
        if self._scalings is not None:
            return self._scalings
        table: dict[int, dict[str, tuple[float, float]]] = {}
        for name, layouts in self._layouts.items():
            od = self.devices[name].od
            current = {i: self.value(name, i) for i in od.indices if 0x2000 <= i < 0x7000 and isinstance(od[i], ODVariable)}
            for lay in layouts:
                for e in lay.entries:
                    if e.signal is None:
                        continue
                    sc = scaling_of(od, e.index, current)
                    if sc is not None and not same_scaling(sc, (float(e.signal.scale), float(e.signal.offset))):
                        table.setdefault(lay.message.frame_id, {})[e.signal.name] = sc
        self._scalings = table
        return table

    def to_wire(self, frame_id: int, values: Mapping[str, float]) -> dict[str, float]:
        """Physical values a device sends, as the DBC will decode its counts (the identity
        where the device's resolution is the DBC's)."""
        diff = self._scaling_table().get(frame_id)
        out = dict(values)
        if not diff:
            return out
        m = self.db.message(frame_id)
        for sig, (scale, offset) in diff.items():
            if sig in out:
                s = m.get_signal_by_name(sig)
                out[sig] = float(s.offset) + (out[sig] - offset) / scale * float(s.scale)
        return out

    def from_wire(self, frame_id: int, values: Mapping[str, float]) -> dict[str, float]:
        """Physical values a device takes from a received frame the DBC decoded (the inverse
        of :meth:`to_wire`)."""
        diff = self._scaling_table().get(frame_id)
        out = dict(values)
        if not diff:
            return out
        m = self.db.message(frame_id)
        for sig, (scale, offset) in diff.items():
            if sig in out:
                s = m.get_signal_by_name(sig)
                out[sig] = offset + (out[sig] - float(s.offset)) / float(s.scale) * scale
        return out
