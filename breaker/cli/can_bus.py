"""``breaker can-bus``: a CAN bus for processes on this machine (python-can-remote, loopback)."""

from __future__ import annotations

import argparse
import signal
import threading

from breaker.cli._args import port_number, positive_seconds
from breaker.plants.can.loopback import BusServer
from breaker.plants.can.realtime import request_real_time

NAME = "can-bus"
HELP = "serve a CAN bus on 127.0.0.1 for sim-node, run --can and drive in other processes (--interface remote)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker can-bus``."""
    parser.add_argument("--port", type=port_number, default=54701, help="TCP port on 127.0.0.1 (0: any free port)")
    parser.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority asked for, 0: none")
    parser.add_argument("--duration", type=positive_seconds, help="stop after this many seconds (default: until a signal)")


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM (or ``--duration``); print the channel to connect to."""
    done = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        done.set()

    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    for line in request_real_time(args.priority, pin=False):
        print(f"can-bus: {line}", flush=True)
    try:
        with BusServer(port=args.port) as server:
            print(f"can-bus: --interface remote --channel {server.url}", flush=True)
            done.wait(args.duration)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0
