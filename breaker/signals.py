"""The data that crosses the plant boundary once per control cycle.

A controller reads a :class:`SensorSample` and answers with a :class:`Command`; the simulator and
the CAN driver produce and consume exactly these, so a controller cannot tell them apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SensorSample:
    """One sample of the boom's sensors.

    Attributes:
        time: Sample time (s), monotonic, from the plant's clock.
        q: Joint angles (rad), URDF joint order.
        p1: Piston-side (port A) pressure per actuator (Pa), actuator order.
        p2: Rod-side (port B) pressure per actuator (Pa).
        hammer_on: Whether the hammer valve reports on.
        fault: The latched plant fault, or None while healthy. Once set the plant holds the
            safe state (valves neutral, hammer off) and ignores commands.
        extra: Further measured values by name (e.g. ``"supply_pressure_pa"``).
    """

    time: float
    q: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    hammer_on: bool = False
    fault: str | None = None
    extra: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """One cycle's command to the valves.

    Attributes:
        spool: Spool set-point per actuator, a fraction of full travel in [-1, 1]; positive
            extends a cylinder (motor: turns the joint positive).
        hammer_on: Switch the hammer on.
        enable: False drives every spool to neutral (the safe state) whatever ``spool`` says.
    """

    spool: np.ndarray
    hammer_on: bool = False
    enable: bool = True

    @staticmethod
    def neutral(n: int) -> Command:
        """All spools neutral, hammer off, valves disabled."""
        return Command(np.zeros(n), hammer_on=False, enable=False)
