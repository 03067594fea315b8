"""Drive the simulated boom over the virtual CAN bus, record the traffic, read it back.

Run: .venv/bin/python examples/can_virtual_boom.py

The simulator stands on python-can's in-process virtual bus as the boom's nodes (encoders,
pressure node, valve node); the CAN driver in front of it is the same one that talks to the
machine over socketcan, PCAN or Kvaser (change ``CanConfig.interface`` and ``channel``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

import breaker
from breaker.plants.can import CanConfig, CanPlant, VirtualBoomNode, read_log
from breaker.plants.sim import Simulator
from breaker.signals import Command


def main() -> None:
    """Move the lift joint for one second, then print what crossed the bus."""
    boom = breaker.load_boom("x88_540r")
    log_path = Path(tempfile.mkdtemp()) / "run.blf"
    config = CanConfig(interface="virtual", channel="example", realtime=False, log_path=str(log_path))
    with VirtualBoomNode(Simulator(boom, seed=0), config=config), CanPlant(boom, config) as plant:
        for _ in range(100):
            sample = plant.read()
            spool = np.zeros(len(boom.actuators))
            spool[1] = 0.5  # lift cylinder out at half travel
            plant.write(Command(spool))
            plant.advance()
        print(f"after {sample.time:.2f} s: q = {np.round(sample.q, 4)} rad, "
              f"lift p_A = {sample.p1[1] / 1e5:.1f} bar, fault: {sample.fault}")
        print(f"freshness of the lift encoder: {plant.freshness()['EncoderLiftPosition'].age_s} s")
    frames = list(read_log(log_path))
    print(f"{len(frames)} frames logged to {log_path} ({plant.sent} sent, {plant.watchdog.frames} received)")


if __name__ == "__main__":
    main()
