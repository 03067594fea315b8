"""``breaker view [--boom PATH] [--q RAD ...]``: a meshcat preview of a boom and its grid."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from breaker.cli._args import finite, non_negative, positive_seconds
from breaker.errors import UnknownName
from breaker.kinematics.site_poses import resolve_poses
from breaker.model import DEFAULT_BOOM, Boom, Site, default_site, load_boom, load_site
from breaker.viz import Preview
from breaker.viz.replay import replay

if TYPE_CHECKING:
    from breaker.plants.can import LogReplayPlant

NAME = "view"
HELP = "open a meshcat preview of a boom (posable with --q) and its grid; prints the address"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker view``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument(
        "--q", type=finite, nargs="+", metavar="RAD", help="posture (rad, one per joint); default the site's standby"
    )
    parser.add_argument("--site", help="site TOML file (default: the shipped site of a shipped boom, if any)")
    parser.add_argument("--no-grid", action="store_true", help="draw the boom only")
    parser.add_argument(
        "--replay", metavar="LOG", help="replay a recorded run's CAN log (breaker run --can --can-log FILE)"
    )
    parser.add_argument(
        "--speed", type=non_negative, default=1.0, help="replay: recorded seconds per wall second (0: at once)"
    )
    parser.add_argument("--html", metavar="FILE", help="write the scene as a standalone HTML file and exit")
    parser.add_argument(
        "--seconds", type=positive_seconds, default=None, help="keep the preview open this long (s); default until Ctrl-C"
    )


def _site(args: argparse.Namespace, boom: Boom) -> Site | None:
    if args.no_grid:
        return None
    if args.site:
        site = load_site(args.site)
    else:
        try:
            site = default_site(boom.name)
        except UnknownName:
            return None
    site = resolve_poses(site, boom)  # poses given as tool positions -> joint angles
    site.check_boom(boom)
    return site


def _replay(args: argparse.Namespace, preview: Preview, plant: LogReplayPlant) -> None:
    if not args.html:
        print(f"meshcat preview of {preview.boom.name}: {preview.url}  (replaying {args.replay})")
        sys.stdout.flush()
    with plant:
        summary = replay(preview, plant, speed=args.speed)
    faults = "; ".join(summary.faults) or "none"
    print(
        f"replayed {summary.cycles} cycles ({summary.duration_s:.2f} s), hammer on {summary.hammer_on_s:.2f} s, "
        f"faults: {faults}"
    )


def _terminate(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def run(args: argparse.Namespace) -> int:
    """Draw the boom, print the meshcat address and wait."""
    boom = load_boom(args.boom)
    site = _site(args, boom)
    if args.q is not None:
        q = np.array(args.q, dtype=float)
        if q.shape != (boom.nq,):
            raise ValueError(f"--q needs {boom.nq} values (one per joint: {', '.join(boom.joint_names)}), got {q.size}")
        boom.check_joint_limits(q)
    elif site is not None:
        q = np.array(site.standby_q)
    else:
        q = boom.neutral()
    # a terminated preview still stops its meshcat server (the with block's exit runs)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    plant = None
    if args.replay:  # a bad log is one error line before any server starts
        from breaker.plants.can import LogReplayPlant

        plant = LogReplayPlant(boom, args.replay)
    try:
        return _show(args, boom, site, q, plant)
    finally:
        if plant is not None:
            plant.close()


def _show(args: argparse.Namespace, boom: Boom, site: Site | None, q: np.ndarray, plant: LogReplayPlant | None) -> int:
    with Preview(boom, q=q) as preview:
        if site is not None:
            preview.show_site(site)
            preview.show_site_workspace(site)
        preview.frame_all()
        if plant is not None:
            _replay(args, preview, plant)
        if args.html:
            Path(args.html).write_text(preview.static_html(), encoding="utf-8")
            print(f"wrote {args.html}")
            return 0
        state = boom.state(q)
        print(f"meshcat preview of {boom.name}: {preview.url}")
        print(
            f"tool tip {np.array2string(state.tool_position, precision=3)} m, pitch {state.pitch:.4f} rad, "
            f"strokes {np.array2string(state.strokes, precision=4)}"
        )
        sys.stdout.flush()
        deadline = None if args.seconds is None else time.monotonic() + args.seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2 if deadline is None else max(0.0, min(0.2, deadline - time.monotonic())))
    return 0
