"""Settings of the CAN driver and the virtual boom node: which bus, how strict the watchdogs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can

from breaker.errors import InvalidParameter, PlantError


@dataclass(frozen=True)
class CanConfig:
    """How to reach the boom's bus and when to give up on it.

    Attributes:
        interface: Any python-can interface name (``"socketcan"``, ``"pcan"``, ``"kvaser"``,
            ``"virtual"``, ...).
        channel: The interface's channel (``"can0"``, ``"PCAN_USBBUS1"``, ``0``, a virtual
            bus name).
        bitrate: Bit rate (bit/s); the DBC's ``Baudrate`` when None. Ignored by interfaces
            that do not set it (virtual, socketcan).
        realtime: Pace the cycle by the wall clock (a real machine). False runs lock-step:
            each cycle sends SYNC and goes on as soon as every node answered (a simulated node
            in the same process or on the same host), so tests do not wait real time.
        stale_cycles: A frame due every cycle may be missing, late or repeat its alive counter
            for at most this many cycles; one more latches the fault.
        reply_timeout_s: Longest wait for the answers to one SYNC (s). In real time the wait
            also ends at the next cycle's start.
        startup_timeout_s: Longest wait for the first complete set of answers (s).
        heartbeat_timeout_s: Heartbeat consumer time (s): a node silent for longer is lost.
        sdo_timeout_s: Longest wait for one SDO answer while the nodes are configured at start
            (s); no retry (python-canopen's client).
        jump_margin: An encoder may move at most ``jump_margin`` times the joint's URDF
            velocity limit between two samples (plus two counts).
        joint_margin_rad: An encoder may read at most this far outside its joint's limits (rad).
        malformed_limit: Malformed frames (wrong length, undecodable) tolerated under one of the
            boom's identifiers within ``malformed_window_s``; one more latches a fault.
        malformed_window_s: The window of ``malformed_limit`` (s).
        overrun_limit: In real time, a cycle that starts more than one period late is an
            overrun (the missed cycles are skipped, never sent in a burst); more than this many
            within ``overrun_window`` cycles latch a fault.
        overrun_window: The window of ``overrun_limit`` (cycles).
        standby_settle_cycles: Cycles after the last enabled valve command before the boom counts
            as at standby (the pressures settle), for the standby offset check
            (:mod:`breaker.plants.can.plausibility`).
        standby_min_samples: Samples of a still boom at standby before the offset check judges
            (the first sample at boot, before any valve command was enabled).
        gravity_uncertainty: The model's gravity load may be off by this fraction at standby.
        offset_limit_pa: A transducer offset accepted at standby (Pa); beyond it (plus noise,
            model uncertainty and static friction) the driver refuses to go on.
        frozen_window: Readings over which a pressure's noise is estimated (cycles).
        frozen_noise_fraction: A pressure whose noise over the window is below this fraction of
            its transducer's noise is frozen.
        pressure_noise_pa: Transducer noise (Pa, one standard deviation) for pressure signals
            without a ``SensorNoise`` DBC attribute; None: those are not checked for freezing.
        log_path: Record all traffic to this file (``.blf``, ``.asc``, ``.log`` candump, ...).
        bus_kwargs: Further keyword arguments for ``can.Bus``.
    """

    interface: str = "virtual"
    channel: str | int = "breaker"
    bitrate: int | None = None
    realtime: bool = True
    stale_cycles: int = 2
    reply_timeout_s: float = 0.5
    startup_timeout_s: float = 2.0
    heartbeat_timeout_s: float = 0.3
    sdo_timeout_s: float = 0.5
    jump_margin: float = 2.0
    joint_margin_rad: float = 0.1
    malformed_limit: int = 2
    malformed_window_s: float = 1.0
    overrun_limit: int = 3
    overrun_window: int = 100
    standby_settle_cycles: int = 20
    standby_min_samples: int = 10
    gravity_uncertainty: float = 0.3
    offset_limit_pa: float = 5.0e5
    frozen_window: int = 50
    frozen_noise_fraction: float = 0.1
    pressure_noise_pa: float | None = None
    log_path: str | None = None
    bus_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.stale_cycles, int) or self.stale_cycles < 0:
            raise InvalidParameter("stale_cycles", self.stale_cycles, "an integer >= 0 (SYNC cycles)")
        for name in ("reply_timeout_s", "startup_timeout_s", "heartbeat_timeout_s", "sdo_timeout_s", "jump_margin"):
            value = getattr(self, name)
            if not value > 0.0:
                raise InvalidParameter(name, value, "a positive number")
        if not isinstance(self.malformed_limit, int) or self.malformed_limit < 0:
            raise InvalidParameter("malformed_limit", self.malformed_limit, "an integer >= 0")
        if not isinstance(self.overrun_limit, int) or self.overrun_limit < 0:
            raise InvalidParameter("overrun_limit", self.overrun_limit, "an integer >= 0")
        if not isinstance(self.overrun_window, int) or self.overrun_window < 1:
            raise InvalidParameter("overrun_window", self.overrun_window, "an integer >= 1 (cycles)")
        if not self.malformed_window_s > 0.0:
            raise InvalidParameter("malformed_window_s", self.malformed_window_s, "a positive number (s)")
        if not self.joint_margin_rad >= 0.0:
            raise InvalidParameter("joint_margin_rad", self.joint_margin_rad, "an angle >= 0 (rad)")
        if not isinstance(self.standby_settle_cycles, int) or self.standby_settle_cycles < 0:
            raise InvalidParameter("standby_settle_cycles", self.standby_settle_cycles, "an integer >= 0 (cycles)")
        if not isinstance(self.standby_min_samples, int) or self.standby_min_samples < 1:
            raise InvalidParameter("standby_min_samples", self.standby_min_samples, "an integer >= 1 (cycles)")
        if not isinstance(self.frozen_window, int) or self.frozen_window < 3:
            raise InvalidParameter("frozen_window", self.frozen_window, "an integer >= 3 (cycles)")
        for name in ("gravity_uncertainty", "offset_limit_pa"):
            if not getattr(self, name) >= 0.0:
                raise InvalidParameter(name, getattr(self, name), "a number >= 0")
        if not 0.0 < self.frozen_noise_fraction < 1.0:
            raise InvalidParameter("frozen_noise_fraction", self.frozen_noise_fraction, "in (0, 1)")
        if self.pressure_noise_pa is not None and not self.pressure_noise_pa > 0.0:
            raise InvalidParameter("pressure_noise_pa", self.pressure_noise_pa, "a noise > 0 Pa or None")
        if self.bitrate is not None and self.bitrate <= 0:
            raise InvalidParameter("bitrate", self.bitrate, "a positive bit rate (bit/s) or None (the DBC's)")


def open_bus(config: CanConfig, bitrate: int) -> can.BusABC:
    """A python-can bus for the configuration.

    Raises:
        PlantError: python-can cannot open the interface (python-can's error is chained).
    """
    kwargs: dict[str, Any] = dict(config.bus_kwargs)
    if config.interface not in ("virtual", "socketcan"):
        kwargs.setdefault("bitrate", bitrate)
    try:
        return can.Bus(interface=config.interface, channel=config.channel, **kwargs)
    except (can.CanError, ImportError, ValueError, OSError) as err:
        raise PlantError(
            f"cannot open CAN interface {config.interface!r} channel {config.channel!r}: {err}"
        ) from err
