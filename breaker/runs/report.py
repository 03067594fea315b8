"""The run report: performance figures from the controller's log against the simulator's truth.

Every metric is defined here once, with its unit and target (:data:`REPORT_TARGETS` holds the
same targets for the code). Notation: ``x`` the true tool tip, ``F`` the true upward force of
rock and grid on the tool (raw, the hammer's percussion included), ``F_bar`` that force averaged
over one blow period of the boom's hammer (``<breaker:hammer blow_frequency>``), ``F_ref`` the
site's feed force, ``t_c`` the first true contact of the tool with the rock, ``t_b`` the true
break. Windows are in seconds (module constants), never in samples.

The planned reference ``x_plan``: the sequence resets its nominal ``x0`` to the *measured* tool
position when it detects contact and when it detects the break. The report never measures
against a reset nominal: ``x_plan`` is the logged ``x0`` except in ``stop``, where it is the
nominal the sequence held while hammering (the point of contact above the cell), not the position
measured at break detection, so the drop between the true break and its detection counts.
(The contact reset moves the nominal of ``hammering`` only, a force-controlled phase, whose
position metric, the drift, is taken against the truth.) After a false contact in the air, the
descent the impedance makes while "hammering" counts in ``stop`` too: the tool is that far from
where the plan held it.

Free motion is ``move_above``, ``settle``, ``approach``, ``stop``, ``retract``, ``return``.

| key | unit | target | definition |
|---|---|---|---|
| ``max_cartesian_error_m`` | m | <= 0.05 | max ``|x_plan - x|`` over free motion |
| ``static_error_m`` | m | <= 0.01 | ``|x0 - x|`` at the end of the settle dwell above the cell |
| ``approach_overshoot_m`` | m | <= 0.02 | the position loop's own excursion past its held reference, largest of: at each arrival (end of ``move_above``, ``retract``, ``return``), ``u . (x - x_plan)`` with ``u`` the move's unit direction, from the move's end while ``x_plan`` holds the goal, for ``OVERSHOOT_WINDOW_S`` (after ``move_above``: through the whole settle); in ``stop``, ``z - z_plan`` (above the reference) from the lowest ``z`` of the stop to its end. The drop below the reference after a break is ``break_lunge_m``, not counted here again |
| ``break_lunge_m`` | m | <= 0.03 | drop of ``x`` (Z) after the true break: ``z(t_b)`` minus the lowest ``z`` from ``t_b`` to the end of ``stop``. The target is issue 13's 3 cm: released, the feed's oil-column compression ``F C_zz`` swings the tool through up to ``2 F C_zz`` (:func:`~breaker.control.stability.break_release`: 3.0-3.1 cm at the feed force on x88_540r and ql_twin) within the first trough, 85-135 ms, before a valve can deliver flow |
| ``max_tool_tilt_deg`` | deg | <= 1.0 | true tool axis against the vertical, every sample with the tip over the grid (not in rest, unfold, fold) |
| ``contact_detection_delay_s`` | s | abs <= 0.10 | detected contact minus ``t_c``; its absolute value is compared, so a false early detection fails |
| ``impact_speed_m_s`` | m/s | <= 0.10 | true downward tool speed over the last control period before ``t_c`` |
| ``impact_peak_force_rel`` | 1 | <= 1.0 | max ``F`` from ``t_c`` for ``IMPACT_WINDOW_S``, over ``F_ref`` (the force reference ramps up in that time: a larger peak is the impact) |
| ``contact_force_error_rel`` | 1 | <= 0.10 | RMS of ``(F_bar - F_ref) / F_ref`` over the steady hammering: from ``STEADY_AFTER_S`` after the detected contact to one blow period before the break (or the hammer's end) |
| ``contact_force_overshoot_rel`` | 1 | <= 0.25 | max ``F_bar / F_ref - 1`` over the hammering up to the break, half a blow period in from each end (0 if never above) |
| ``hammer_drift_m`` | m | <= 0.02 | max horizontal distance of ``x`` from where it first touched the rock, from ``t_c`` to the break or the hammer's end |
| ``force_estimate_error_rel`` | 1 | <= 0.10 | RMS of the controller's estimate minus ``F_bar`` while the tool touches the rock, over ``F_ref`` |
| ``force_estimate_error_n`` | N | report | RMS of the estimate minus the raw ``F`` while touching the rock |
| ``false_contacts`` | count | == 0 | contact detections at an instant the tool touches no rock |
| ``false_breaks`` | count | == 0 | break detections before the rock truly broke (or of a rock never broken) |
| ``grid_impacts`` | count | == 0 | the simulator's count of the tool touching the grid |
| ``blank_firing_s`` | s | <= 0.2 | hammer on while the tool touches nothing, summed |
| ``slips`` | count | report | the simulator's count of the tool sliding on the rock (episodes over 1 cm, :data:`~breaker.plants.sim.contact.SLIP_DISTANCE`) |
| ``completed`` | bool | == True | the rock truly broke, the controller detected the break after it, and standby was reached again |

A missing value (the metric could not be taken, e.g. no contact ever) fails its target.
``outcome`` is the controller's outcome, except that a break the truth contradicts is
``"false_break"`` (the controller's word is kept in ``controller_outcome``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from breaker.control.sequence import FREE_MOTION, Phase
from breaker.runs.scenario import RunRecord

#: Window after a move's end in which overshoot is sought (s).
OVERSHOOT_WINDOW_S = 1.5
#: Window after the first true contact in which the impact peak is sought (s).
IMPACT_WINDOW_S = 0.5
#: The steady hammering starts this long after the detected contact (s).
STEADY_AFTER_S = 1.0

#: Report keys in order, with their targets: (comparison, value, meaning).
REPORT_TARGETS: dict[str, tuple[str, float | bool | None, str]] = {
    "max_cartesian_error_m": ("<=", 0.05, "max distance tool to planned reference during free motion (stop included)"),
    "static_error_m": ("<=", 0.01, "tool error at rest above the target (thesis 0.03)"),
    "approach_overshoot_m": ("<=", 0.02, "the position loop's excursion past its held reference (arrivals, the stop after the lunge)"),
    "break_lunge_m": ("<=", 0.03, "drop of the tool after the true break (issue 13: the released oil-column compression)"),
    "max_tool_tilt_deg": ("<=", 1.0, "largest deviation of the tool axis from vertical, above the grid"),
    "contact_detection_delay_s": ("abs<=", 0.10, "detected contact minus true first contact (absolute value)"),
    "impact_speed_m_s": ("<=", 0.10, "true downward tool speed at the first rock contact"),
    "impact_peak_force_rel": ("<=", 1.0, "peak true force in the first 0.5 s of contact over the feed force"),
    "contact_force_error_rel": ("<=", 0.10, "RMS blow-mean force error over the steady hammering, relative"),
    "contact_force_overshoot_rel": ("<=", 0.25, "peak blow-mean force over the feed force, minus 1"),
    "hammer_drift_m": ("<=", 0.02, "sideways drift of the tool on the rock while hammering"),
    "force_estimate_error_rel": ("<=", 0.10, "RMS estimate minus blow-mean true force in contact, relative"),
    "force_estimate_error_n": ("report", None, "RMS estimate minus raw true force in contact"),
    "false_contacts": ("==", 0, "contact detected where the tool touches no rock"),
    "false_breaks": ("==", 0, "break detected before the rock truly broke"),
    "grid_impacts": ("==", 0, "tool touching the grid"),
    "blank_firing_s": ("<=", 0.2, "hammer on without contact, summed"),
    "slips": ("report", None, "tool slides on the rock over 1 cm (simulator truth)"),
    "completed": ("==", True, "the rock truly broke, the break was seen after it, standby reached"),
}
REPORT_KEYS = tuple(REPORT_TARGETS)
#: The keys that have a target.
TARGET_KEYS = tuple(k for k, (op, _, _) in REPORT_TARGETS.items() if op != "report")

#: Free motion in the report: the sequence's free-motion phases and the stop after the break.
FREE = (*(p.value for p in FREE_MOTION), Phase.STOP.value)
_STOP, _HAMMER, _SETTLE, _MOVE = Phase.STOP.value, Phase.HAMMER.value, Phase.SETTLE.value, Phase.MOVE.value
#: The Cartesian moves whose arrival is a turning point.
_ARRIVALS = (_MOVE, Phase.RETRACT.value, Phase.RETURN.value)


def meets(key: str, value: object) -> bool | None:
    """Whether a report value meets its target.

    Returns:
        None for a report-only key; False for a missing (None or non-finite) value.
    """
    op, target, _ = REPORT_TARGETS[key]
    if op == "report":
        return None
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return False
    if op == "==":
        return bool(value == target)
    if not isinstance(target, float | int) or not isinstance(value, float | int):
        return False
    if op == "abs<=":
        return bool(abs(value) <= target)
    return bool(value <= target)


def meets_all(report: dict[str, Any]) -> bool:
    """Whether every key with a target meets it (a missing value fails)."""
    return all(meets(k, report.get(k)) is True for k in TARGET_KEYS)


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def planned_reference(phase: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x_plan`` (m, shape (N, 3)): the logged nominal with the reset at break detection undone.

    In each ``stop`` stretch the nominal is the one held in the last ``hammering`` cycle before
    it (the contact point above the cell); elsewhere it is the logged ``x0``.
    """
    plan = np.array(x0[:, :3], dtype=float)
    stop = phase == _STOP
    starts = np.flatnonzero(stop & ~np.concatenate(([False], stop[:-1])))
    for s in starts:
        if s > 0 and phase[s - 1] == _HAMMER:
            end = s
            while end < phase.size and stop[end]:
                end += 1
            plan[s:end] = plan[s - 1]
    return plan


