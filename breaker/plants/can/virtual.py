"""A plant put behind the virtual CAN bus in one call: the simulator as nodes, the driver in front."""

from __future__ import annotations

import dataclasses
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from breaker.errors import InvalidParameter
from breaker.plants.can.config import CanConfig
from breaker.plants.can.database import CanDatabase
from breaker.plants.can.driver import CanPlant
from breaker.plants.can.node import VirtualBoomNode
from breaker.plants.plant import Plant


@contextmanager
def virtual_can(
    plant: Plant,
    *,
    log_path: str | Path | None = None,
    channel: str | None = None,
    config: CanConfig | None = None,
) -> Iterator[CanPlant]:
    """Stand ``plant`` on a fresh in-process virtual bus and yield the CAN driver talking to it.

    The controller then runs on the driver exactly as on the machine, lock-step clocked (SYNC
    out, every node's answer back) so it runs as fast as the plant allows. Both ends are closed
    on exit; ``plant`` itself is not.

    Args:
        plant: The simulated boom (its control period must be the DBC's SYNC period).
        log_path: Record all traffic to this file (``.blf``, ``.asc``, ``.log``).
        channel: The virtual bus name; a fresh unique one when None.
        config: Further settings; ``channel``, ``log_path`` and lock-step clocking override it.

    Raises:
        InvalidParameter: The plant's control period differs from the SYNC period.
    """
    db = CanDatabase.for_boom(plant.boom)
    if abs(plant.control_period - db.period) > 1e-12:
        raise InvalidParameter(
            "plant.control_period", plant.control_period, f"the CAN layout's SYNC period {db.period} s ({db.path})"
        )
    base = config or CanConfig()
    cfg = dataclasses.replace(
        base,
        interface="virtual",
        channel=channel or f"breaker-{uuid.uuid4().hex[:12]}",
        realtime=False,
        log_path=None if log_path is None else str(log_path),
    )
    with VirtualBoomNode(plant, database=db, config=cfg):
        driver = CanPlant(plant.boom, cfg, database=db)
        with driver:
            yield driver
