"""The run report's metrics against hand-built traces whose true values are known by construction.

A trace: a move down onto the travel point above the cell, settle there, a descent at a known speed onto a rock of known height, hammering
at a known force, the rock breaking at a known time with the tool dropping a known distance,
the controller's nominal reset to the measured position at the break (as the sequence does),
stop, retract, standby. No simulator: each expected number is the one put into the trace.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from breaker.control.sequence import CycleLog, TargetResult
from breaker.model import load_boom
from breaker.model.site import default_site
from breaker.runs.report import REPORT_TARGETS, TARGET_KEYS, build_report, meets, meets_all
from breaker.runs.scenario import RunRecord

BOOM = load_boom("x88_540r")
SITE = default_site("x88_540r")
CELL = 23
Z_ROCK = 0.3  # m
Z_ABOVE = 0.8  # m
SPEED = 0.05  # m/s, descent
FEED = SITE.feed_force_n


def trace(
    dt: float = 0.01,
    drop: float = 0.03,
    force_factor: float = 1.05,
    rock_breaks: bool = True,
    detect_shift_s: float = 0.05,
    touches: bool = True,
    late_dip: tuple[float, float] | None = None,
    slide_m: float = 0.0,
    arrival_m: float = 0.0,
    rebound_m: float = 0.0,
    retract_over_m: float = 0.0,
    stop_recovers: bool = False,
) -> RunRecord:
    """A hand-built run.

    Args:
        dt: Sample period (s).
        drop: How far the tool falls after the true break (m).
        force_factor: True force while hammering, over the feed force.
        rock_breaks: Whether the rock truly breaks (else the controller's break is false).
        detect_shift_s: Contact detection minus the true first contact (s).
        touches: Whether the tool touches the rock at all (else the force is zero throughout).
        late_dip: (time after the stop's end (s), depth (m)): the tool dips below the retract's
            reference once, that long after the stop ended.
        slide_m: The tool slides this far sideways (+Y) on the rock while hammering, linearly
            up to the break, and stays there.
        arrival_m: At the end of the move onto the travel point the tool goes this far past it
            along the move's direction and comes back (a half sine over the first second of the
            settle).
        stop_recovers: In the stop the tool comes back up from where the break left it to the
            reference it held while hammering (linearly in 0.3 s) ...
        rebound_m: ... and goes this far above it (a half sine over the stop's last 0.2 s).
        retract_over_m: After the retract's end the tool goes this far above its goal (a half
            sine over the first 0.4 s of the standby).
    """
    xc, yc = SITE.cell_center(CELL)
    rows: list[tuple[str, float, float, float, bool, float, float]] = []  # phase, x0_z, z, F, in_rock, x0_dx, dx

    def add(phase: str, seconds: float, x0_z, z, f, rock, dx0=None, dx=None) -> None:  # type: ignore[no-untyped-def]
        for i in range(round(seconds / dt)):
            s = i * dt
            rows.append((phase, x0_z(s), z(s), f(s), rock(s), dx0(s) if dx0 else 0.0, dx(s) if dx else 0.0))

    def bump(s: float, width: float) -> float:
        return math.sin(math.pi * s / width) if 0.0 <= s <= width else 0.0

    # the move: from 0.4 m back (-X) and 0.3 m up onto the travel point, u = (0.8, 0, -0.6)
    move = 2.0

    def along(s: float) -> float:
        return min(1.0, s / (move - 0.1))  # at the goal on the last samples, as a finished move

    add("move_above", move, lambda s: Z_ABOVE + 0.3 * (1.0 - along(s)), lambda s: Z_ABOVE + 0.3 * (1.0 - along(s)),
        lambda s: 0.0, lambda s: False, lambda s: -0.4 * (1.0 - along(s)), lambda s: -0.4 * (1.0 - along(s)))
    add("settle", 2.0, lambda s: Z_ABOVE, lambda s: Z_ABOVE - 0.6 * arrival_m * bump(s, 1.0), lambda s: 0.0,
        lambda s: False, None, lambda s: 0.8 * arrival_m * bump(s, 1.0))
    t_descent = (Z_ABOVE - Z_ROCK) / SPEED
    add("approach", t_descent, lambda s: Z_ABOVE - SPEED * s, lambda s: Z_ABOVE - SPEED * s,
        lambda s: 0.0, lambda s: False)
    t_c = len(rows) * dt  # the tool reaches the rock top at this sample
    f_hammer = FEED * force_factor if touches else 0.0
    if detect_shift_s > 0:
        add("approach", detect_shift_s, lambda s: Z_ROCK - SPEED * s, lambda s: Z_ROCK,
            lambda s: f_hammer, lambda s: touches)
    t_hammer = 3.0
    t_b = t_c + max(detect_shift_s, 0.0) + 2.5  # true break
    broke = rock_breaks and touches
    t_seen = t_b + 0.2  # the controller sees it 0.2 s later
    start = len(rows) * dt

    def z_h(s: float) -> float:
        t = start + s
        return Z_ROCK - (drop * min(1.0, (t - t_b) / 0.1) if broke and t >= t_b else 0.0)

    def f_h(s: float) -> float:
        return 0.0 if broke and start + s >= t_b else f_hammer

    add("hammering", t_seen - start if broke else t_hammer, lambda s: Z_ROCK, z_h, f_h,
        lambda s: touches and not (broke and start + s >= t_b))
    z_stop = rows[-1][2] if broke else Z_ROCK

    def z_stopped(s: float) -> float:
        if not stop_recovers:
            return z_stop
        return z_stop + (Z_ROCK - z_stop) * min(1.0, s / 0.3) + rebound_m * bump(s - 0.3, 0.2)

    add("stop", 0.5, lambda s: z_stop, z_stopped, lambda s: 0.0, lambda s: False)
    if stop_recovers:
        z_stop = Z_ROCK
    t_stop_end = len(rows) * dt

    def retract(s: float) -> float:
        return z_stop + (Z_ABOVE - z_stop) * min(1.0, s / 1.9)

    def retract_true(s: float) -> float:
        if late_dip is not None and abs(t_stop_end + s - (t_stop_end + late_dip[0])) < dt / 2:
            return retract(s) - late_dip[1]
        return retract(s)

    add("retract", 2.0, retract, retract_true, lambda s: 0.0, lambda s: False)
    add("standby", 0.5, lambda s: Z_ABOVE, lambda s: Z_ABOVE + retract_over_m * bump(s, 0.4), lambda s: 0.0,
        lambda s: False)

    n = len(rows)
    time = np.arange(n) * dt
    phase = [r[0] for r in rows]
    z0 = np.array([r[1] for r in rows])
    z = np.array([r[2] for r in rows])
    f = np.array([r[3] for r in rows])
    rock = np.array([r[4] for r in rows])
    dx0 = np.array([r[5] for r in rows])
    dx = np.array([r[6] for r in rows])
    y_true = np.full(n, yc)
    if slide_m:
        hammer_rows = np.flatnonzero(np.array(phase) == "hammering")
        k0, k1 = int(hammer_rows[0]), int(np.searchsorted(time, t_b - 1e-9))
        y_true[k0:k1] = yc + slide_m * (time[k0:k1] - time[k0]) / (time[k1] - time[k0])
        y_true[k1:] = yc + slide_m * (time[k1 - 1] - time[k0]) / (time[k1] - time[k0])
    x_true = np.column_stack([xc + dx, y_true, z])
    q = np.tile(np.asarray(SITE.standby_q, float), (n, 1))
    lg = CycleLog()
    for k in range(n):
        lg.time.append(float(time[k]))
        lg.phase.append(phase[k])
        lg.x0.append(np.array([xc + dx0[k], yc, z0[k], -math.pi]))
        lg.force.append(np.array([0.0, 0.0, f[k], 0.0]))  # a perfect estimate of the raw force
        lg.hammer.append(phase[k] == "hammering")
    contact_at = t_c + detect_shift_s
    res = TargetResult(CELL, 0.0, contact_at=contact_at, broken_at=t_seen if (broke or not rock_breaks) else None,
                       outcome="broken" if (broke or not rock_breaks) else "no_break", standby_at=float(time[-1]))
    seq = SimpleNamespace(log=lg, result=res, results=[res], faults=[], report=None)
    rock_state = SimpleNamespace(broken=broke, broken_at=t_b if broke else None)
    final = SimpleNamespace(rocks=(rock_state,), grid_impacts=0, blank_firing_time=0.0)
    return RunRecord(
        BOOM, SITE, CELL, seq, time, q, x_true, f, rock, np.array(lg.hammer), final,  # type: ignore[arg-type]
        t_c if touches else None,
    )


def test_force_above_the_reference():
    r = build_report(trace(force_factor=1.3))
    assert r["contact_force_error_rel"] == pytest.approx(0.3, abs=1e-9)
    assert r["contact_force_overshoot_rel"] == pytest.approx(0.3, abs=1e-9)
    assert r["impact_peak_force_rel"] == pytest.approx(1.3)
    assert not r["meets_targets"]


def test_reset_nominal_no_longer_hides_the_drop_after_the_break():
    drop = 0.03
    run = trace(drop=drop)
    lg = run.sequence.log
    # what the sequence logs: in stop the nominal is the measured position, error zero there
    stop = np.array(lg.phase) == "stop"
    logged = np.linalg.norm(np.asarray(lg.x0)[stop, :3] - run.tool_position[stop], axis=1)
    assert logged.max() == pytest.approx(0.0, abs=1e-12)
    report = build_report(run)
    # against the planned reference (the contact point held while hammering) the drop counts
    assert report["max_cartesian_error_m"] == pytest.approx(drop, abs=1e-9)
    assert report["break_lunge_m"] == pytest.approx(drop, abs=1e-9)
    # ... once: below the reference it is the lunge, not an overshoot as well
    assert report["approach_overshoot_m"] == pytest.approx(0.0, abs=1e-12)
    assert meets("break_lunge_m", report["break_lunge_m"]) is True  # 3 cm: issue 13's target
    assert meets("break_lunge_m", build_report(trace(drop=0.031))["break_lunge_m"]) is False
    assert report["completed"] and report["false_breaks"] == 0 and report["outcome"] == "broken"


def test_clean_trace_values():
    run = trace(drop=0.004, force_factor=0.97)
    r = build_report(run)
    assert r["impact_speed_m_s"] == pytest.approx(SPEED, rel=1e-6)
    assert r["contact_detection_delay_s"] == pytest.approx(0.05, abs=1e-9)
    assert r["impact_peak_force_rel"] == pytest.approx(0.97)
    assert r["contact_force_error_rel"] == pytest.approx(0.03, abs=1e-9)
    assert r["contact_force_overshoot_rel"] == 0.0
    assert r["max_cartesian_error_m"] == pytest.approx(0.004, abs=1e-9)
    assert r["hammer_drift_m"] == pytest.approx(0.0, abs=1e-12)
    assert r["static_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert r["false_contacts"] == 0 and r["false_breaks"] == 0
    # the estimate equals the raw force: its error against the raw force is zero
    assert r["force_estimate_error_n"] == pytest.approx(0.0, abs=1e-9)
    assert r["meets_targets"], {k: r[k] for k in TARGET_KEYS if meets(k, r[k]) is not True}


def test_a_missing_value_fails():
    for key in TARGET_KEYS:
        assert meets(key, None) is False, key
        if REPORT_TARGETS[key][0] != "==":
            assert meets(key, math.nan) is False, key
    assert meets("force_estimate_error_n", None) is None
    # a rock never touched: no detection delay, no impact: the run fails
    r = build_report(trace(touches=False, rock_breaks=False))
    assert r["contact_detection_delay_s"] is None and r["impact_speed_m_s"] is None
    assert not r["meets_targets"] and not meets_all(r)


def test_false_break_is_counted_and_not_called_broken():
    r = build_report(trace(rock_breaks=False))
    assert r["false_breaks"] == 1
    assert r["controller_outcome"] == "broken" and r["outcome"] == "false_break"
    assert not r["completed"] and not r["meets_targets"]


def test_broken_never_said_of_a_rock_never_touched():
    r = build_report(trace(touches=False, rock_breaks=False))
    assert r["outcome"] == "false_break" and r["false_breaks"] == 1 and not r["completed"]
    # the controller said contact while the tool touched nothing
    assert r["false_contacts"] == 1


def test_false_early_detection_fails():
    r = build_report(trace(detect_shift_s=-0.3))
    assert r["contact_detection_delay_s"] == pytest.approx(-0.3, abs=1e-9)
    assert meets("contact_detection_delay_s", r["contact_detection_delay_s"]) is False
    assert r["false_contacts"] == 1  # at the detection the tool was still above the rock


@pytest.mark.parametrize("dt", [0.01, 0.005])
def test_windows_are_seconds_not_samples(dt):
    """An excursion above the retract's goal 0.2 s after its end is in the 1.5 s window at any
    sample rate; a dip below the moving reference during the retract is lag, not overshoot."""
    r = build_report(trace(dt=dt, drop=0.0, retract_over_m=0.004, late_dip=(1.2, 0.04)))
    assert r["approach_overshoot_m"] == pytest.approx(0.004, abs=1e-6)
    assert r["max_cartesian_error_m"] == pytest.approx(0.04, abs=1e-6)
    assert r["break_lunge_m"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "overshoot", "lunge"),
    [
        ({"arrival_m": 0.012}, 0.012, 0.0),  # past the travel point along the move's direction
        ({"stop_recovers": True, "rebound_m": 0.007}, 0.007, 0.025),  # back past the held reference
        ({"retract_over_m": 0.009}, 0.009, 0.0),  # above the retract's goal
        ({"stop_recovers": True}, 0.0, 0.025),  # the lunge alone: no overshoot
        ({"arrival_m": 0.012, "stop_recovers": True, "rebound_m": 0.007, "retract_over_m": 0.009}, 0.012, 0.025),
    ],
)
def test_overshoot_and_lunge_are_told_apart(kwargs, overshoot, lunge):
    """Known excursions past the reference and a known drop: each counted once, where it is."""
    drop = 0.025 if kwargs.get("stop_recovers") else 0.0
    r = build_report(trace(drop=drop, **kwargs))
    assert r["approach_overshoot_m"] == pytest.approx(overshoot, abs=1e-9)
    assert r["break_lunge_m"] == pytest.approx(lunge, abs=1e-9)


def test_an_excursion_across_the_move_is_error_not_overshoot():
    """Sideways of the move's direction (Y, the move runs in X-Z) the tool goes past nothing."""
    run = trace(drop=0.0)
    settle = np.flatnonzero(np.array(run.sequence.log.phase) == "settle")
    run.tool_position[settle[10:40], 1] += 0.015
    r = build_report(run)
    assert r["approach_overshoot_m"] == pytest.approx(0.0, abs=1e-12)
    assert r["max_cartesian_error_m"] == pytest.approx(0.015, abs=1e-9)


def test_sideways_drift_while_hammering():
    r = build_report(trace(drop=0.0, slide_m=0.03))
    # from the first touch (the tool sat still for the detection delay) to the break
    assert r["hammer_drift_m"] == pytest.approx(0.03, abs=0.03 * 0.02)
    assert meets("hammer_drift_m", r["hammer_drift_m"]) is False
