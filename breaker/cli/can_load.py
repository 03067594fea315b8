"""``breaker can-load [BOOM]``: the worst-case bus load of a boom's CAN layout."""

from __future__ import annotations

import argparse
import json

from breaker.cli._args import finite
from breaker.model import DEFAULT_BOOM, load_boom
from breaker.plants.can.busload import bus_load, format_bus_load
from breaker.plants.can.database import CanDatabase

NAME = "can-load"
HELP = "print the bit-stuffed worst-case CAN bus load of a boom's message layout (DBC)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker can-load``."""
    parser.add_argument("boom", nargs="?", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--dbc", help="DBC file (default: the one the URDF names)")
    parser.add_argument("--bitrate", type=int, help="bit rate (bit/s); default the DBC's")
    parser.add_argument("--limit", type=finite, default=50.0, help="exit 1 above this load (%%)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    """Print the load; exit 1 when it is above ``--limit``."""
    boom = load_boom(args.boom)
    db = CanDatabase.from_file(args.dbc, boom) if args.dbc else CanDatabase.for_boom(boom)
    load = bus_load(db, args.bitrate)
    if args.json:
        print(json.dumps({
            "dbc": db.path,
            "bitrate": load.bitrate,
            "total_percent": load.total * 100,
            "messages": [
                {"name": r.name, "id": r.frame_id, "bytes": r.data_bytes, "period_s": r.period_s,
                 "bits": r.bits, "percent": r.load * 100}
                for r in load.messages
            ],
            "event_messages": list(load.event_messages),
        }, indent=2))
    else:
        print(f"{db.path}, control period {db.period * 1e3:.0f} ms")
        print(format_bus_load(load))
    if load.total * 100 > args.limit:
        print(f"breaker can-load: load {load.total * 100:.1f} % exceeds the limit {args.limit} %")
        return 1
    return 0
