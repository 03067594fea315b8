"""``breaker can-bus``: a CAN bus for processes on this machine (python-can-remote, loopback)."""

from __future__ import annotations

import argparse

from breaker.cli._args import port_number, positive_seconds, serving
from breaker.plants.can.loopback import BusServer

NAME = "can-bus"
HELP = "serve a CAN bus on 127.0.0.1 for sim-node, run --can and drive in other processes (--interface remote)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker can-bus``."""
    parser.add_argument("--port", type=port_number, default=54701, help="TCP port on 127.0.0.1 (0: any free port)")
    parser.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority asked for, 0: none")
    parser.add_argument("--duration", type=positive_seconds, help="stop after this many seconds (default: until a signal)")


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM (or ``--duration``); print the channel to connect to."""
    with serving("can-bus", args.priority) as done, BusServer(port=args.port) as server:
        print(f"can-bus: --interface remote --channel {server.url}", flush=True)
        done.wait(args.duration)
    return 0
