"""The controller-side view of the bus: decoded frames, their freshness, and the watchdogs.

The :class:`Watchdog` is fed every received frame and told when a SYNC goes out; at the end of
each cycle it checks freshness, alive counters, heartbeats, node status and plausibility, and
latches the first fault with its reason. It has no thread and no bus of its own, so the live
driver and the offline log replay share it and judge a run identically.

Heartbeats (CiA 301 frames, 0x700 + node id) are parsed by python-canopen's NMT master per node
(:attr:`Watchdog.heartbeat_consumers`); the consumer time is counted in SYNC cycles.

Cycle bookkeeping: cycle ``k`` starts when SYNC ``k`` is sent. Every frame due on SYNC carries
the low four bits of the SYNC counter it answers, so the watchdog knows which cycle a value
belongs to even when it arrives late; a value is fresh in cycle ``k`` when it answers SYNC
``k``.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass

import can
import numpy as np
from canopen.emcy import EmcyConsumer
from canopen.nmt import NmtMaster

from breaker.errors import MalformedFrame
from breaker.plants.can import nmt
from breaker.plants.can.config import CanConfig
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.plausibility import Plausibility
from breaker.plants.can.roles import plausible_range
from breaker.signals import SensorSample

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Freshness:
    """How old one received message's newest value is.

    Attributes:
        message: Message name.
        age_cycles: Cycles since the SYNC its newest value answers (received at all: else None).
        age_s: The same in seconds.
        timestamp: Reception time stamp of the newest frame (s, the bus's clock), or None.
    """

    message: str
    age_cycles: int | None
    age_s: float | None
    timestamp: float | None


class Watchdog:
    """Decodes frames for the controller and latches the first fault.

    Args:
        database: The boom's message database.
        config: Limits of the watchdogs.
    """

    def __init__(self, database: CanDatabase, config: CanConfig):
        self.db = database
        self.cfg = config
        self.period = database.period
        self.cycle = -1
        #: The cycle this watchdog began watching in (a recovery's); slower frames are due from it.
        self.since = 0
        self.sync_counter = 0
        #: Malformed and ignored frames by kind (``unknown_id``, ``length``, ``decode``,
        #: ``error_frame``, ``remote``, ``own_id``).
        self.ignored: Counter[str] = Counter()
        self.frames = 0
        self.fault: str | None = None
        self.fault_cycle: int | None = None
        #: Wall-clock time (``time.time()``, the python-can time stamp clock) of the fault.
        self.fault_time: float | None = None
        #: The fault's time in the traffic log's clock (bus time in lock-step), from
        #: :attr:`log_clock`.
        self.fault_log_time: float | None = None
        #: The clock of the traffic log (the driver sets it; the wall clock by default).
        self.log_clock: Callable[[], float] = time.time
        #: Whether start-up is over: from then on a node leaving NMT operational is a fault
        #: (before, boot-up and pre-operational heartbeats are expected).
        self.started = False
        #: The newest NMT state each heartbeat reported, by heartbeat message name.
        self.nmt_states: dict[str, int] = {}
        #: python-canopen's EMCY consumer per emergency message received (its log, active errors).
        self.emcy: dict[str, EmcyConsumer] = {}
        #: Heartbeats that announced a boot-up (a node restarted) since start-up.
        self.booted: set[str] = set()
        #: The heartbeat consumer: python-canopen's NMT master view of each node whose heartbeat
        #: is the CiA 301 frame (0x700 + node id, one byte), by heartbeat message name; it parses
        #: the state (toggle bit masked) and keeps the node's NMT state and last time stamp. The
        #: consumer time is judged here in SYNC cycles (:meth:`end_cycle`), never by a timer, so a
        #: lock-step run and its replay judge it alike.
        self.heartbeat_consumers: dict[str, NmtMaster] = {}
        for m in database.heartbeats:
            if 0x701 <= m.frame_id <= 0x77F and m.length == 1 and not m.is_extended_frame:
                master = NmtMaster(m.frame_id - 0x700)
                master.add_heartbeat_callback(functools.partial(self._heartbeat_state, m.name))
                self.heartbeat_consumers[m.name] = master
        self._values: dict[str, dict[str, float]] = {}
        self._value_cycle: dict[str, int] = {}
        self._rx_cycle: dict[str, int] = {}
        self._rx_time: dict[str, float] = {}
        self._counter: dict[str, int] = {}
        self._counter_since: dict[str, int] = {}
        self._on_sync = {m.name for m in database.on_sync}
        self._every = {m.name: n for m, n in database.periodic}
        self._heartbeats = {m.name for m in database.heartbeats}
        self._emcy = {m.name for m in database.emergencies}
        self._tx_ids = {m.frame_id for m in database.transmitted}
        self._hb_limit = max(1, math.ceil(config.heartbeat_timeout_s / self.period - 1e-9))
        self._malformed_cycles: dict[int, deque[int]] = {}
        self._malformed_window = max(1, math.ceil(config.malformed_window_s / self.period - 1e-9))
        self._q_prev: np.ndarray | None = None
        self._q_prev_cycle: np.ndarray | None = None
        enc_scale = []
        for msg, sig in database.q_signals:
            enc_scale.append(abs(database.message(msg).get_signal_by_name(sig).scale))
        self._q_count = np.array(enc_scale)
        self._status_bindings = [
            b for b in database.bindings if b.role in ("device_status", "valve_fault", "error_code")
        ]
        self._hammer = [(b.message, b.signal) for b in database.bindings if b.role == "hammer_actual"]
        self._enabled = [(b.message, b.signal) for b in database.bindings if b.role == "valve_enabled"]
        self._last_hammer_cmd = -(1 << 30)
        #: The cycle of the last enabled valve command (a recovery's watchdog inherits it).
        self.last_enable_cmd = -(1 << 30)
        #: The offset-at-standby and frozen-value checks.
        self.plausibility = Plausibility(database, config)
        self._p_messages = [m for m, _ in database.p1_signals + database.p2_signals]
        self._ranges = {}
        for b in database.bindings:
            if b.role in ("p1", "p2", "extra"):
                s = database.message(b.message).get_signal_by_name(b.signal)
                self._ranges[(b.message, b.signal)] = plausible_range(s)

    # ------------------------------------------------------------ feeding
    def begin_cycle(self, sync_counter: int) -> None:
        """A SYNC with this counter (1..240) was sent: cycle ``k + 1`` starts."""
        self.cycle += 1
        self.sync_counter = int(sync_counter)
        if self.cycle == 0:
            for name in self._heartbeats:
                self._rx_cycle.setdefault(name, 0)

    def on_frame(self, msg: can.Message) -> None:
        """Take one received frame. Malformed frames are counted in :attr:`ignored`."""
        self.frames += 1
        if msg.is_error_frame:
            self.ignored["error_frame"] += 1
            return
        if msg.is_remote_frame:
            self.ignored["remote"] += 1
            return
        if not msg.is_extended_id and msg.arbitration_id in self._tx_ids:
            self.ignored["own_id"] += 1
            return
        try:
            d = self.db.decode(msg.arbitration_id, msg.data, msg.is_extended_id)
        except MalformedFrame as err:
            self.ignored[err.kind] += 1
            if err.kind != "unknown_id":
                self._malformed(msg.arbitration_id, err.kind)
            return
        name = d.message.name
        cycle = max(self.cycle, 0)
        if not d.crc_ok:
            self.trip(f"{name} (0x{d.message.frame_id:03X}): bad CRC")
            return
        self._rx_cycle[name] = cycle
        self._rx_time[name] = float(msg.timestamp)
        if name in self._heartbeats:
            hb = self.heartbeat_consumers.get(name)
            if hb is not None and len(msg.data) == 1:
                hb.on_heartbeat(msg.arbitration_id, bytes(msg.data), msg.timestamp)  # type: ignore[no-untyped-call]
            else:
                self._heartbeat_state(name, int(next(iter(d.values.values()))))
            return
        if name in self._emcy:
            if len(msg.data) == 8:  # CiA 301 EMCY: python-canopen's consumer parses it
                consumer = self.emcy.setdefault(name, EmcyConsumer())  # type: ignore[no-untyped-call]
                consumer.on_emcy(msg.arbitration_id, bytes(msg.data), msg.timestamp)  # type: ignore[no-untyped-call]
                entry = consumer.log[-1]
                code, desc = entry.code, f" ({entry.get_desc()})" if entry.get_desc() else ""
            else:
                code, desc = int(d.values[self._role_signal(name, "emcy_code")]), ""
            if code != 0:
                self.trip(f"{name} (0x{d.message.frame_id:03X}): emergency, error code 0x{code:04X}{desc}")
            return
        answered = cycle
        if d.counter is not None and name in self._on_sync:
            if self._counter.get(name) != d.counter:
                self._counter[name] = d.counter
                self._counter_since[name] = cycle
            answered = cycle - ((self.sync_counter - d.counter) & 0x0F)
        if answered >= self._value_cycle.get(name, -(1 << 30)):
            self._values[name] = dict(d.values)
            self._value_cycle[name] = answered

    def _heartbeat_state(self, name: str, state: int) -> None:
        """A heartbeat reported this NMT state (CiA 301)."""
        self.nmt_states[name] = state
        if state == nmt.BOOT_UP:  # a node (re)booted: it announces itself once (1017h may be 0)
            self.booted.add(name)
        if self.started and state != nmt.OPERATIONAL:
            frame_id = self.db.message(name).frame_id
            self.trip(
                f"{name} (0x{frame_id:03X}): node in NMT state {state} ({nmt.state_name(state)}), "
                f"not operational ({nmt.OPERATIONAL})"
            )

    def _malformed(self, frame_id: int, kind: str) -> None:
        """A malformed frame under one of the boom's identifiers: latches a fault when they repeat."""
        recent = self._malformed_cycles.setdefault(frame_id, deque())
        c = max(self.cycle, 0)
        recent.append(c)
        while recent and c - recent[0] >= self._malformed_window:
            recent.popleft()
        if len(recent) > self.cfg.malformed_limit:
            name = self.db.message(frame_id).name
            self.trip(
                f"{name} (0x{frame_id:03X}): {len(recent)} malformed frames ({kind}) within "
                f"{self._malformed_window} cycles (limit {self.cfg.malformed_limit})"
            )

    def _role_signal(self, message: str, role: str) -> str:
        for b in self.db.bindings:
            if b.message == message and b.role == role:
                return b.signal
        raise KeyError(role)

    def note_command(self, enable: bool, hammer_on: bool) -> None:
        """The controller sent a valve command in the current cycle (as it went on the wire)."""
        if enable:
            self.last_enable_cmd = self.cycle
        if enable and hammer_on:
            self._last_hammer_cmd = self.cycle

    def alive(self, since: int = -(1 << 30)) -> bool:
        """Whether every node's heartbeat came within the heartbeat consumer time (any state),
        and after cycle ``since``."""
        c = self.cycle
        return all(
            c - (got := self._rx_cycle.get(n, -(1 << 30))) <= self._hb_limit and got > since for n in self._heartbeats
        )

    def complete(self) -> bool:
        """Whether every frame due on this SYNC has answered it."""
        c = self.cycle
        return all(self._value_cycle.get(n) == c for n in self._on_sync)

    def trip(self, reason: str) -> None:
        """Latch a fault (the first reason is kept)."""
        if self.fault is None:
            self.fault = reason
            self.fault_cycle = self.cycle
            self.fault_time = time.time()
            self.fault_log_time = self.log_clock()
            log.warning("CAN fault in cycle %d: %s", self.cycle, reason)

    # ------------------------------------------------------------ checks
    def end_cycle(self) -> None:
        """Run every check for the current cycle; latches the first fault found."""
        c = self.cycle
        limit = self.cfg.stale_cycles
        for name in sorted(self._on_sync):
            got = self._value_cycle.get(name)
            missing = c + 1 if got is None else c - got
            if missing <= limit:
                continue
            frame_id = self.db.message(name).frame_id
            last_rx = self._rx_cycle.get(name)
            if last_rx is None or c - last_rx > limit:
                n = c + 1 if last_rx is None else c - last_rx
                self.trip(f"{name} (0x{frame_id:03X}): missing for {n} cycles (limit {limit})")
            elif c - self._counter_since.get(name, c) > limit:
                self.trip(
                    f"{name} (0x{frame_id:03X}): alive counter stopped at {self._counter[name]} "
                    f"for {c - self._counter_since[name]} cycles (limit {limit})"
                )
            else:
                self.trip(
                    f"{name} (0x{frame_id:03X}): stale, newest frame answers the SYNC {missing} "
                    f"cycles ago (limit {limit})"
                )
        for name, every in self._every.items():
            if name in self._on_sync:
                continue
            last = self._rx_cycle.get(name, self.since)
            if c - last > (limit + 1) * every:
                frame_id = self.db.message(name).frame_id
                self.trip(
                    f"{name} (0x{frame_id:03X}): missing for {c - last} cycles "
                    f"(period {every}, limit {(limit + 1) * every})"
                )
        for name in sorted(self._heartbeats):
            last = self._rx_cycle.get(name, self.since)
            if c - last > self._hb_limit:
                frame_id = self.db.message(name).frame_id
                self.trip(
                    f"{name} (0x{frame_id:03X}): heartbeat lost, none for {(c - last) * self.period * 1e3:.0f} ms "
                    f"(limit {self.cfg.heartbeat_timeout_s * 1e3:.0f} ms)"
                )
        self._check_status()
        self._check_feedback()
        self._check_plausible()

    def _check_feedback(self) -> None:
        """The valve node must not run the hammer or the valves that nobody asked for."""
        window = self.cfg.stale_cycles + 1
        for (msg, sig), last, what in (
            *((h, self._last_hammer_cmd, "hammer valve reports on") for h in self._hammer),
            *((e, self.last_enable_cmd, "valves report enabled") for e in self._enabled),
        ):
            if self._value_cycle.get(msg) != self.cycle:
                continue
            if self._values[msg][sig] == 1 and self.cycle - last > window:
                self.trip(f"{msg}: {what} although not commanded for {self.cycle - max(last, -1)} cycles")

    def _check_status(self) -> None:
        for b in self._status_bindings:
            vals = self._values.get(b.message)
            if vals is None:
                continue
            v = int(vals[b.signal])
            if b.role == "device_status" and v != 0:
                self.trip(f"{b.message}: device reports error flags 0x{v:X}")
            elif b.role == "valve_fault" and v != 0:
                code = self._values[b.message].get(self._role_signal(b.message, "error_code"), 0)
                self.trip(f"{b.message}: valve node latched its safe state, error code 0x{int(code):04X}")
            elif b.role == "error_code" and v != 0:
                self.trip(f"{b.message}: valve node error code 0x{v:04X}")

    def _check_plausible(self) -> None:
        for (msg, sig), (lo, hi) in self._ranges.items():
            vals = self._values.get(msg)
            if vals is None or (self._value_cycle.get(msg) != self.cycle and msg in self._on_sync):
                continue
            v = vals[sig]
            if math.isnan(v):
                continue  # marked not available by the device
            if not lo <= v <= hi:
                self.trip(f"{msg}.{sig} = {v:.6g} outside the plausible range [{lo:.6g}, {hi:.6g}]")
        q, q_cycle = self._q_with_cycles()
        boom = self.db.boom
        have = np.isfinite(q)
        m = self.cfg.joint_margin_rad
        for j in np.flatnonzero(have):
            if not boom.q_lower[j] - m <= q[j] <= boom.q_upper[j] + m:
                self.trip(
                    f"encoder of joint '{boom.joint_names[j]}' reads {q[j]:.4f} rad, outside the joint "
                    f"limits [{boom.q_lower[j]:.4f}, {boom.q_upper[j]:.4f}] rad by more than {m} rad"
                )
        if self._q_prev is not None and self._q_prev_cycle is not None:
            for j in np.flatnonzero(have & np.isfinite(self._q_prev)):
                dc = q_cycle[j] - self._q_prev_cycle[j]
                if dc <= 0:
                    continue
                allowed = self.cfg.jump_margin * boom.v_max[j] * dc * self.period + 2 * self._q_count[j]
                step = abs(q[j] - self._q_prev[j])
                if step > allowed:
                    self.trip(
                        f"encoder of joint '{boom.joint_names[j]}' jumped {step:.4f} rad in {dc} cycle(s); "
                        f"at most {allowed:.4f} rad ({self.cfg.jump_margin} x v_max {boom.v_max[j]:.3g} rad/s)"
                    )
        self._q_prev, self._q_prev_cycle = q, q_cycle
        self._check_pressures(q)

    def _check_pressures(self, q: np.ndarray) -> None:
        """The frozen-value check every cycle; the offset check while at standby."""
        pl = self.plausibility
        p = np.array([self._value(m, s) for m, s in self.db.p1_signals + self.db.p2_signals])
        fresh = np.array([self._value_cycle.get(m) == self.cycle for m in self._p_messages])
        why = pl.frozen(p, fresh)
        if why is not None:
            self.trip(why)
        if self.cycle - self.last_enable_cmd <= self.cfg.standby_settle_cycles:
            pl.end_standby()
            return
        if not fresh.all():
            return
        m = len(self.db.p1_signals)
        why = pl.standby(q, p[:m], p[m:], self._q_count, at_boot=self.last_enable_cmd < -(1 << 29))
        if why is not None:
            self.trip(why)

    # ------------------------------------------------------------ results
    def _value(self, msg: str, sig: str) -> float:
        vals = self._values.get(msg)
        return float("nan") if vals is None else float(vals[sig])

    def _q_with_cycles(self) -> tuple[np.ndarray, np.ndarray]:
        q = np.array([self._value(m, s) for m, s in self.db.q_signals])
        cyc = np.array([self._value_cycle.get(m, -1) for m, _ in self.db.q_signals])
        return q, cyc

    def sample(self) -> SensorSample:
        """The newest values as a sensor sample, timed by the current cycle."""
        q = np.array([self._value(m, s) for m, s in self.db.q_signals])
        p1 = np.array([self._value(m, s) for m, s in self.db.p1_signals])
        p2 = np.array([self._value(m, s) for m, s in self.db.p2_signals])
        hammer = any(self._value(m, s) == 1.0 for m, s in self._hammer)
        extra = {key: self._value(m, s) for m, s, key in self.db.extra_signals}
        return SensorSample(
            time=max(self.cycle, 0) * self.period,
            q=q,
            p1=p1,
            p2=p2,
            hammer_on=hammer,
            fault=self.fault,
            extra=extra,
        )

    def signal_freshness(self) -> dict[str, Freshness]:
        """Age of every bound signal's newest value, by role (``"q:lift"``, ``"p1:lift_cylinder"``,
        ``"extra:supply_pressure_pa"``, ...); a signal is as fresh as the frame that carries it."""
        per_message = self.freshness()
        out = {}
        for b in self.db.bindings:
            if b.role in ("q", "p1", "p2", "extra", "hammer_actual", "valve_enabled") and b.message in per_message:
                key = b.role if b.target is None else f"{b.role}:{b.target}"
                out[key] = per_message[b.message]
        return out

    def freshness(self) -> dict[str, Freshness]:
        """Age of every received message's newest value, by message name."""
        out = {}
        for m in self.db.received:
            got = self._value_cycle.get(m.name, self._rx_cycle.get(m.name))
            if m.name in self._heartbeats or m.name in self._emcy:
                got = self._rx_cycle.get(m.name) if m.name in self._rx_time else None
            age = None if got is None else self.cycle - got
            out[m.name] = Freshness(
                m.name, age, None if age is None else age * self.period, self._rx_time.get(m.name)
            )
        return out
