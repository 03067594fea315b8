"""``breaker perceive [--site NAME|FILE.toml] [--pile SEED] [--scans N] --out DIR``.

Draws a rock pile from a seed on the site's grid, scans it with the site's simulated depth
sensor (its ``[sensor]`` table) and reads the scans: writes each cloud as PLY
(``DIR/scan_NNN.ply``), the detections of every scan with their tracks as JSON
(``DIR/detections.json``) and the pile's truth (``DIR/truth.json``), and prints one line per
rock of the last scan. Nothing moves: the autopilot that breaks them is issue 18's next step.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from breaker.errors import InvalidParameter
from breaker.model import DEFAULT_BOOM
from breaker.model.site import Site, default_site, load_site, site_names
from breaker.perception import RockDetection, Tracker, perceive, write_ply
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile

NAME = "perceive"
HELP = "scan a seeded rock pile with the site's depth sensor; write PLY clouds and detections"


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}: must be >= 0")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker perceive``."""
    parser.add_argument("--site", default=DEFAULT_BOOM, help=f"shipped site ({', '.join(site_names())}) or TOML file (default: %(default)s)")
    parser.add_argument("--pile", type=_count, default=0, metavar="SEED", help="seed of the rock pile (default: %(default)s)")
    parser.add_argument("--scans", type=_count, default=1, metavar="N", help="scans at the sensor's rate (default: %(default)s)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the PLY clouds and the JSON")
    parser.add_argument("--ascii", action="store_true", help="write ASCII PLY (default: binary little-endian)")


def _site(text: str) -> Site:
    return default_site(text) if text in site_names() else load_site(text)


def _rock_json(det: RockDetection) -> dict[str, Any]:
    bp = det.breaking_point
    return {
        "centroid_m": det.centroid_m.round(4).tolist(),
        "top_m": det.top_m.round(4).tolist(),
        "extents_m": [round(v, 4) for v in det.extents_m],
        "extents_sigma_m": round(det.extents_sigma_m, 4),
        "passes": det.passes,
        "pass_margin_m": round(det.pass_margin_m, 4),
        "cell": det.cell,
        "points": det.points,
        "breaking_point": None if bp is None else {
            "point_m": bp.point_m.round(4).tolist(),
            "approach": bp.approach.round(4).tolist(),
            "face_tilt_rad": round(bp.face_tilt_rad, 4),
            "point_sigma_m": round(bp.point_sigma_m, 5),
            "approach_sigma_rad": round(bp.approach_sigma_rad, 4),
        },
    }


def run(args: argparse.Namespace) -> int:
    """Scan, perceive, write, print."""
    if args.scans < 1:
        raise InvalidParameter("--scans", args.scans, "at least 1")
    site = _site(args.site)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pile = random_pile(site, args.pile)
    rocks = [p.rock for p in pile]
    sensor = DepthSensor(site, seed=args.pile)
    tracker = Tracker(gate_m=0.5 * site.cell_pitch_m)
    scans: list[dict[str, Any]] = []
    for k in range(args.scans):
        t = k * sensor.period_s
        cloud = sensor.scan(rocks, t)
        write_ply(cloud, out / f"scan_{k:03d}.ply", binary=not args.ascii)
        scene = perceive(cloud, site)
        tracks = tracker.update(scene)
        scans.append({
            "time_s": t, "points": len(cloud.points), "rays": cloud.rays,
            "grid_plane": {"normal": scene.plane.normal.round(5).tolist(), "offset_m": round(scene.plane.offset, 4)},
            "rocks": [{"track": tr.id, **_rock_json(tr.rock)} for tr in tracks if tr.misses == 0],
        })
    (out / "detections.json").write_text(json.dumps({"site": site.name, "pile": args.pile, "scans": scans}, indent=1))
    truth = [{"top_m": [round(p.rock.x, 4), round(p.rock.y, 4), round(p.rock.top_z, 4)],
              "extents_m": [round(v, 4) for v in p.extents_m], "passes": p.passes, "resting_on": p.resting_on} for p in pile]
    (out / "truth.json").write_text(json.dumps({"opening_m": site.opening_m, "rocks": truth}, indent=1))
    last = scans[-1]
    print(f"site {site.name!r}, pile {args.pile}: {len(pile)} rocks laid, {len(last['rocks'])} detected "
          f"in {last['points']} of {last['rays']} rays; opening {site.opening_m:.3f} m; wrote {out}")
    for r in last["rocks"]:
        bp = r["breaking_point"]
        at = "no flat face near the top" if bp is None else f"break at {bp['point_m']} (tilt {bp['face_tilt_rad']:.2f} rad)"
        size = " x ".join(f"{v:.2f}" for v in r["extents_m"])
        print(f"  track {r['track']}: cell {r['cell']}, {size} m, {'passes' if r['passes'] else 'too big'}, {at}")
    return 0
