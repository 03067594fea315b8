"""``breaker serve [--boom PATH] [--site FILE]``: the operator page over the simulated boom."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys

import numpy as np

from breaker.cli._args import non_negative, port_number, positive_seconds
from breaker.kinematics.site_poses import resolve_poses
from breaker.model import DEFAULT_BOOM, Boom, Site, default_site, load_boom, load_site
from breaker.plants.plant import Plant
from breaker.viz import Preview
from breaker.web import OperatorServer, Session
from breaker.web.operator import simulated_machine

NAME = "serve"
HELP = "serve the operator page (grid, start, stop, live state, 3-D view) over the simulated boom"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker serve``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", help="site TOML file (default: the shipped site of a shipped boom)")
    parser.add_argument(
        "--host", default="127.0.0.1",
        help="address to listen on (beyond loopback: TLS, from --cert/--key or a generated self-signed pair)",
    )
    parser.add_argument("--port", type=port_number, default=8000, help="TCP port (0: any free port)")
    parser.add_argument("--cert", metavar="PEM", help="TLS certificate (with --key)")
    parser.add_argument("--key", metavar="PEM", help="TLS private key of --cert")
    parser.add_argument(
        "--audit-log", metavar="FILE", default="breaker-audit.jsonl",
        help="file the operator actions are appended to (time, client, action, result)",
    )
    parser.add_argument(
        "--heartbeat-timeout", type=positive_seconds, default=1.5, metavar="S",
        help="while the boom moves, the safe hold after this long without the page's heartbeat (s)",
    )
    parser.add_argument(
        "--speed", type=non_negative, default=1.0,
        help="simulated seconds per wall second while the boom works (0: as fast as possible)",
    )
    parser.add_argument(
        "--rocks", type=int, nargs="*", metavar="CELL", help="cells with a rock (default: every cell)"
    )
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (noise, break times)")
    parser.add_argument("--no-view", action="store_true", help="no meshcat view")
    parser.add_argument(
        "--can", action="store_true",
        help="drive the boom through the CAN driver (the simulator as the boom's nodes on a virtual bus)",
    )
    parser.add_argument("--can-log", metavar="FILE", help="with --can, record all bus traffic (.blf, .asc, .log)")


def _site(args: argparse.Namespace, boom: Boom) -> Site:
    site = load_site(args.site) if args.site else default_site(boom.name)
    site = resolve_poses(site, boom)  # poses given as tool positions -> joint angles
    site.check_boom(boom)
    return site


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted."""
    boom = load_boom(args.boom)
    site = _site(args, boom)
    cells = None if args.rocks is None else tuple(args.rocks)
    for cell in cells or ():
        site.cell_center(cell)  # UnknownName lists the valid cells
    sim, backend = simulated_machine(boom, site, cells=cells, seed=args.seed)
    with contextlib.ExitStack() as stack:
        stack.enter_context(sim)
        plant: Plant = sim
        if args.can or args.can_log:
            # the controller talks CAN to the simulated boom's nodes, exactly as to the machine
            from breaker.plants.can import virtual_can

            plant = stack.enter_context(virtual_can(sim, log_path=args.can_log))
        preview = None
        if not args.no_view:
            preview = stack.enter_context(Preview(boom, q=np.array(site.rest_q)))
            unreachable = [n for n, why in backend.reachability().items() if why is not None]
            preview.show_site(site, unreachable=unreachable)
            preview.show_site_workspace(site)
            preview.frame_all()
        session = stack.enter_context(Session(plant, backend, site, preview=preview, speed=args.speed))
        server = stack.enter_context(
            OperatorServer(
                session, host=args.host, port=args.port, meshcat_url=None if preview is None else preview.url,
                certfile=args.cert, keyfile=args.key, audit_path=args.audit_log,
                heartbeat_timeout_s=args.heartbeat_timeout,
            )
        )
        print(f"operator page: {server.login_url}")
        if preview is not None:
            print(f"meshcat view:  {preview.url}")
        print(f"audit log:     {args.audit_log}")
        print(f"plant: {type(plant).__name__}" + (f", bus traffic to {args.can_log}" if args.can_log else ""))
        sys.stdout.flush()
        interrupted = _serve_until_signal(server)
    # the stack has closed: session stopped (valves neutral, hammer off), logs flushed
    if interrupted:
        print("breaker serve: interrupted", file=sys.stderr)
        return 130
    return 0


def _serve_until_signal(server: OperatorServer) -> bool:
    """Serve until SIGINT or SIGTERM; whether a signal ended it.

    Our own handlers (uvicorn takes them over while it serves and hands the signal back when it
    stops) make Ctrl-C a clean shutdown whatever moment it lands in, never a stray
    KeyboardInterrupt inside the clean-up.
    """
    received: list[int] = []

    def on_signal(signum: int, frame: object) -> None:
        received.append(signum)
        server.request_exit()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.serve_forever()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return bool(received)
