"""Control-cycle time over the virtual CAN bus beside the direct simulator loop.

Run: .venv/bin/python benchmarks/can.py

For each shipped boom: the median time of one control cycle (read, controller step, write,
advance) with the simulator called directly, and with the same simulator standing on python-can's
in-process virtual bus as a VirtualBoomNode behind the CanPlant driver (lock-step clocking: SYNC
out, every node's answer back). Also the encode/decode cost of one cycle's frames. The ratio is
what the bus path costs on top of the simulation; the real machine's cycle is 10 ms.

``--two-process CYCLES``: ``breaker can-bus``, ``breaker sim-node`` and ``breaker drive`` as three
processes on 127.0.0.1; prints drive's real-time report (SYNC lateness p50/p99/max, deadline
misses, overruns) beside the load average.
"""

from __future__ import annotations

import statistics
import time
import uuid

import numpy as np
from _timing import median_us  # before breaker: keeps benchmarks/can.py from shadowing python-can

import breaker
from breaker.plants.can import CanConfig, CanDatabase, CanPlant, VirtualBoomNode
from breaker.plants.plant import Plant
from breaker.plants.sim import Simulator
from breaker.signals import Command, SensorSample


class Hold:
    """A saturated P law towards a posture on the measured angles."""

    def __init__(self, goal: np.ndarray):
        self.goal = goal

    def step(self, s: SensorSample) -> Command:
        return Command(np.clip(2.0 * (self.goal - s.q), -1.0, 1.0), enable=True)


def cycle_times(plant: Plant, ctrl: Hold, n: int) -> list[float]:
    """Seconds per cycle, one value per cycle (after 20 warm-up cycles)."""
    out = []
    for k in range(n + 20):
        t0 = time.perf_counter()
        plant.write(ctrl.step(plant.read()))
        plant.advance()
        if k >= 20:
            out.append(time.perf_counter() - t0)
    return out


def bench(name: str, n: int = 400) -> None:
    """Time one boom and print its row."""
    boom = breaker.load_boom(name)
    goal = boom.q_lower + 0.4 * (boom.q_upper - boom.q_lower)
    direct = cycle_times(Simulator(boom, seed=0), Hold(goal), n)
    cfg = CanConfig(channel=f"bench-{uuid.uuid4().hex[:8]}", realtime=False)
    with VirtualBoomNode(Simulator(boom, seed=0), config=cfg), CanPlant(boom, cfg) as plant:
        over_can = cycle_times(plant, Hold(goal), n)
        assert plant.fault is None, plant.fault
    d_us = 1e6 * statistics.median(direct)
    c_us = 1e6 * statistics.median(over_can)
    p95 = 1e6 * float(np.percentile(over_can, 95))
    print(f"{name:<12}{d_us:>12.0f}{c_us:>12.0f}{p95:>12.0f}{c_us / d_us:>9.2f}x{(c_us - d_us):>12.0f}")


def bench_codec() -> None:
    """Encode and decode of one cycle's frames (the driver's and the node's share)."""
    boom = breaker.load_boom("x88_540r")
    db = CanDatabase.for_boom(boom)
    frames = [(m, db.encode(m, {}, 3)) for m in db.on_sync]

    def encode() -> None:
        for m, _ in frames:
            db.encode(m, {}, 3)

    def decode() -> None:
        for m, data in frames:
            db.decode(m.frame_id, data)

    print(f"codec: {len(frames)} frames due per SYNC: encode {median_us(encode, batches=50):.0f} us, "
          f"decode {median_us(decode, batches=50):.0f} us per cycle")


def bench_two_process(cycles: int) -> None:
    """The controller in real time against sim-node in another process, over the loopback bus."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    cli = [sys.executable, "-m", "breaker.cli"]
    procs = []

    def start(*args: str) -> subprocess.Popen[str]:
        p = subprocess.Popen([*cli, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        procs.append(p)
        return p

    def line_with(p: subprocess.Popen[str], text: str) -> str:
        assert p.stdout is not None
        for _ in range(10_000):
            line = p.stdout.readline()
            if not line:
                break
            if text in line:
                return line
        raise RuntimeError(f"no line with {text!r}")

    try:
        bus = start("can-bus", "--port", "0")
        url = line_with(bus, "--channel").split("--channel ", 1)[1].strip()
        node = start("sim-node", "--interface", "remote", "--channel", url)
        line_with(node, "answering SYNC")
        drive = start("drive", "--interface", "remote", "--channel", url, "--cycles", str(cycles))
        report = json.loads(line_with(drive, "drive: report ").split("drive: report ", 1)[1])
        drive.wait(60)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                p.wait(30)
    lat = report["lateness"]
    print(f"two processes over python-can-remote, {report['cycles']} cycles of {report['period_ms']} ms: "
          f"SYNC lateness p50 {lat['p50_ms']} ms, p99 {lat['p99_ms']} ms, max {lat['max_ms']} ms; "
          f"deadline misses {lat['deadline_misses']}, overruns {report['overruns']}, fault {report['fault']}; "
          f"scheduler: {report['scheduler_refused'] or 'SCHED_FIFO and affinity granted'}; load {os.getloadavg()[0]:.1f}")


def main() -> None:
    """Print the table (or, with ``--two-process N``, the real-time two-process figures)."""
    import sys

    if len(sys.argv) == 3 and sys.argv[1] == "--two-process":
        bench_two_process(int(sys.argv[2]))
        return
    print(f"{'boom':<12}{'direct us':>12}{'CAN us':>12}{'CAN p95':>12}{'ratio':>10}{'bus us':>12}")
    for name in ("x88_540r", "mc_compact"):
        bench(name)
    bench_codec()


if __name__ == "__main__":
    main()
