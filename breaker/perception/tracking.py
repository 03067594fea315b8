"""Rocks followed across scans: nearest-neighbour association of detections inside a gate.

Each scan's detections are matched to the tracks greedily, closest pair first, by the distance of
their centroids (m); a pair farther apart than the gate is no match. A matched track takes the
new detection; an unmatched detection starts a track with a new id; a track unmatched for more
than ``max_misses`` scans in a row is dropped (the rock broke, fell through or was hidden). A rock
that moved more than the gate between scans (slid, split) comes back as a new track: it is
re-detected, never carried over blind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from breaker.errors import InvalidParameter
from breaker.perception.rocks import RockDetection, Scene


@dataclass(frozen=True)
class Track:
    """One rock followed over scans.

    Attributes:
        id: Its number, unique within a tracker.
        rock: Its latest detection.
        hits: Scans it was seen in.
        misses: Scans in a row it was not seen in (0 when seen in the latest).
        first_s: Time of the first scan it was seen in (s).
        last_s: Time of the latest scan it was seen in (s).
    """

    id: int
    rock: RockDetection
    hits: int
    misses: int
    first_s: float
    last_s: float


class Tracker:
    """Tracks rocks over scans.

    Args:
        gate_m: Largest centroid distance of a match (m), > 0.
        max_misses: Scans a track survives unseen, >= 0.

    Raises:
        InvalidParameter: A value out of range.
    """

    def __init__(self, gate_m: float, max_misses: int = 1):
        if not (math.isfinite(gate_m) and gate_m > 0.0):
            raise InvalidParameter("Tracker.gate_m", gate_m, "a finite distance > 0 (m)")
        if isinstance(max_misses, bool) or not isinstance(max_misses, int) or max_misses < 0:
            raise InvalidParameter("Tracker.max_misses", max_misses, "an integer >= 0")
        self.gate_m = float(gate_m)
        self.max_misses = max_misses
        self.tracks: tuple[Track, ...] = ()
        self._next = 1

    def update(self, scene: Scene) -> tuple[Track, ...]:
        """Take one scan's detections; returns the live tracks (seen in this scan first)."""
        old, new = list(self.tracks), list(scene.rocks)
        pairs: list[tuple[float, int, int]] = []
        for i, tr in enumerate(old):
            for j, det in enumerate(new):
                d = float(np.linalg.norm(tr.rock.centroid_m - det.centroid_m))
                if d <= self.gate_m:
                    pairs.append((d, i, j))
        used_t: set[int] = set()
        used_d: set[int] = set()
        out: list[Track] = []
        for _, i, j in sorted(pairs):
            if i in used_t or j in used_d:
                continue
            used_t.add(i)
            used_d.add(j)
            out.append(replace(old[i], rock=new[j], hits=old[i].hits + 1, misses=0, last_s=scene.time_s))
        for j, det in enumerate(new):
            if j not in used_d:
                out.append(Track(self._next, det, 1, 0, scene.time_s, scene.time_s))
                self._next += 1
        for i, tr in enumerate(old):
            if i not in used_t and tr.misses < self.max_misses:
                out.append(replace(tr, misses=tr.misses + 1))
        self.tracks = tuple(out)
        return self.tracks

    def drop(self, track_id: int) -> None:
        """Forget a track (its rock was broken: what lies there now is new rocks, new tracks)."""
        self.tracks = tuple(tr for tr in self.tracks if tr.id != track_id)
