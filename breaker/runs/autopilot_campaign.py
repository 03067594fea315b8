"""Autopilot campaigns: the autopilot on many random piles, on the campaign engine.

Run ``index`` of a campaign draws its pile from ``random_pile(site, seed * 100003 + index)`` and,
like a validation campaign (:mod:`breaker.runs.campaign`), its plant: a perturbed copy of the
controller's URDF from the envelope (:func:`~breaker.runs.perturb.perturb_urdf`, the shipped
``campaigns/default.toml`` by default), which the controller never sees. Each row has the
session's figures (:func:`~breaker.runs.autopilot.summary`); :func:`aggregate` sums a table:
clearance rate, rocks per hour of simulated time, blank firing, collisions.

A *collision* is a run whose true least distance in free travel went below zero: the boom
touched the grid frame or the pile (a true contact). A run that ended in the safe hold is
counted apart (``safe_hold``: the sequence stopped itself, e.g. on a tracking error; nothing
touched), and so is a run that came closer than the configured minimum distance
(``closer_than_distance``); the least distance itself is reported per run and over the campaign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from breaker.model import Boom
from breaker.model.site import Site
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile
from breaker.runs.autopilot import AutopilotConfig, AutopilotResult, run_autopilot, summary
from breaker.runs.envelope import Drawer, Envelope, run_rng
from breaker.runs.perturb import perturb_urdf


@dataclass(frozen=True)
class AutopilotTask:
    """One autopilot run, picklable for a Dask worker.

    Attributes:
        index: Its index in the campaign.
        seed: The campaign seed.
        boom_xml: The controller's URDF text.
        site: The site.
        envelope: The plant's uncertainty envelope, or None for the controller's own URDF.
        config: The autopilot's settings.
    """

    index: int
    seed: int
    boom_xml: str
    site: Site
    envelope: Envelope | None
    config: AutopilotConfig


def pile_seed(seed: int, index: int) -> int:
    """The pile seed of run ``index`` of campaign ``seed``."""
    return seed * 100003 + index


def run_autopilot_task(task: AutopilotTask) -> dict[str, Any]:
    """One campaign row; a run that raises is a row with its error (never raises)."""
    ps = pile_seed(task.seed, task.index)
    row: dict[str, Any] = {"index": task.index, "seed": task.seed, "pile": ps}
    try:
        boom = Boom.from_xml(task.boom_xml)
        plant = None
        if task.envelope is not None:
            drawer = Drawer(task.envelope, run_rng(task.seed, task.index))
            plant = Boom.from_xml(perturb_urdf(task.boom_xml, drawer))
        pile = random_pile(task.site, ps)
        res = run_autopilot(boom, task.site, [p.rock for p in pile], DepthSensor(task.site, seed=ps), seed=ps,
                            config=task.config, plant_boom=plant)
    except Exception as err:  # a failed run is data, not the end of the campaign
        row["error"] = f"{type(err).__name__}: {err}".replace("\n", " ")
        return row
    row.update(summary(res))
    row.update(contact_flags(res, task.config.min_distance_m))
    row["error"] = ""
    return row


def contact_flags(result: AutopilotResult, min_distance_m: float | None) -> dict[str, bool]:
    """A run's ``collision`` (a true contact in free travel: least distance < 0), ``safe_hold``
    (it ended in the sequence's safe hold, touching or not) and ``closer_than_distance`` (it
    came closer than ``min_distance_m`` (m))."""
    d = result.min_distance_m
    return {
        "collision": d is not None and d < 0.0,
        "safe_hold": result.stop_reason.startswith("safe hold"),
        "closer_than_distance": d is not None and min_distance_m is not None and d < min_distance_m,
    }


def aggregate(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's figures over its rows (runs with an error counted apart)."""
    ok = [r for r in rows if not r.get("error")]
    hours = sum(r["time_s"] for r in ok) / 3600.0
    broken = sum(r["broken"] for r in ok)
    dists = [r["min_distance_m"] for r in ok if r.get("min_distance_m") is not None]
    return {
        "runs": len(rows),
        "errors": len(rows) - len(ok),
        "cleared": sum(bool(r["cleared"]) for r in ok),
        "clearance_rate": sum(bool(r["cleared"]) for r in ok) / len(ok) if ok else math.nan,
        "rocks_broken": broken,
        "rocks_per_hour": broken / hours if hours > 0 else math.nan,
        "attempts": sum(r["motions"] for r in ok),
        "blank_firing_s": sum(r["blank_firing_s"] for r in ok),
        "collisions": sum(bool(r["collision"]) for r in ok),
        "safe_holds": sum(bool(r.get("safe_hold")) for r in ok),
        "closer_than_distance": sum(bool(r["closer_than_distance"]) for r in ok),
        "least_distance_m": min(dists) if dists else None,
        "unusable_scans": sum(r["unusable_scans"] for r in ok),
        "stops": _count(r["stop_reason"].split(":")[0] for r in ok),
    }


def _count(words: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for w in words:
        out[w] = out.get(w, 0) + 1
    return out
