"""Perception against the simulator's truth over seeded piles (issue 18's first measurement).

    PYTHONPATH=. python examples/perception_vs_truth.py [SITE] [N]

A detection is matched to the true rock whose surface lies closest to its top point (within
3 cm, one detection per rock). Precision: matched / detections. Recall: matched / rocks returning
at least 15 points; also over the rocks carrying no other rock (a rock with one resting on it is
seen as one with it). Pass/no-pass agreement over rocks resting on no rock and carrying none,
whose second largest extent differs from the opening by more than 5 cm. Breaking point: its
height below the true rock's top, and its distance from the true surface.
"""

from __future__ import annotations

import sys

import numpy as np

from breaker.model.site import default_site
from breaker.perception import perceive
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile


def main(site_name: str = "x88_540r", n: int = 20) -> None:
    """Print the figures over piles 0..n-1."""
    site = default_site(site_name)
    tp = fp = fn = fn_exposed = exposed = laid = passing = agree = judged = no_point = 0
    below: list[float] = []
    off: list[float] = []
    for seed in range(n):
        pile = random_pile(site, seed)
        rocks = [p.rock for p in pile]
        laid += len(pile)
        passing += sum(p.passes for p in pile)
        cloud, labels = DepthSensor(site, seed).scan_labelled(rocks)
        scene = perceive(cloud, site)
        carrying = {p.resting_on for p in pile if p.resting_on is not None}
        stacked = carrying | {k for k, p in enumerate(pile) if p.resting_on is not None}
        seen = {int(k) - 1 for k in np.unique(labels) if k > 0 and np.sum(labels == k) >= 15}
        matched: set[int] = set()
        for det in scene.rocks:
            d = np.array([abs(float(r.signed_distance(det.top_m))) for r in rocks])
            k = int(np.argmin(d))
            if d[k] >= 0.03 or k in matched:
                fp += 1
                continue
            tp += 1
            matched.add(k)
            if k not in stacked and abs(sorted(pile[k].extents_m)[1] - site.opening_m) > 0.05:
                judged += 1
                agree += det.passes == pile[k].passes
            bp = det.breaking_point
            if bp is None:
                no_point += 1
                continue
            below.append(rocks[k].top_z - float(bp.point_m[2]))
            off.append(abs(float(rocks[k].signed_distance(bp.point_m))))
        fn += len(seen - matched)
        exposed += len(seen - carrying)
        fn_exposed += len(seen - carrying - matched)
    print(f"site {site_name}, {n} piles, {laid} rocks laid ({passing} pass the {site.opening_m:.3f} m opening)")
    print(f"precision {tp / max(tp + fp, 1):.3f} ({tp} of {tp + fp} detections), recall {tp / max(tp + fn, 1):.3f} "
          f"({tp} of {tp + fn} seen); recall of rocks carrying none {1 - fn_exposed / max(exposed, 1):.3f} ({exposed})")
    print(f"pass/no-pass agreement {agree}/{judged} (single rocks, > 5 cm from the opening)")
    print(f"breaking point below the true top: median {np.median(below) * 100:.1f} cm, p95 "
          f"{np.percentile(below, 95) * 100:.1f} cm, max {max(below) * 100:.1f} cm; off the true surface p95 "
          f"{np.percentile(off, 95) * 1000:.1f} mm; {no_point} rocks without a flat face near the top")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "x88_540r", int(sys.argv[2]) if len(sys.argv) > 2 else 20)
