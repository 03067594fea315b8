"""``breaker sim-node``: the simulated boom on a CAN bus, answering as the real boom's nodes do.

With ``--interface remote --channel ws://127.0.0.1:PORT/`` (a ``breaker can-bus`` server) the
nodes stand in their own process, apart from the controller (``breaker run --can --interface
remote ...`` or ``breaker drive ...``). The node runs its own clock: no SYNC for
``--sync-timeout`` SYNC periods drives the valves neutral and the hammer off. Each thing the node
does (boot, NMT command, safe state, its clock every 100 ticks) is printed as one line
``sim-node event {json}``. The end line ``sim-node: ... end {json}`` gives the simulator's truth
(rocks broken, grid impacts, blank firing); with ``--controller-report`` the run's report
metrics too, joined with the controller's half of the run (:mod:`breaker.runs.split_run`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from breaker.cli._args import positive_seconds, serving
from breaker.cli.run import boom_and_site
from breaker.errors import BreakerError
from breaker.model import DEFAULT_BOOM
from breaker.plants.can import CanConfig, VirtualBoomNode
from breaker.plants.sim import SimConfig, SimTruth, Simulator
from breaker.runs.scenario import default_rock

NAME = "sim-node"
HELP = "run the hydraulic simulator as the boom's CAN nodes (encoders, pressures, valves) on a bus"


def _cycles(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: a whole number of SYNC periods >= 1")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker sim-node``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", help="site TOML (default: the shipped site of the boom)")
    parser.add_argument("--interface", default="virtual",
                        help="python-can interface (remote, socketcan, pcan, kvaser, virtual, ...)")
    parser.add_argument("--channel", default="breaker",
                        help="interface channel (ws://127.0.0.1:54701/ for remote, can0, a virtual bus name)")
    parser.add_argument("--bitrate", type=int, help="bit rate (bit/s); default the DBC's")
    parser.add_argument("--rock", type=int, action="append", default=[], metavar="CELL",
                        help="put a rock on this grid cell (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the rocks")
    parser.add_argument("--duration", type=positive_seconds, help="stop after this many seconds (default: until a signal)")
    parser.add_argument("--sync-timeout", type=_cycles, default=3, metavar="CYCLES",
                        help="safe state after this many SYNC periods without a SYNC (node's own clock)")
    parser.add_argument("--priority", type=int, default=50,
                        help="SCHED_FIFO priority asked for, 0: none (the node's clock is a real-time duty)")
    parser.add_argument("--log", metavar="FILE", help="record the node's side of the traffic (.blf, .asc, .log, ...)")
    parser.add_argument("--controller-report", metavar="FILE",
                        help="at the end, join the controller's report file (breaker run --can --interface ... "
                             "--report FILE) with the simulator's truth: the run's report metrics on the end line")


def _print_event(event: dict[str, Any]) -> None:
    print(f"sim-node event {json.dumps(event)}", flush=True)


def _truth_report(path: str, boom: Any, site: Any, truths: list[SimTruth], final: SimTruth) -> dict[str, Any]:
    """The run's report metrics (``breaker.runs.report``) from the controller's report file and
    the truth of every SYNC answered; ``{"error": ...}`` when the file is not there or not one."""
    from breaker.runs.report import REPORT_KEYS
    from breaker.runs.split_run import split_report

    try:
        record = json.loads(Path(path).read_text(encoding="utf-8"))["record"]
        report = split_report(boom, site, record, truths, final)
    except (OSError, ValueError, KeyError, TypeError, BreakerError) as err:
        return {"error": f"no report from {path}: {type(err).__name__}: {err}"}
    return {**{k: report[k] for k in REPORT_KEYS}, "outcome": report["outcome"], "meets_targets": report["meets_targets"]}


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM (or ``--duration``); one line at start, events, one at the end."""
    boom, site = boom_and_site(args.boom, args.site)
    rocks = [default_rock(site, cell) for cell in args.rock]
    sim = Simulator(boom, SimConfig(grid_top_z=site.grid_top_z_m), rocks=rocks, seed=args.seed, q0=site.rest_q)
    cfg = CanConfig(interface=args.interface, channel=args.channel, bitrate=args.bitrate)
    truths: list[SimTruth] = []
    with serving("sim-node", args.priority) as done, VirtualBoomNode(
        sim, config=cfg, close_plant=True, sync_timeout_cycles=args.sync_timeout, log_path=args.log
    ) as node:
        if args.controller_report is not None:
            node.on_sample = lambda _: truths.append(sim.truth)  # the truth of every SYNC answered
        print(
            f"sim-node: boom {boom.name} on {args.interface} {args.channel!r}, "
            f"{len(rocks)} rock(s); answering SYNC every {node.db.period * 1e3:.0f} ms, "
            f"safe after {args.sync_timeout} SYNC periods without one",
            flush=True,
        )
        shown = 0
        waited = 0.0
        while not done.is_set() and (args.duration is None or waited < args.duration):
            done.wait(0.02)
            waited += 0.02
            for event in node.events[shown:]:
                _print_event(event)
            shown = len(node.events)
        node.kill()
        for event in node.events[shown:]:
            _print_event(event)
        truth = sim.truth
        summary: dict[str, Any] = {
            "syncs": node.syncs, "ticks": node.ticks, "sim_time_s": round(sim.time, 4), "fault": node.fault,
            "nmt_state": node.nmt.state, "rocks_broken": [bool(r.broken) for r in truth.rocks],
            "grid_impacts": int(truth.grid_impacts), "blank_firing_s": float(truth.blank_firing_time),
        }
        if args.controller_report is not None:
            summary["report"] = _truth_report(args.controller_report, boom, site, truths, truth)
        print(f"sim-node: {node.syncs} SYNCs served; end {json.dumps(summary)}", flush=True)
    return 0