def _stretches(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) of each run of True in ``mask``."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def arrival_overshoots(t: np.ndarray, phase: np.ndarray, plan: np.ndarray, x: np.ndarray) -> list[float]:
    """The overshoot (m) at the end of each Cartesian move (``move_above``, ``retract``,
    ``return``): the largest ``u . (x - x_plan)``, ``u`` the unit vector from the move's start to
    its goal, from the move's last sample while ``x_plan`` stays at the goal (1 mm), for
    :data:`OVERSHOOT_WINDOW_S`; after ``move_above`` through the settle that follows as well.
    A lag behind the moving reference is tracking error, not overshoot (``max_cartesian_error_m``).
    """
    out: list[float] = []
    for name in _ARRIVALS:
        for a, b in _stretches(phase == name):
            goal = plan[b - 1]
            path = goal - plan[a]
            length = float(np.linalg.norm(path))
            if length < 1e-6:
                continue
            u = path / length
            end = b - 1
            k = end
            while k + 1 < t.size and np.linalg.norm(plan[k + 1] - goal) <= 1e-3 and (
                t[k + 1] - t[end] <= OVERSHOOT_WINDOW_S or (name == _MOVE and phase[k + 1] == _SETTLE)
            ):
                k += 1
            out.append(float(np.max((x[end : k + 1] - plan[end : k + 1]) @ u)))
    return out


