"""The run report: the issue's performance figures from the controller's log and the ground truth.

Every key is in SI units. The targets (in simulation) are those of the issue; the thesis'
results on the real boom are in :data:`REPORT_TARGETS`. Definitions (x0 the nominal reference,
x the true tool tip, F the true upward force of rock and grid on the tool):

* ``max_cartesian_error_m``: max |x0 - x| in the free-motion phases (move above the cell,
  settle, approach until contact, retract, return).
* ``static_error_m``: |x0 - x| at the end of the settle dwell above the cell.
* ``approach_overshoot_m``: the largest excursion past the nominal at the turning points:
  below it for 1.5 s after the stop at the break (the nominal is frozen where the break was
  detected), above it for 1.5 s after the retract ends (the top), below it while settling above
  the cell. The drop between the true break and its detection is ``break_lunge_m``.
* ``max_tool_tilt_deg``: the tool axis against the vertical while the tool is over the grid.
* ``contact_detection_delay_s``: detection minus the simulator's first rock contact.
* ``contact_force_error_rel``: |mean F from 2 s after contact to the break - F_ref| / F_ref.
* ``contact_force_overshoot_rel``: max over the hammering of F averaged over one blow period,
  over F_ref, minus 1 (0 if never above).
* ``force_estimate_error_n``: RMS of the estimate minus F while the tool touches the rock (F
  includes the hammer's percussion; ``force_estimate_error_vs_blow_mean_n`` compares with F
  averaged over a blow period instead).
* ``grid_impacts``, ``blank_firing_s``: the simulator's counts.
* ``completed``: the rock broke (simulator) and the sequence reached standby again.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from breaker.control.sequence import FREE_MOTION, Phase
from breaker.runs.scenario import RunRecord

#: Report keys in order, with their targets: (comparison, value, meaning).
REPORT_TARGETS: dict[str, tuple[str, float | bool | None, str]] = {
    "max_cartesian_error_m": ("<=", 0.05, "max distance tool to nominal reference during free motion (thesis 0.17)"),
    "static_error_m": ("<=", 0.01, "tool error at rest above the target (thesis 0.03)"),
    "approach_overshoot_m": ("<=", 0.02, "overshoot at the approach's turning points (thesis 0.10)"),
    "max_tool_tilt_deg": ("<=", 1.0, "largest deviation of the tool axis from vertical, above the grid"),
    "contact_detection_delay_s": ("<=", 0.10, "detected contact minus true first contact"),
    "contact_force_error_rel": ("<=", 0.10, "steady feed-force error relative to the reference (mean)"),
    "contact_force_overshoot_rel": ("<=", 0.25, "peak over reference at contact (blow-period mean)"),
    "force_estimate_error_n": ("report", None, "RMS estimated minus true tool force in contact"),
    "grid_impacts": ("==", 0, "tool touching the grid"),
    "blank_firing_s": ("<=", 0.2, "hammer on without contact, summed"),
    "completed": ("==", True, "the sequence reached standby again after the rock broke"),
}
REPORT_KEYS = tuple(REPORT_TARGETS)

FREE = tuple(p.value for p in FREE_MOTION)


def meets(key: str, value: object) -> bool | None:
    """Whether a report value meets its target (None for report-only keys or missing values)."""
    op, target, _ = REPORT_TARGETS[key]
    if op == "report" or value is None:
        return None
    if op == "==":
        return bool(value == target)
    assert isinstance(target, float | int) and isinstance(value, float | int)
    return bool(value <= target)


def _nan_to_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def build_report(run: RunRecord) -> dict[str, Any]:
    """The report of one run (the issue's keys, plus the target, outcome and timings)."""
    seq = run.sequence
    lg = seq.log
    site = run.site
    res = seq.result
    lt = np.asarray(lg.time)
    # align the controller log with the ground truth by time
    idx = np.clip(np.searchsorted(run.time, lt - 1e-9), 0, run.time.size - 1)
    x_true = run.tool_position[idx]
    q_true = run.q[idx]
    phase = np.asarray(lg.phase)
    x0 = np.asarray(lg.x0)[:, :3]
    feed = site.feed_force_n

    # free motion: distance to the nominal reference
    free = np.isin(phase, FREE)
    err = np.linalg.norm(x0 - x_true, axis=1)
    max_err = float(err[free].max()) if free.any() else math.nan

    # static error: at the end of the settle dwell above the cell
    settle = np.flatnonzero(phase == Phase.SETTLE.value)
    static = float(err[settle[-1]]) if settle.size else math.nan

    # overshoot at turning points: past the stop of the descent after the break (down), past the
    # top of the retract (up), and below the cell point while settling
    over = [0.0]
    lunge = math.nan
    for name in (Phase.STOP.value, Phase.RETRACT.value):
        ii = np.flatnonzero(phase == name)
        if ii.size == 0:
            continue
        if name == Phase.STOP.value:
            window = np.arange(ii[0], min(ii[-1] + 150, phase.size))
            over.append(float(np.max(x0[window, 2] - x_true[window, 2])))
            # the drop between the true break and the stop (the oil columns' spring releasing)
            broke = run.final.rocks[0].broken_at
            if broke is not None:
                j = int(np.searchsorted(lt, broke))
                lunge = float(x_true[j, 2] - np.min(x_true[j : ii[-1] + 1, 2])) if j <= ii[-1] else math.nan
        else:
            window = np.arange(ii[-1], min(ii[-1] + 150, phase.size))
            over.append(float(np.max(x_true[window, 2] - x0[window, 2])))
    if settle.size:
        over.append(float(np.max(x0[settle, 2] - x_true[settle, 2])))
    overshoot = max(over)

    # tool tilt above the grid (true posture)
    tilt = 0.0
    above = np.array([site.cell_at(float(p[0]), float(p[1])) is not None for p in x_true]) & ~np.isin(
        phase, (Phase.UNFOLD.value, Phase.FOLD.value, Phase.REST.value)
    )
    for k in np.flatnonzero(above)[::5]:
        axis = run.boom.tool_axis(q_true[k])
        tilt = max(tilt, math.degrees(math.acos(min(1.0, max(-1.0, -float(axis[2]))))))

    # contact
    delay = math.nan
    if res is not None and res.contact_at is not None and run.first_contact_time is not None:
        delay = res.contact_at - run.first_contact_time
    hammering = phase == Phase.HAMMER.value
    f_true = run.tool_force_z[idx]
    # the feed force is the mean under the blows: average the true force over one blow period
    blow = run.boom.hydraulics.hammer.blow_frequency
    dt = float(np.median(np.diff(lt))) if lt.size > 1 else 0.01
    width = max(1, round(1.0 / (blow * dt)))
    f_mean = np.convolve(f_true, np.ones(width) / width, mode="same")
    f_est = np.asarray(lg.force)[:, 2]
    force_err = math.nan
    overshoot_f = math.nan
    peak_raw = math.nan
    if hammering.any() and res is not None and res.contact_at is not None:
        hi = np.flatnonzero(hammering)
        t_h = lt[hi]
        t_end = t_h[-1]
        steady = hi[(t_h >= res.contact_at + 2.0) & (t_h <= t_end - 0.05)]
        if steady.size < 20:
            steady = hi[t_h >= t_h[0] + 0.7 * (t_end - t_h[0])]
        force_err = abs(float(np.mean(f_true[steady])) - feed) / feed
        overshoot_f = max(0.0, float(np.max(f_mean[hi[width:-width] if hi.size > 2 * width else hi])) / feed - 1.0)
        peak_raw = float(np.max(f_true[hi]))
    in_contact = run.rock_contact[idx]
    rms = float(np.sqrt(np.mean((f_est[in_contact] - f_true[in_contact]) ** 2))) if in_contact.any() else math.nan
    # against the blow-period mean: the error left once the percussion is averaged out
    rms_mean = float(np.sqrt(np.mean((f_est[in_contact] - f_mean[in_contact]) ** 2))) if in_contact.any() else math.nan

    completed = bool(
        res is not None and res.outcome == "broken" and res.standby_at is not None and run.final.rocks[0].broken
    )
    report: dict[str, Any] = {
        "max_cartesian_error_m": _nan_to_none(max_err),
        "static_error_m": _nan_to_none(static),
        "approach_overshoot_m": _nan_to_none(overshoot),
        "max_tool_tilt_deg": _nan_to_none(tilt),
        "contact_detection_delay_s": _nan_to_none(delay),
        "contact_force_error_rel": _nan_to_none(force_err),
        "contact_force_overshoot_rel": _nan_to_none(overshoot_f),
        "force_estimate_error_n": _nan_to_none(rms),
        "grid_impacts": int(run.final.grid_impacts),
        "blank_firing_s": float(run.final.blank_firing_time),
        "completed": completed,
        "target": run.target,
        "boom": run.boom.name,
        "outcome": None if res is None else res.outcome,
        "reason": "" if res is None else res.reason,
        "faults": list(seq.faults),
        "break_lunge_m": _nan_to_none(lunge),
        "peak_contact_force_n": _nan_to_none(peak_raw),
        "force_estimate_error_vs_blow_mean_n": _nan_to_none(rms_mean),
        "time_to_break_s": None if res is None or res.broken_at is None or res.contact_at is None else res.broken_at - res.contact_at,
        "duration_s": float(run.time[-1] - run.time[0]) if run.time.size else 0.0,
        "feed_force_n": feed,
        "timed_out": run.timed_out,
        "controller": seq.report,
    }
    report["meets_targets"] = all(meets(k, report[k]) is not False for k in REPORT_KEYS)
    return report
