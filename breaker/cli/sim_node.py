"""``breaker sim-node``: the simulated boom on a CAN bus, answering as the real boom's nodes do."""

from __future__ import annotations

import argparse
import time

from breaker.cli._args import positive_seconds
from breaker.kinematics.site_poses import resolve_poses
from breaker.model import DEFAULT_BOOM, load_boom
from breaker.model.site import Site, default_site, load_site
from breaker.plants.can import CanConfig, VirtualBoomNode
from breaker.plants.sim import Rock, SimConfig, Simulator

NAME = "sim-node"
HELP = "run the hydraulic simulator as the boom's CAN nodes (encoders, pressures, valves) on a bus"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker sim-node``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", help="site TOML (default: the shipped site of the boom)")
    parser.add_argument("--interface", default="virtual", help="python-can interface (socketcan, pcan, kvaser, virtual, ...)")
    parser.add_argument("--channel", default="breaker", help="interface channel (can0, PCAN_USBBUS1, a virtual bus name)")
    parser.add_argument("--bitrate", type=int, help="bit rate (bit/s); default the DBC's")
    parser.add_argument("--rock", type=int, action="append", default=[], metavar="CELL",
                        help="put a rock on this grid cell (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the rocks")
    parser.add_argument("--duration", type=positive_seconds, help="stop after this many seconds (default: until Ctrl-C)")


def _site(args: argparse.Namespace, boom_name: str) -> Site:
    return load_site(args.site) if args.site else default_site(boom_name)


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted (or ``--duration``); print one line at start and one at the end."""
    boom = load_boom(args.boom)
    site = resolve_poses(_site(args, boom.name), boom)  # poses given as tool positions -> joint angles
    rocks = []
    for cell in args.rock:
        x, y = site.cell_center(cell)
        rocks.append(Rock(x=x, y=y, top_z=site.rock_top_z_m, radius=0.45 * site.cell_pitch_m))
    sim = Simulator(boom, SimConfig(grid_top_z=site.grid_top_z_m), rocks=rocks, seed=args.seed, q0=site.rest_q)
    cfg = CanConfig(interface=args.interface, channel=args.channel, bitrate=args.bitrate)
    with VirtualBoomNode(sim, config=cfg, close_plant=True) as node:
        print(
            f"sim-node: boom {boom.name} on {args.interface} {args.channel!r}, "
            f"{len(rocks)} rock(s); answering SYNC every {node.db.period * 1e3:.0f} ms",
            flush=True,
        )
        t0 = time.monotonic()
        try:
            while args.duration is None or time.monotonic() - t0 < args.duration:
                time.sleep(0.05)
        except KeyboardInterrupt:
            pass
        print(f"sim-node: {node.syncs} SYNCs served, t = {sim.time:.2f} s, fault: {node.fault or 'none'}")
    return 0