def stop_overshoot(phase: np.ndarray, plan: np.ndarray, x: np.ndarray) -> float:
    """The overshoot (m) in each ``stop``: the largest ``z - z_plan`` from the stretch's lowest
    ``z`` to its end (the loop bringing the tool back up past the held reference); what is below
    the reference is the lunge (:func:`build_report`'s ``break_lunge_m``)."""
    worst = 0.0
    for a, b in _stretches(phase == _STOP):
        low = a + int(np.argmin(x[a:b, 2]))
        worst = max(worst, float(np.max(x[low:b, 2] - plan[low:b, 2])))
    return worst


def blow_mean(f: np.ndarray, t: np.ndarray, blow_hz: float) -> np.ndarray:
    """``f`` averaged over one blow period centred on each sample (same length as ``f``)."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    width = max(1, round(1.0 / (blow_hz * dt)))
    if f.size < width:
        return np.full_like(f, float(np.mean(f)) if f.size else math.nan)
    return np.convolve(f, np.ones(width) / width, mode="same")


def _first_index(t: np.ndarray, when: float) -> int:
    return int(np.clip(np.searchsorted(t, when - 1e-9), 0, t.size - 1))


def build_report(run: RunRecord) -> dict[str, Any]:
    """The report of one run: every key of :data:`REPORT_TARGETS`, outcome, timings and more."""
    seq = run.sequence
    lg = seq.log
    site = run.site
    res = seq.result
    feed = site.feed_force_n
    lt = np.asarray(lg.time, dtype=float)
    # align the controller log with the ground truth by time
    idx = np.clip(np.searchsorted(run.time, lt - 1e-9), 0, max(run.time.size - 1, 0))
    x_true = run.tool_position[idx]
    q_true = run.q[idx]
    phase = np.asarray(lg.phase)
    x0 = np.asarray(lg.x0, dtype=float).reshape(-1, 4)[:, :3]
    plan = planned_reference(phase, x0)
    f_true = run.tool_force_z[idx]
    in_rock = run.rock_contact[idx]
    f_est = np.asarray(lg.force, dtype=float).reshape(-1, 4)[:, 2] if lt.size else np.zeros(0)
    blow = run.boom.hydraulics.hammer.blow_frequency
    f_bar = blow_mean(f_true, lt, blow)
    half_blow = 0.5 / blow
    t_c = run.first_contact_time
    rock = run.final.rocks[0]
    t_b = rock.broken_at if rock.broken else None
    hammering = phase == _HAMMER
    t_hammer_end = float(lt[np.flatnonzero(hammering)[-1]]) if hammering.any() else math.nan

    # ---- free motion against the planned reference
    free = np.isin(phase, FREE)
    err = np.linalg.norm(plan - x_true, axis=1)
    max_err = float(err[free].max()) if free.any() else math.nan
    settle = np.flatnonzero(phase == _SETTLE)
    static = float(np.linalg.norm(x0[settle[-1]] - x_true[settle[-1]])) if settle.size else math.nan

    # ---- turning points (windows in seconds): the loop's excursions past a held reference
    stop = np.flatnonzero(phase == _STOP)
    over = arrival_overshoots(lt, phase, plan, x_true)
    if stop.size:
        over.append(stop_overshoot(phase, plan, x_true))
    overshoot = max(0.0, *over) if over else math.nan

    lunge = math.nan
    if t_b is not None and stop.size and t_b <= lt[stop[-1]]:
        w = (lt >= t_b) & (lt <= lt[stop[-1]])
        j = _first_index(lt, t_b)
        lunge = max(0.0, float(x_true[j, 2] - np.min(x_true[w, 2])))

    # ---- tool tilt over the grid (true posture, every sample)
    tilt = 0.0
    moving = ~np.isin(phase, (Phase.UNFOLD.value, Phase.FOLD.value, Phase.REST.value))
    for k in np.flatnonzero(moving):
        if site.cell_at(float(x_true[k, 0]), float(x_true[k, 1])) is None:
            continue
        axis = run.boom.tool_axis(q_true[k])
        tilt = max(tilt, math.degrees(math.acos(min(1.0, max(-1.0, -float(axis[2]))))))

    # ---- contact: detection, impact
    detected = None if res is None else res.contact_at
    delay = math.nan if detected is None or t_c is None else detected - t_c
    impact_speed = peak_rel = drift = math.nan
    if t_c is not None and run.time.size > 2:
        k0 = int(np.searchsorted(run.time, t_c - 1e-9))
        if k0 >= 2:
            z = run.tool_position[:, 2]
            impact_speed = float((z[k0 - 2] - z[k0 - 1]) / (run.time[k0 - 1] - run.time[k0 - 2]))
        w = (run.time >= t_c - 1e-9) & (run.time <= t_c + IMPACT_WINDOW_S)
        if w.any():
            peak_rel = float(np.max(run.tool_force_z[w])) / feed
        end = t_b if t_b is not None else t_hammer_end
        if math.isfinite(end) and end >= t_c:
            w = (run.time >= t_c - 1e-9) & (run.time <= end)
            xy0 = run.tool_position[min(k0, run.time.size - 1), :2]
            drift = float(np.max(np.linalg.norm(run.tool_position[w, :2] - xy0, axis=1)))

    # ---- force regulation (blow-period mean of the true force)
    force_err = overshoot_f = math.nan
    if hammering.any() and detected is not None:
        end = min(t_b, t_hammer_end) if t_b is not None else t_hammer_end
        steady = hammering & (lt >= detected + STEADY_AFTER_S) & (lt <= end - 2.0 * half_blow)
        if steady.any():
            force_err = float(np.sqrt(np.mean(((f_bar[steady] - feed) / feed) ** 2)))
        inner = hammering & (lt >= lt[np.flatnonzero(hammering)[0]] + half_blow) & (lt <= end - half_blow)
        if inner.any():
            overshoot_f = max(0.0, float(np.max(f_bar[inner])) / feed - 1.0)
    est_rel = est_n = math.nan
    if in_rock.any():
        est_rel = float(np.sqrt(np.mean((f_est[in_rock] - f_bar[in_rock]) ** 2))) / feed
        est_n = float(np.sqrt(np.mean((f_est[in_rock] - f_true[in_rock]) ** 2)))

    # ---- false detections and the outcome
    false_contacts = 0
    false_breaks = 0
    for r in list(seq.results) or ([] if res is None else [res]):
        if r.contact_at is not None and not bool(in_rock[_first_index(lt, r.contact_at)]):
            false_contacts += 1
        if r.broken_at is not None and (t_b is None or r.broken_at < t_b):
            false_breaks += 1
    said = None if res is None else res.outcome
    outcome = "false_break" if said == "broken" and false_breaks else said
    completed = bool(
        res is not None and said == "broken" and not false_breaks and t_b is not None and res.standby_at is not None
    )
    report: dict[str, Any] = {
        "max_cartesian_error_m": _finite(max_err),
        "static_error_m": _finite(static),
        "approach_overshoot_m": _finite(overshoot),
        "break_lunge_m": _finite(lunge),
        "max_tool_tilt_deg": _finite(tilt),
        "contact_detection_delay_s": _finite(delay),
        "impact_speed_m_s": _finite(impact_speed),
        "impact_peak_force_rel": _finite(peak_rel),
        "contact_force_error_rel": _finite(force_err),
        "contact_force_overshoot_rel": _finite(overshoot_f),
        "hammer_drift_m": _finite(drift),
        "force_estimate_error_rel": _finite(est_rel),
        "force_estimate_error_n": _finite(est_n),
        "false_contacts": false_contacts,
        "false_breaks": false_breaks,
        "grid_impacts": int(run.final.grid_impacts),
        "blank_firing_s": float(run.final.blank_firing_time),
        "slips": int(getattr(run.final, "slips", 0)),  # a truth of flat rocks only may lack it
        "completed": completed,
        "target": run.target,
        "boom": run.boom.name,
        "outcome": outcome,
        "controller_outcome": said,
        "reason": "" if res is None else res.reason,
        "controller_slips": int(getattr(res, "slips", 0)),
        "faults": list(seq.faults),
        "touched_rock": t_c is not None,
        "rock_broken": t_b is not None,
        "time_to_break_s": None if res is None or res.broken_at is None or res.contact_at is None else res.broken_at - res.contact_at,
        "duration_s": float(run.time[-1] - run.time[0]) if run.time.size else 0.0,
        "feed_force_n": feed,
        "timed_out": run.timed_out,
        "controller": seq.report,
    }
    report["meets_targets"] = meets_all(report)
    return report
