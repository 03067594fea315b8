"""The control loop's own cost and the real-time pacer's timing.

1. ``run_loop`` overhead: microseconds per cycle on a plant and a controller that do nothing,
   with and without recording and a hook, beside the same cycle written by hand.
2. Pacing at real time: ``CYCLES`` cycles of 10 ms through :class:`~breaker.plants.Pacer`;
   how late each cycle starts after its deadline (median, 99th percentile, max), the overruns,
   and the drift (the last cycle's start against its deadline: deadline-based pacing does not
   accumulate lateness). Run: ``.venv/bin/python benchmarks/loop.py``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from _timing import median_us  # before breaker: keeps benchmarks/can.py from shadowing python-can

import breaker
from breaker.plants import Pacer, Plant, run_loop
from breaker.signals import Command, SensorSample

CYCLES = 300
PERIOD = 0.01


class Idle(Plant):
    """A plant that does nothing: a fixed sample, commands ignored, a counter for a clock."""

    def __init__(self, boom: breaker.Boom):
        super().__init__(boom, PERIOD)
        z = np.zeros(len(boom.actuators))
        self.k = 0
        self.z = z

    def _read(self) -> SensorSample:
        return SensorSample(time=self.k * PERIOD, q=self.z, p1=self.z, p2=self.z)

    def _write(self, command: Command) -> None:
        pass

    def _advance(self) -> None:
        self.k += 1


class Still:
    """Always the same command."""

    def __init__(self, n: int):
        self.command = Command(np.zeros(n))

    def step(self, sample: SensorSample) -> Command:
        return self.command


def overhead(boom: breaker.Boom) -> None:
    n = 1000
    plant, ctrl = Idle(boom), Still(len(boom.actuators))

    def by_hand() -> None:
        for _ in range(n):
            s = plant.read()
            plant.write(ctrl.step(s))
            plant.advance()

    rows = {
        "hand-written cycle": by_hand,
        "run_loop, no recording": lambda: run_loop(plant, ctrl, n, record=False),
        "run_loop, recording + hook": lambda: run_loop(plant, ctrl, n, on_cycle=lambda s, c: None),
    }
    for name, fn in rows.items():
        us = median_us(fn, batches=20, batch=3) / n
        print(f"  {name:28s} {us:6.2f} us/cycle")


def pacing(boom: breaker.Boom) -> None:
    plant, ctrl = Idle(boom), Still(len(boom.actuators))
    starts: list[float] = []
    pacer = Pacer(1.0)
    t0 = time.monotonic()
    result = run_loop(plant, ctrl, CYCLES, record=False, pacer=pacer, on_cycle=lambda s, c: starts.append(time.monotonic()))
    late = (np.array(starts) - starts[0]) - np.arange(CYCLES) * PERIOD
    print(
        f"  {CYCLES} cycles at {PERIOD * 1e3:.0f} ms: late median {1e3 * statistics.median(late[1:]):.3f} ms, "
        f"p99 {1e3 * float(np.percentile(late[1:], 99)):.3f} ms, max {1e3 * float(late.max()):.3f} ms, "
        f"overruns {result.overruns}, drift at the end {1e3 * float(late[-1]):.3f} ms, "
        f"wall {time.monotonic() - t0:.3f} s for {CYCLES * PERIOD:.2f} s"
    )


def main() -> None:
    boom = breaker.load_boom("x88_540r")
    print("run_loop overhead (idle plant and controller):")
    overhead(boom)
    print("real-time pacing:")
    pacing(boom)


if __name__ == "__main__":
    main()
