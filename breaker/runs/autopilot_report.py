"""The autopilot session's figures and per-rock report as plain data (JSON-ready, SI units)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from breaker.runs.autopilot import AutopilotResult


def summary(result: AutopilotResult) -> dict[str, Any]:
    """The session's figures as plain data (SI units)."""
    hours = result.time_s / 3600.0
    return {
        "stop_reason": result.stop_reason,
        "cleared": result.cleared,
        "initial_too_big": result.initial_too_big,
        "left_too_big": result.left_too_big,
        "broken": result.broken,
        "motions": result.motions,
        "scans": result.scans,
        "unusable_scans": result.unusable_scans,
        "time_s": result.time_s,
        "rocks_per_hour": result.broken / hours if hours > 0 else 0.0,
        "blank_firing_s": result.blank_firing_s,
        "grid_impacts": result.grid_impacts,
        "min_distance_m": result.min_distance_m,
    }


def session_report(result: AutopilotResult) -> dict[str, Any]:
    """The summary, the per-rock records and the events as plain data (JSON-ready)."""
    rocks = [
        {
            "track": r.track, "detected_s": round(r.detected_s, 3), "extents_m": [round(v, 4) for v in r.extents_m],
            "passes": r.passes, "chosen_point_m": r.chosen_point_m, "attempts": r.attempts, "outcome": r.outcome,
            "broken": r.broken, "time_s": round(r.time_s, 3), "reason": r.reason,
        }
        for r in sorted(result.rocks.values(), key=lambda r: r.track)
    ]
    return {"summary": summary(result), "rocks": rocks, "events": [[round(t, 3), e] for t, e in result.events]}
