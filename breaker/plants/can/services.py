"""The controller's CiA 301 services from python-canopen: NMT master, SYNC producer, EMCY producer.

They send through the driver's own bus and traffic log (:class:`~breaker.plants.can.local_devices.BusNetwork`),
never a second reader on the bus. Each is used only where the DBC's frame is the one it sends:
the NMT command at 0x000 in two bytes (command, node), the SYNC as one counter byte, the
controller's EMCY in eight bytes (CiA 301 layout); otherwise the driver encodes the DBC's frame
itself (None here).
"""

from __future__ import annotations

from canopen.emcy import EmcyProducer
from canopen.nmt import NmtMaster
from canopen.sync import SyncProducer

from breaker.plants.can.database import CanDatabase
from breaker.plants.can.local_devices import BusNetwork, Send


class MasterServices:
    """python-canopen's master-side services on the boom's bus.

    Args:
        db: The message database.
        send: Sends one frame (identifier, data) on the controller's bus, logged.

    Attributes:
        network: The canopen network they send through.
        nmt: The NMT master (its ``id`` is the node addressed, 0 = every node), or None.
        sync: The SYNC producer (COB-ID the DBC's), or None.
        emcy: The controller's EMCY producer, or None.
    """

    def __init__(self, db: CanDatabase, send: Send):
        self.network = BusNetwork(send)
        self.nmt: NmtMaster | None = None
        if db.nmt is not None and db.nmt.frame_id == 0 and db.nmt.length == 2:
            self.nmt = NmtMaster(0)
            self.nmt.network = self.network
        self.sync: SyncProducer | None = None
        counter = db.sync.get_signal_by_name(db.sync_counter_signal)
        if db.sync.length == 1 and counter.start == 0 and counter.length == 8:
            self.sync = SyncProducer(self.network)
            self.sync.cob_id = db.sync.frame_id
        self.emcy: EmcyProducer | None = None
        if db.controller_emcy is not None and db.controller_emcy.length == 8:
            self.emcy = EmcyProducer(db.controller_emcy.frame_id)
            self.emcy.network = self.network
