"""``breaker autopilot [--boom B] [--site FILE] [--pile SEED] [--min-distance M] [--report FILE]``.

Draws a rock pile from a seed on the site's grid and clears it with the autopilot
(:mod:`breaker.runs.autopilot`): scan with the site's simulated depth sensor, choose, break,
scan again, until the grid is clear or nothing left can be broken. Prints one line per tracked
rock and the session's figures; ``--report`` writes them, with every event, as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from breaker.cli._args import non_negative
from breaker.cli.perceive import _count
from breaker.cli.run import boom_and_site
from breaker.model import DEFAULT_BOOM, Boom
from breaker.model.site import Site
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile
from breaker.runs.autopilot import AutopilotConfig, run_autopilot, session_report
from breaker.runs.autopilot_campaign import AutopilotTask, aggregate, run_autopilot_task
from breaker.runs.campaign import run_campaign
from breaker.runs.envelope import load_spec

NAME = "autopilot"
HELP = "clear a seeded rock pile: scan, choose, break, re-scan (simulated depth sensor and boom)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker autopilot``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path (default: %(default)s)")
    parser.add_argument("--site", metavar="FILE", help="site TOML; the shipped site of the boom by default")
    parser.add_argument("--pile", type=_count, default=0, metavar="SEED", help="seed of the rock pile (default: %(default)s)")
    parser.add_argument("--min-distance", type=non_negative, metavar="M",
                        help="keep the boom this far from the grid frame and the seen pile in travel (m; a QP IK limit)")
    parser.add_argument("--report", metavar="FILE", help="write the per-rock report and the events as JSON "
                        "(with --campaign: the campaign's figures and every row)")
    parser.add_argument("--campaign", type=_count, metavar="N", help="run N random piles on the campaign engine "
                        "(plants perturbed by the default envelope) and print the figures")
    parser.add_argument("--seed", type=_count, default=0, help="with --campaign: the campaign seed (default: %(default)s)")
    parser.add_argument("--workers", type=_count, default=1, help="with --campaign: worker processes, 0 serial "
                        "in this process (default: %(default)s)")


def run(args: argparse.Namespace) -> int:
    """Clear the pile (or a campaign of piles) and print what happened."""
    boom, site = boom_and_site(args.boom, args.site)
    cfg = AutopilotConfig(min_distance_m=args.min_distance)
    if args.campaign is not None:
        return _campaign(args, boom, site, cfg)
    pile = random_pile(site, args.pile)
    result = run_autopilot(boom, site, [p.rock for p in pile], DepthSensor(site, seed=args.pile), seed=args.pile, config=cfg)
    report = session_report(result)
    report.update({"boom": boom.name, "site": site.name, "pile": args.pile})
    s = report["summary"]
    print(f"{boom.name} on {site.name}, pile {args.pile}: {s['stop_reason']}; {s['broken']} broken in "
          f"{s['motions']} attempts, {s['time_s']:.0f} s simulated ({s['rocks_per_hour']:.0f} rocks/h); too big "
          f"{s['initial_too_big']} at the start, {s['left_too_big']} left; blank firing {s['blank_firing_s']:.2f} s; "
          f"{s['unusable_scans']} of {s['scans']} scans unusable")
    for r in report["rocks"]:
        what = r["reason"] or (f"{r['outcome']} after {r['attempts']} attempt(s)" if r["attempts"] else "")
        at = "" if r["chosen_point_m"] is None else f" at {r['chosen_point_m']}"
        size = " x ".join(f"{v:.2f}" for v in r["extents_m"])
        print(f"  rock {r['track']} (seen {r['detected_s']:.1f} s, {size} m){at}: {what}")
    if args.report:
        Path(args.report).write_text(json.dumps(report, indent=1))
    return 0


def _campaign(args: argparse.Namespace, boom: Boom, site: Site, cfg: AutopilotConfig) -> int:
    envelope = load_spec(None)
    tasks = [AutopilotTask(i, args.seed, boom.description.xml, site, envelope, cfg) for i in range(args.campaign)]
    on_row = None
    if args.report:
        report = Path(args.report)

        def on_row(rows: list[dict[str, Any]]) -> None:  # a checkpoint after every pile
            report.write_text(json.dumps({"figures": aggregate(rows), "rows": rows}, indent=1, default=str))

    result = run_campaign(tasks, workers=args.workers, runner=run_autopilot_task, progress=False, on_row=on_row)
    figures = aggregate(result.rows)
    print(f"{boom.name} on {site.name}: {figures['runs']} piles (seed {args.seed}), {figures['errors']} errors; "
          f"cleared {figures['cleared']} ({figures['clearance_rate']:.3f}); {figures['rocks_broken']} rocks broken in "
          f"{figures['attempts']} attempts, {figures['rocks_per_hour']:.1f} rocks/h simulated; blank firing "
          f"{figures['blank_firing_s']:.2f} s; collisions {figures['collisions']}, safe holds {figures['safe_holds']}"
          + ("" if cfg.min_distance_m is None else f", closer than {cfg.min_distance_m:g} m: {figures['closer_than_distance']} "
             f"(least {figures['least_distance_m']})")
          + f"; stops {figures['stops']}; {result.wall_s:.0f} s wall on {result.engine}")
    if args.report:
        Path(args.report).write_text(json.dumps({"figures": figures, "rows": result.rows}, indent=1, default=str))
    return 0
