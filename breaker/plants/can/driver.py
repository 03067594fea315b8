"""The boom on a CAN bus as a :class:`~breaker.plants.plant.Plant`, on python-can.

Each cycle: :meth:`CanPlant.advance` sends SYNC (CANopen), waits for every node's answer (or the
reply timeout), and runs the watchdogs; :meth:`read` returns the newest values; :meth:`write`
sends the valve command frame with its alive counter and CRC. At start the driver is the NMT
master: it resets the nodes' communication (clearing a safe state a previous controller left
latched) and starts them; :meth:`recover` does the same after a fault once every node's
heartbeat is back (a restarted node), and clears the fault when their answers are complete.

Clocks: in real time the cycle is paced by the monotonic clock and the log is stamped by the
wall clock; lock-step (``realtime=False``) runs as fast as the nodes answer and stamps the log in
bus time, SYNC ``k`` at ``k`` periods and each further frame of the cycle one frame's bit time
(at the bit rate) after the one before, so every tool sees the DBC's SYNC period. The log's
side file ``<log>.json`` says which (:func:`~breaker.plants.can.log.log_clock`). Reception runs on a python-can
``Notifier`` thread and never blocks the control loop. The cycle's cut is where the log
and its replay (:class:`~breaker.plants.can.replay.LogReplayPlant`) put it: the sample
:meth:`read` returns is the one the cycle's checks judged when the wait ended, and a frame that
comes in after that (an answer late under load, a trailing periodic frame) is held back and taken,
and logged, right after the cycle's first command, so a lock-step run replays exactly whatever
the timing. Any watchdog fault drives the safe state
at once (neutral spools, valves disabled, hammer off), latches, and is reported in
``SensorSample.fault``; commands are ignored from then on.

Where the DBC names EDS files, the nodes are CANopen devices (:attr:`CanPlant.devices`,
canopen RemoteNodes): between the NMT reset and the start the driver checks each one's identity
and configures it by SDO (:mod:`breaker.plants.can.remote_devices`), and refuses to start and
enable them (:class:`~breaker.errors.NodeMismatch`) when one is not what the boom's description
says.

The CiA 301 services are python-canopen's where the DBC's frames are theirs: the NMT master
(``canopen.nmt.NmtMaster``, 2-byte command frame at 0x000), the SYNC producer
(``canopen.sync.SyncProducer``, 1-byte counter) and the controller's EMCY producer
(``canopen.emcy.EmcyProducer``, 8 bytes), all sending through our bus and log; the watchdog
parses the nodes' EMCY with ``canopen.emcy.EmcyConsumer``. A DBC whose frames differ is served
by its own encoding.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections.abc import Mapping

import can

from breaker.errors import PlantFault
from breaker.model import Boom
from breaker.plants.can import nmt
from breaker.plants.can.config import CanConfig, open_bus
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.log import LogStamps, TrafficLog
from breaker.plants.can.realtime import CyclePacer
from breaker.plants.can.remote_devices import RemoteDevices
from breaker.plants.can.services import MasterServices
from breaker.plants.can.watchdog import Freshness, Watchdog
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample

log = logging.getLogger(__name__)

#: CiA 301 emergency code the controller sends when it latches a fault (generic communication).
EMCY_COMMUNICATION = 0x8100


class CanPlant(Plant):
    """The boom behind a CAN bus.

    Args:
        boom: The boom model.
        config: Bus and watchdog settings.
        database: The message database; the one the boom's URDF names when None.
        bus: An already open bus to use (not shut down by :meth:`close`); opened from
            ``config`` when None.

    Raises:
        PlantError: The interface cannot be opened.
        PlantFault: No complete set of answers to the first SYNC within
            ``config.startup_timeout_s``, or a node does not answer SDO.
        NodeMismatch: A node's identity or configuration differs from the boom's description
            (its DBC and EDS files); the nodes are not started.
        ModelError: The DBC does not fit the boom.
    """

    def __init__(
        self,
        boom: Boom,
        config: CanConfig | None = None,
        database: CanDatabase | None = None,
        bus: can.BusABC | None = None,
    ):
        self.config = config or CanConfig()
        self.database = database or CanDatabase.for_boom(boom)
        super().__init__(boom, self.database.period)
        self._own_bus = bus is None
        self.bus = bus if bus is not None else open_bus(self.config, self.config.bitrate or self.database.bitrate)
        self.watchdog = self._new_watchdog()
        self._cond = threading.Condition()
        self._cycle_closed = False
        self._late: list[can.Message] = []
        self._cut: SensorSample | None = None
        #: Frames that came in after their cycle's checks and counted from its command on.
        self.late_frames = 0
        self._sync_counter = 0
        self._cycle_start = 0.0
        self._faulted_sent = False
        self._safe_entered = False
        self.traffic: TrafficLog | None = None
        self.notifier: can.Notifier | None = None
        self.sent = 0
        #: Real time: the cycle's slots on the monotonic clock and the overrun policy.
        self.pacer = CyclePacer(self.control_period, self.config.overrun_limit, self.config.overrun_window)
        #: Faults recovered from by :meth:`recover`: (fault, cycle of the recovery).
        self.recoveries: list[tuple[str, int]] = []
        #: The session opened with the valve node (keys the command's CRC), or None.
        self.session: int | None = None
        bits = self.config.bitrate or self.database.bitrate
        self._stamps = LogStamps(
            "wall" if self.config.realtime else "bus", self.database.period,
            {m.frame_id: (47 + 8 * m.length) / bits for m in self.database.db.messages}, self.database.sync.frame_id,
        )
        #: The nodes as CANopen devices (canopen RemoteNodes; empty without EDS files).
        self.devices = RemoteDevices(self.database, self._send_raw, timeout_s=self.config.sdo_timeout_s)
        #: python-canopen's NMT master, SYNC and EMCY producers, on our bus and log.
        self.services = MasterServices(self.database, self._send_raw)
        self._nmt_master = self.services.nmt
        self._sync_producer = self.services.sync
        self._emcy_producer = self.services.emcy
        try:
            if self.config.log_path is not None:
                self.traffic = TrafficLog(
                    self.config.log_path, clock="wall" if self.config.realtime else "bus", period_s=self.database.period
                )
            self.notifier = can.Notifier(self.bus, [self._on_message], timeout=0.05)
            self._startup()
        except BaseException:
            self._release()
            self._closed = True
            raise

    def _new_watchdog(self) -> Watchdog:
        wd = Watchdog(self.database, self.config)
        if not self.config.realtime:
            wd.log_clock = lambda: self._stamps.bus_time
        return wd

    # ------------------------------------------------------------ reception (Notifier thread)
    def _on_message(self, msg: can.Message) -> None:
        with self._cond:
            if self._cycle_closed and not (not msg.is_extended_id and self.devices.handles(msg.arbitration_id)):
                # the cycle's checks ran and the controller reads what they judged: a frame
                # coming in now (a late answer, a trailing periodic frame) counts from the
                # cycle's command on, live and in the log alike
                self._late.append(msg)
                return
            self._take(msg)
            self._cond.notify_all()

    def _take(self, msg: can.Message) -> None:
        """Log and decode one received frame (holding ``_cond``)."""
        try:
            if self.traffic is not None:
                self._log(msg)
            if not msg.is_extended_id and self.devices.handles(msg.arbitration_id):
                self.watchdog.frames += 1
                self.devices.feed(msg.arbitration_id, bytes(msg.data), msg.timestamp)
                return
            self.watchdog.on_frame(msg)
        except Exception as err:  # never let the reception thread die on one frame
            log.exception("CAN reception failed on %s", msg)
            self.watchdog.ignored["internal"] += 1
            self.watchdog.trip(f"CAN reception failed: {err}")

    def _close_cycle(self) -> None:
        """End the cycle's reception (holding ``_cond``, after ``end_cycle``): until its first
        command frame, what came in is held back, so the sample the controller reads is the one
        the checks judged, and the log cuts the cycle where the replay does (at the command)."""
        self._cycle_closed = True
        self._cut = None

    def _reopen(self) -> None:
        """The cycle's first command went out (holding ``_cond``), or its next SYNC goes out:
        the frames held back are taken now, after it in the log, as the replay takes them."""
        if not self._cycle_closed:
            return
        self._cut = self.watchdog.sample()
        self._cycle_closed = False
        late, self._late = self._late, []
        for msg in late:
            self._take(msg)
        self.late_frames += len(late)

    # ------------------------------------------------------------ transmission
    def _send(self, name_or_id: str | int, values: Mapping[str, float], counter: int | None = None) -> None:
        m = self.database.message(name_or_id)
        key = self.session if m.frame_id == self.database.command.frame_id else None
        data = self.database.encode(m, values, counter, key=key)
        msg = can.Message(
            arbitration_id=m.frame_id, data=data, is_extended_id=m.is_extended_frame, is_rx=False
        )
        # sent and logged under the reception lock: the answers to a frame are logged after it
        with self._cond:
            try:
                self.bus.send(msg, timeout=self.control_period)
            except can.CanError as err:
                self.watchdog.trip(f"CAN send of {m.name} failed: {err}")
                return
            msg.timestamp = time.time()
            self.sent += 1
            if self.traffic is not None:
                self._log(msg)
            if m.frame_id == self.database.command.frame_id:
                self._reopen()

    def _send_raw(self, can_id: int, data: bytes) -> None:
        """Send one frame of the CANopen stack's (SDO, NMT, SYNC, EMCY), logged like every other."""
        msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=False, is_rx=False)
        with self._cond:
            try:
                self.bus.send(msg, timeout=self.control_period)
            except can.CanError as err:
                self.watchdog.trip(f"CAN send of 0x{can_id:03X} failed: {err}")
                return
            msg.timestamp = time.time()
            self.sent += 1
            if self.traffic is not None:
                self._log(msg)

    def _log(self, msg: can.Message) -> None:
        """Record one frame (holding ``_cond``), stamped in the run's clock (:class:`LogStamps`)."""
        assert self.traffic is not None
        self.traffic.on_message_received(msg, timestamp=self._stamps.stamp(msg, self.watchdog.cycle))

    def _heartbeat(self) -> None:
        """The controller's heartbeat (CiA 301) at its period, sent from the cycle itself: a
        stalled control loop stops it, which the valve node's heartbeat consumer sees."""
        hb = self.database.controller_heartbeat
        if hb is None:
            return
        every = max(1, round((hb.cycle_time or 100) / 1000.0 / self.control_period))
        if self.watchdog.cycle % every == 0:
            self._send(hb.name, {s.name: nmt.OPERATIONAL for s in hb.signals})

    def _open_session(self) -> None:
        """The enable handshake: a fresh session number to the valve node (none without it in
        the DBC)."""
        m = self.database.enable_request
        if m is None:
            return
        self.session = secrets.randbelow(0xFFFF) + 1
        roles = {b.role: b.signal for b in self.database.bindings if b.message == m.name}
        self._send(m.name, {roles["session"]: self.session,
                            roles["controller_id"]: self.database.node_ids.get("Controller", 1)})

    def _nmt(self, specifier: int, node: int = 0) -> None:
        """Send one NMT command (to every node when ``node`` is 0)."""
        m = self.database.nmt
        if m is None:
            return
        if self._nmt_master is not None:
            self._nmt_master.id = node
            self._nmt_master.send_command(specifier)
            return
        roles = {b.role: b.signal for b in self.database.bindings if b.message == m.name}
        self._send(m.name, {roles["nmt_command"]: specifier, roles["nmt_node"]: node})

    def _sync(self) -> None:
        """Send the next SYNC and start a cycle."""
        self._sync_counter = self._sync_counter % 240 + 1
        with self._cond:
            self._reopen()
            self._cut = None
            self.watchdog.begin_cycle(self._sync_counter)
        self._cycle_start = time.monotonic()
        if self._sync_producer is not None:
            self._sync_producer.transmit(self._sync_counter)
        else:
            self._send(self.database.sync.name, {self.database.sync_counter_signal: self._sync_counter})
        self._heartbeat()

    def _wait_replies(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        if self.config.realtime:
            deadline = min(deadline, self._cycle_start + self.control_period * 0.9)
        with self._cond:
            # a fault latched on the reception thread during the wait ends it: the safe state
            # goes out now (a fault latched before still waits for the answers, which clock a
            # lock-step bus)
            latched = self.watchdog.fault is not None
            while not self.watchdog.complete() and (latched or self.watchdog.fault is None):
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
            self.watchdog.end_cycle()
            self._close_cycle()
            faulted = self.watchdog.fault is not None
        # whichever thread latched it (reception, a failed send, the checks), once per fault
        if faulted and not self._safe_entered:
            self._enter_safe_state()

    def _startup(self) -> None:
        """Reset and start the nodes (NMT), then SYNC until every frame due on SYNC has answered
        one (frames may be lost at start)."""
        self._nmt(nmt.RESET_COMMUNICATION)
        if self.devices:
            try:
                self.devices.configure(self.config.heartbeat_timeout_s)
            except PlantFault as err:
                # the nodes stay pre-operational (no process data, valves neutral): never enabled
                log.error("CAN plant refuses to start the nodes: %s", err)
                with self._cond:
                    self.watchdog.trip(str(err))
                raise
        self._nmt(nmt.START)
        self._open_session()
        deadline = time.monotonic() + self.config.startup_timeout_s
        while True:
            self._sync()
            retry = min(deadline, time.monotonic() + self.config.reply_timeout_s)
            with self._cond:
                while not self.watchdog.complete() and time.monotonic() < retry:
                    self._cond.wait(max(0.0, retry - time.monotonic()))
                if self.watchdog.complete():
                    self.watchdog.end_cycle()
                    self._close_cycle()
                    break
                if time.monotonic() >= deadline:
                    fresh = self.watchdog.freshness()
                    missing = [m.name for m in self.database.on_sync if fresh[m.name].age_cycles != 0]
                    raise PlantFault(
                        f"no complete answer to the first SYNC on {self.config.interface} "
                        f"{self.config.channel!r} within {self.config.startup_timeout_s} s; missing: "
                        f"{', '.join(missing)}"
                    )
            if self.config.realtime:
                time.sleep(max(0.0, self._cycle_start + self.control_period - time.monotonic()))
        self.pacer.anchor(self._cycle_start, self.watchdog.cycle)
        with self._cond:
            self.watchdog.started = True
            self.watchdog.booted.clear()
        if self.watchdog.fault is not None and not self._safe_entered:
            self._enter_safe_state()

    def recover(self) -> bool:
        """Bring the nodes back after a latched fault, through NMT; whether the fault is cleared.

        Only when every node's heartbeat came again since the fault, or every node announced its boot-up since
        the last attempt (a restarted node announces itself; it may send no further heartbeat
        until it is configured): the
        nodes are reset (which clears a safe state they latched) and started, and the fault is
        cleared once every frame due on SYNC has answered one. The controller must enable the
        valves again itself. Without a fault it does nothing and returns True.

        Raises:
            PlantFault: The nodes answered the heartbeat but not the SYNC within
                ``config.startup_timeout_s``.
        """
        with self._cond:
            if self.watchdog.fault is None:
                return True
            booted = self.watchdog.booted >= set(m.name for m in self.database.heartbeats)
            # a heartbeat heard since the fault: a node just lost is not reset while its last
            # heartbeat is still within the consumer time
            if not (self.watchdog.alive(since=self.watchdog.fault_cycle or 0) or booted):
                return False
            old = self.watchdog
            fault = str(old.fault)
            self.watchdog = self._new_watchdog()
            if not booted:  # boot-ups that come during this attempt count for the next one
                self.watchdog.booted = old.booted
            self.watchdog.cycle = old.cycle
            self.watchdog.since = old.cycle
            self.watchdog.last_enable_cmd = old.last_enable_cmd  # at standby only once the boom settled
            self.watchdog.frames = old.frames
            self.watchdog.ignored = old.ignored
        self._safe_entered = False
        self._faulted_sent = False
        try:
            self._startup()
        except PlantFault as err:
            with self._cond:
                self.watchdog.trip(f"recovery after '{fault}' failed: {err}")
            self._enter_safe_state()
            return False
        self.recoveries.append((fault, self.watchdog.cycle))
        log.warning("CAN plant recovered in cycle %d from: %s", self.watchdog.cycle, fault)
        return self.watchdog.fault is None

    def _enter_safe_state(self) -> None:
        self._safe_entered = True
        reason = self.watchdog.fault
        log.warning("CAN plant safe stop: %s", reason)
        self._send_command(Command.neutral(len(self.boom.actuators)))
        for handler in (*log.handlers, *logging.getLogger().handlers):
            handler.flush()  # the reason on disk before anything else can go wrong
        emcy = self.database.controller_emcy
        if emcy is not None and not self._faulted_sent:
            self._faulted_sent = True
            if self._emcy_producer is not None:
                self._emcy_producer.send(EMCY_COMMUNICATION)
                return
            code_sig = next(b.signal for b in self.database.bindings if b.message == emcy.name and b.role == "emcy_code")
            self._send(emcy.name, {code_sig: EMCY_COMMUNICATION})

    def _send_command(self, command: Command) -> None:
        db = self.database
        values: dict[str, float] = dict(zip(db.spool_signals, (float(x) for x in command.spool), strict=True))
        ok = command.enable and self.watchdog.fault is None
        if not ok:
            values = dict.fromkeys(db.spool_signals, 0.0)
        values[str(db.enable_signal)] = 1.0 if ok else 0.0
        values[str(db.hammer_signal)] = 1.0 if ok and command.hammer_on else 0.0
        with self._cond:
            self.watchdog.note_command(bool(ok), bool(ok and command.hammer_on))
        self._send(db.command.name, values, counter=self._sync_counter & 0x0F)

    # ------------------------------------------------------------ Plant hooks
    def _read(self) -> SensorSample:
        with self._cond:
            # after the cycle's first command (a safe-state command before the read): what was
            # judged then, not the frames taken since
            return self._cut if self._cut is not None else self.watchdog.sample()

    def _write(self, command: Command) -> None:
        self._send_command(command)

    def _advance(self) -> None:
        if self.config.realtime:
            self._pace()
        self._sync()
        self._wait_replies(self.config.reply_timeout_s)

    def _pace(self) -> None:
        """Wait for the next cycle's slot; more overruns than the policy allows latch a fault
        (:class:`~breaker.plants.can.realtime.CyclePacer`: missed slots skipped, never caught up)."""
        fault = self.pacer.wait(self.watchdog.cycle)
        if fault is not None:
            with self._cond:
                self.watchdog.trip(fault)

    def _release(self) -> None:
        if self.watchdog.started and self.database.nmt is not None:
            # a clean end: the valves neutral, then the nodes out of operational, so that they
            # wait for the next controller instead of latching a lost SYNC
            self._send_command(Command.neutral(len(self.boom.actuators)))
            self._nmt(nmt.ENTER_PRE_OPERATIONAL)
        if self.notifier is not None:
            self.notifier.stop()
            self.notifier = None
        if self._own_bus:
            self.bus.shutdown()
        if self.traffic is not None:
            self.traffic.stop()

    def _close(self) -> None:
        self._release()

    # ------------------------------------------------------------ extras
    @property
    def lateness(self) -> list[float]:
        """Real time: how late each cycle's SYNC went out against its schedule (s)."""
        return self.pacer.lateness

    @property
    def overruns(self) -> int:
        """Real time: cycles whose SYNC went out more than one period late (skipped slots)."""
        return self.pacer.overruns

    @property
    def fault(self) -> str | None:
        """The latched fault, or None."""
        return self.watchdog.fault

    @property
    def answered(self) -> bool:
        """Whether every frame due on this cycle's SYNC has answered it."""
        with self._cond:
            return self.watchdog.complete()

    @property
    def cycle(self) -> int:
        """Index of the current cycle (0 after the first SYNC)."""
        return self.watchdog.cycle

    @property
    def ignored(self) -> dict[str, int]:
        """Malformed frames counted and ignored, by kind."""
        with self._cond:
            return dict(self.watchdog.ignored)

    def freshness(self) -> dict[str, Freshness]:
        """Age of every received message's newest value, by message name."""
        with self._cond:
            return self.watchdog.freshness()

    def signal_freshness(self) -> dict[str, Freshness]:
        """Age of every bound signal's newest value, by role (``"q:lift"``, ``"p2:tilt_cylinder"``)."""
        with self._cond:
            return self.watchdog.signal_freshness()
