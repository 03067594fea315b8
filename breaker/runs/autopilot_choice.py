"""How the autopilot chooses: the target among the rocks of a scan, and the operator's answer.

:func:`choose` takes the rocks not sure to pass the grid, those surely too big first, each the
highest first, and the first with a certain breaking point the sequence can serve
(:func:`reach_check`: its plan at a one-cell site on the point, :func:`point_site`); every other
rock's record gets the reason it was not chosen. :func:`decide` is the operator's answer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from breaker.control.sequence import BreakingSequence, PoseSolver, SequenceConfig
from breaker.errors import BreakerError, UnreachableTarget
from breaker.model import Boom
from breaker.model.site import Site
from breaker.perception import BreakingPoint, RockDetection
from breaker.runs.autopilot_attempt import POINT_CELL
from breaker.runs.autopilot_collision import TravelGuard
from breaker.runs.autopilot_data import APPROVE, SKIP, STOP, AutopilotConfig, Proposal, RockRecord


def point_site(site: Site, point: np.ndarray) -> Site:
    """The site with one cell (:data:`POINT_CELL`) centred on ``point`` (m), the expected rock top at its height.

    The breaking sequence serves cells; this makes a breaking point one.
    """
    return replace(
        site, grid_center_m=(float(point[0]), float(point[1])), rows=1, columns=1,
        rock_top_height_m=max(float(point[2]) - site.grid_top_z_m, 0.0),
    )


def choose(
    scene_rocks: Sequence[tuple[int, RockDetection]], records: dict[int, RockRecord], cfg: AutopilotConfig,
    reach: Callable[[np.ndarray], str | None],
) -> tuple[int, RockDetection, BreakingPoint] | None:
    """The rock to break and its point: among the rocks not sure to pass with a certain breaking
    point in reach and attempts left, the surely too big before those of unsure size, each the
    highest first; the point its flattest face in the workspace. Every rock's record gets its
    reason (those after the choice: "waiting"; an unsure one's size note with it)."""
    chosen: tuple[int, RockDetection, BreakingPoint] | None = None
    for track, det in sorted(scene_rocks, key=lambda td: (not td[1].size_sure, -float(td[1].top_m[2]))):
        rec = records[track]
        points = det.candidates or (() if det.breaking_point is None else (det.breaking_point,))
        certain = [bp for bp in points if bp.point_sigma_m <= cfg.max_point_sigma_m]
        rec.reason = ""
        if rec.declined:
            rec.reason = "skipped by the operator"
        elif det.passes:
            rec.reason = "passes the grid"
        elif rec.attempts >= cfg.max_attempts:
            rec.reason = f"not broken in {rec.attempts} attempts"
        elif not points:
            rec.reason = "no face near the top flat enough for the hammer"
        elif not certain:
            worst = min(bp.point_sigma_m for bp in points)
            rec.reason = f"breaking point uncertain ({worst:.3f} m > {cfg.max_point_sigma_m:g} m)"
        elif chosen is not None:
            rec.reason = "waiting: another rock was chosen first"
        if not rec.reason:
            why = ""
            for bp in certain:  # the flattest face first
                out = reach(bp.point_m)
                if out is None:
                    chosen = track, det, bp
                    break
                why = why or out
            else:
                rec.reason = f"out of reach: {why}"
        if rec.reason and not det.passes and not det.size_sure:
            rec.reason = f"{rec.reason} (size unsure: {det.size_note})"
    return chosen


def decide(gate: Callable[[Proposal], str] | None, cfg: AutopilotConfig, proposal: Proposal) -> str:
    """The operator's answer to a proposal; any answer but approve or skip stops (with its words)."""
    if gate is None:
        return "approval required but no operator to approve" if cfg.require_approval else APPROVE
    try:
        answer = gate(proposal)
    except BreakerError as err:
        return f"approval failed: {err}"
    return answer if answer in (APPROVE, SKIP, STOP) else f"no approval ({str(answer)[:80]})"


def guarded(guard: TravelGuard, seq_cfg: SequenceConfig) -> Callable[[Site], PoseSolver]:
    return lambda psite: guard.ik(psite, seq_cfg)


def reach_check(
    boom: Boom, site: Site, ik: Callable[[Site], PoseSolver] | None, seq_cfg: SequenceConfig,
    sequences: dict[tuple[float, ...], BreakingSequence], guard: TravelGuard | None,
) -> Callable[[np.ndarray], str | None]:
    """Why a breaking point cannot be served (None: it can; its sequence is kept in ``sequences``)."""

    def reach(point: np.ndarray) -> str | None:
        psite = point_site(site, point)
        if guard is not None:
            psite = replace(psite, clearance_m=guard.travel_clearance(site, float(point[2])))
        try:
            seq = BreakingSequence(boom, psite, ik=None if ik is None else ik(psite), config=seq_cfg)
            seq.plan_target(POINT_CELL)
        except UnreachableTarget as err:
            return err.reason
        sequences[tuple(float(v) for v in point)] = seq
        return None

    return reach
