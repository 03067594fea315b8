"""``breaker run --target 23``: the rock-breaking sequence in closed loop on the simulator."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from breaker.cli._args import positive_seconds
from breaker.errors import InvalidParameter
from breaker.kinematics.site_poses import resolve_poses
from breaker.model import DEFAULT_BOOM, Boom, load_boom
from breaker.model.site import Site, default_site, load_site
from breaker.runs.audit import audit
from breaker.runs.report import REPORT_KEYS, REPORT_TARGETS, build_report, meets
from breaker.runs.scenario import default_rock, run_target

NAME = "run"
HELP = "run the rock-breaking sequence on the simulator for one grid cell; report and plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker run``."""
    parser.add_argument("--target", type=int, required=True, help="grid cell, row digit then column digit (11..66)")
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", metavar="FILE", help="site TOML; the shipped site of the boom by default")
    parser.add_argument("--report", metavar="FILE", help="write the JSON report here")
    parser.add_argument("--plot", metavar="DIR", help="write PNG plots into this folder")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the rock")
    parser.add_argument("--max-time", type=positive_seconds, default=400.0, help="simulated time limit (s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--can", action="store_true", help="run over the virtual CAN bus (simulator as the boom's nodes)")
    parser.add_argument("--can-log", metavar="FILE", help="with --can, record all bus traffic (.blf, .asc, .log, .mf4)")
    parser.add_argument("--interface", help="with --can, the boom's nodes are on this python-can interface in another "
                        "process (remote: a breaker can-bus server, with breaker sim-node on it); lock-step")
    parser.add_argument("--channel", help="with --interface, its channel (ws://127.0.0.1:54701/, can0, ...)")
    parser.add_argument("--plant", metavar="PLANT.urdf", help="simulate this boom instead (the controller keeps --boom)")
    parser.add_argument("--rock-offset", type=float, nargs=3, metavar=("DX", "DY", "DZ"), default=(0.0, 0.0, 0.0),
                        help="move the real rock from where the site says (m; DZ moves its top)")


def boom_and_site(boom_arg: str, site_arg: str | None) -> tuple[Boom, Site]:
    """Load the boom and its site (the shipped one for a shipped boom when no file is given).

    Raises:
        UnknownName: No shipped site for this boom and no ``--site``.
        SiteError: The site file is invalid or does not fit the boom.
    """
    boom = load_boom(boom_arg)
    site = default_site(boom.name) if site_arg is None else load_site(site_arg)
    site = resolve_poses(site, boom)  # poses given as tool positions -> joint angles
    site.check_boom(boom)
    return boom, site


def format_report(report: dict[str, Any]) -> str:
    """The report keys with value, target and verdict, one per line."""
    lines = [f"target {report['target']} on {report['boom']}: {report['outcome']} ({report['reason']})"]
    for key in REPORT_KEYS:
        op, target, _ = REPORT_TARGETS[key]
        value = report[key]
        verdict = {True: "ok", False: "MISSED", None: ""}[meets(key, value)]
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        goal = "" if op == "report" else f"{op} {target}"
        lines.append(f"  {key:<30}{shown:>12}  {goal:<10}{verdict}")
    if report["faults"]:
        lines.append(f"  faults: {'; '.join(report['faults'])}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run, print the report, write the files; exit 0 when the sequence completed."""
    from tqdm import tqdm

    if args.interface is not None:
        return _run_external(args)
    boom, site = boom_and_site(args.boom, args.site)
    audit(boom, site)  # refuse what `breaker check` refuses (units, DBC, strokes, a grid out of reach)
    plant = None if args.plant is None else load_boom(args.plant)
    if plant is not None and (plant.nq != boom.nq or len(plant.actuators) != len(boom.actuators)):
        raise InvalidParameter("--plant", args.plant, f"a boom with the controller's {boom.nq} joints and actuators")
    dx, dy, dz = args.rock_offset
    x, y = site.cell_center(args.target)
    rock = default_rock(site, args.target, x=x + dx, y=y + dy, top_z=site.rock_top_z_m + dz)
    # make the output places before a minutes-long run, so a bad path fails at once
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    if args.plot:
        Path(args.plot).mkdir(parents=True, exist_ok=True)
    bars: list[Any] = []

    def progress(t: float) -> None:
        if args.quiet:
            return
        if not bars:
            fmt = "{desc}: {n:.0f} s simulated [{elapsed}, {rate_fmt}]"
            bars.append(tqdm(total=None, unit="sim s", desc=f"target {args.target}", leave=False, bar_format=fmt))
        bar = bars[0]
        if t - bar.n >= 0.5:
            bar.update(t - bar.n)

    try:
        record = run_target(
            boom, site, args.target, seed=args.seed, max_time_s=args.max_time, progress=progress,
            can=args.can or args.can_log is not None, can_log=args.can_log, rock=rock, plant_boom=plant,
        )
    finally:
        for bar in bars:
            bar.close()
    report = build_report(record)
    print(format_report(report))
    if args.report:
        Path(args.report).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    if args.plot:
        from breaker.runs.plots import write_plots

        files = write_plots(record, args.plot)
        print(f"plots: {', '.join(str(f) for f in files)}")
    return 0 if report["completed"] else 1


def _run_external(args: argparse.Namespace) -> int:
    """``--can --interface I --channel C``: the controller alone, the nodes in another process.

    Lock-step over that bus (each SYNC as soon as every node answered); the simulator's truth
    is in the node's process, so the report is the controller's: outcome, faults, cycles (the
    node's ``sim-node: end`` line gives the rock and the grid impacts).
    """
    from breaker.cli.drive import drive

    if args.channel is None:
        raise InvalidParameter("--channel", None, "the interface's channel, with --interface")
    params = argparse.Namespace(
        interface=args.interface, channel=args.channel, bitrate=None, boom=args.boom, site=args.site,
        target=args.target, cycles=round(args.max_time / 0.01), recover=False, overrun_limit=3, priority=0,
        cpu=None, can_log=args.can_log,
    )
    report = drive(params, realtime=False)
    print(f"target {args.target} over {args.interface} {args.channel}: {report.get('outcome')}, "
          f"standby {'reached' if report.get('standby_reached') else 'not reached'}, {report['cycles']} cycles, "
          f"faults: {'; '.join(f['reason'] for f in report['faults']) or 'none'}")
    if args.report:
        Path(args.report).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0 if report.get("outcome") == "broken" and report.get("standby_reached") and not report["faults"] else 1
