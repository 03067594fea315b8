"""The controller's side of the boom's CANopen devices: ``canopen`` RemoteNodes, configured by SDO.

At start (after the NMT reset, before the start) :meth:`RemoteDevices.configure` goes through
every device the DBC names an EDS for: it reads the device type (1000h) and the identity (1018h
vendor, product, revision; the serial number is recorded) and compares them with the EDS; it
writes the configuration :func:`~breaker.plants.can.eds.expected_settings` plans (PDOs, heartbeat
producer and consumer times, resolutions) and reads every value back. A device that is another
product, refuses a value (SDO abort) or holds another one raises :class:`~breaker.errors.NodeMismatch`
naming the node and the object: the controller then does not start the nodes (they stay
pre-operational, valves neutral) and does not enable. A device that does not answer raises
:class:`~breaker.errors.PlantFault`.
"""

from __future__ import annotations

import logging
from typing import Any

import canopen
from canopen.objectdictionary import ODVariable
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

from breaker.errors import NodeMismatch, PlantFault
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.eds import DeviceNode, Setting, device_nodes, expected_settings
from breaker.plants.can.local_devices import BusNetwork, Send

log = logging.getLogger(__name__)


def _same(a: int | float, b: int | float) -> bool:
    if isinstance(a, float) or isinstance(b, float):  # REAL32: float32 rounding
        return abs(float(a) - float(b)) <= 1e-6 * max(1.0, abs(float(b)))
    return int(a) == int(b)


class RemoteDevices:
    """Every device of the boom as a canopen RemoteNode, seen from the controller.

    Args:
        db: The message database (its DBC names the EDS files).
        send: Sends one frame (identifier, data) on the controller's bus.
        timeout_s: SDO response timeout (s).

    Attributes:
        identities: Per node, what it answered: vendor, product, revision, serial number.
    """

    def __init__(self, db: CanDatabase, send: Send, timeout_s: float = 0.3):
        self.db = db
        self.devices: dict[str, DeviceNode] = device_nodes(db)
        self.network = BusNetwork(send)
        self.nodes: dict[str, canopen.RemoteNode] = {}
        self._rx_ids: set[int] = set()
        self.identities: dict[str, dict[str, int]] = {}
        for name, dev in self.devices.items():
            rn = canopen.RemoteNode(dev.node_id, dev.od)
            rn.sdo.RESPONSE_TIMEOUT = timeout_s
            rn.associate_network(self.network)
            self.nodes[name] = rn
            self._rx_ids.add(0x580 + dev.node_id)

    def __bool__(self) -> bool:
        return bool(self.devices)

    def handles(self, can_id: int) -> bool:
        """Whether a frame is an SDO response of one of the devices."""
        return can_id in self._rx_ids

    def feed(self, can_id: int, data: bytes, timestamp: float) -> None:
        """Hand one SDO response to its client (called from the reception thread)."""
        self.network.notify(can_id, bytearray(data), timestamp)

    def _var(self, name: str, s: Setting) -> Any:
        sdo = self.nodes[name].sdo
        obj = self.devices[name].od[s.index]
        return sdo[s.index] if isinstance(obj, ODVariable) else sdo[s.index][s.subindex]

    def _read(self, dev: DeviceNode, s: Setting) -> int | float:
        try:
            return self._var(dev.name, s).raw  # type: ignore[no-any-return]
        except SdoAbortedError as err:
            raise NodeMismatch(dev.label, s.where, f"not readable (SDO abort {err})", s.value) from err
        except SdoCommunicationError as err:
            raise PlantFault(f"node {dev.label} does not answer SDO (object {s.where}): {err}") from err

    def configure(self, consumer_time_s: float) -> None:
        """Check the identity of every device, configure it, read the configuration back.

        Args:
            consumer_time_s: Heartbeat consumer time the valve node watches the controller
                with (s).

        Raises:
            NodeMismatch: A device is another product, refuses a value or holds another one.
            PlantFault: A device does not answer.
        """
        for dev in self.devices.values():
            settings = expected_settings(self.db, dev, consumer_time_s)
            final: dict[tuple[int, int], Setting] = {}
            for s in settings:
                if not s.write:
                    got = self._read(dev, s)
                    if not _same(got, s.value):
                        raise NodeMismatch(dev.label, s.where, got, s.value)
                    continue
                try:
                    self._var(dev.name, s).raw = s.value
                except SdoAbortedError as err:
                    raise NodeMismatch(dev.label, s.where, f"refused (SDO abort {err})", s.value) from err
                except SdoCommunicationError as err:
                    raise PlantFault(f"node {dev.label} does not answer SDO (object {s.where}): {err}") from err
                final[(s.index, s.subindex)] = s
            for s in final.values():
                got = self._read(dev, s)
                if not _same(got, s.value):
                    raise NodeMismatch(dev.label, s.where, got, s.value)
            ident = {k: int(self._read(dev, Setting(0x1018, sub, 0, k, write=False)))
                     for sub, k in ((1, "vendor"), (2, "product"), (3, "revision"), (4, "serial"))}
            self.identities[dev.name] = ident
            log.info("CANopen node %s: vendor 0x%X product 0x%X revision 0x%X serial %d, configured (%d objects)",
                     dev.label, ident["vendor"], ident["product"], ident["revision"], ident["serial"], len(final))
