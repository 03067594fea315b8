"""Slip of the tool on a rock: the evidence against hand-built signals, and closed loop on an
off-centre convex rock judged by the simulator's truth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import breaker
from breaker.control.sequence import SequenceConfig
from breaker.control.slip import SlipLimits, SlipWatch
from breaker.errors import InvalidParameter
from breaker.model.site import default_site
from breaker.plants.sim import ConvexRock, Rock, random_rock
from breaker.runs.envelope import Envelope, load_spec, parse_spec, shaped_rock
from breaker.runs.report import build_report
from breaker.runs.scenario import run_target

FEED = 35000.0
LIMITS = SlipLimits(lateral_m=0.04, lost_s=0.2, tilt_ratio=0.5, tilt_s=0.1, min_force_n=0.15 * FEED, recent_m=0.01,
                    window_s=0.3)


def watch_over(
    track: list[tuple[float, float, float, float, bool, bool]], slope: float = 0.0
) -> tuple[SlipWatch, str | None]:
    """Feed ``(t, x, fx, fz, dropped, falling)`` samples (tool at (x, 0, -slope |x|): on a face
    of that slope, the rock pushing back unless dropped) after a contact at the origin; the
    first slip's reason."""
    w = SlipWatch()
    w.start(np.zeros(3))
    for t, x, fx, fz, dropped, falling in track:
        force = np.array([fx, 0.0, fz, 0.0])
        reason = w.update(t, np.array([x, 0.0, -slope * abs(x)]), force, not dropped, dropped, falling, LIMITS)
        if reason is not None:
            return w, reason
    return w, None


def test_sliding_down_a_face_is_a_slip_and_a_small_or_level_drift_is_not() -> None:
    ts = np.arange(0.0, 1.0, 0.01)
    # 6 cm down a face of slope 0.3 (17 deg) with the rock pushing back
    _, reason = watch_over([(t, 0.06 * t, 0.0, FEED, False, False) for t in ts], slope=0.3)
    assert reason is not None and "slid" in reason
    _, reason = watch_over([(t, 0.03 * t, 0.0, FEED, False, False) for t in ts], slope=0.3)
    assert reason is None
    # the same 6 cm at the contact's height (a boom drifting over a flat top that holds the
    # feed: thesis plant, x88_540r campaign run 95) and on a face flatter than slide_slope
    assert watch_over([(t, 0.06 * t, 0.0, FEED, False, False) for t in ts])[1] is None
    assert watch_over([(t, 0.06 * t, 0.0, FEED, False, False) for t in ts], slope=0.5 * LIMITS.slide_slope)[1] is None


def test_slip_limits_are_validated() -> None:
    for name, bad in (("lateral_m", 0.0), ("slide_slope", -0.1), ("lost_s", float("nan"))):
        with pytest.raises(InvalidParameter):
            dataclasses.replace(LIMITS, **{name: bad})


def test_the_sideways_fall_after_a_break_is_no_slip() -> None:
    # the tool stood still until the force went, then the fall carries it 6 cm sideways and down
    still = [(0.01 * k, 0.0, 0.0, FEED, False, False) for k in range(50)]
    fall = [(0.5 + 0.01 * k, 0.006 * k, 0.0, 0.0, True, True) for k in range(11)]
    assert watch_over([*still, *fall])[1] is None


def test_a_drop_right_after_sliding_is_a_slide_off_not_a_break() -> None:
    # 1.5 cm sideways in 0.3 s with the rock pushing back, then the force goes and the tool
    # falls: it slid off the edge
    still = [(0.01 * k, 0.0, 0.0, FEED, False, False) for k in range(50)]
    slide = [(0.5 + 0.01 * k, 0.0005 * k, 0.0, FEED, False, False) for k in range(41)]
    _, reason = watch_over([*still, *slide, (0.91, 0.021, 0.0, 0.0, True, True)])
    assert reason is not None and "just before the force dropped" in reason
    # a break: still, then in the detection's delay the fall moves the tool 1.5 cm with the
    # estimate still high
    lunge = [(0.5 + 0.01 * k, 0.0015 * k, 0.0, FEED, False, True) for k in range(10)]
    assert watch_over([*still, *lunge, (0.6, 0.016, 0.0, 0.0, True, True)])[1] is None
    # the same drift spread over seconds before the drop is no slide
    slow = [(0.5 + 0.01 * k, 0.00005 * k, 0.0, FEED, False, False) for k in range(300)]
    assert watch_over([*still, *slow, (3.5, 0.015, 0.0, 0.0, True, True)])[1] is None


def test_a_drop_after_the_force_turned_sideways_is_a_slide_off_and_a_steady_direction_a_break() -> None:
    """The force direction before the drop: a tool reaching the edge is pushed outwards (the
    force tilts by atan(0.25) = 14 deg over 0.3 s) before it loses the rock, while it moves
    only 6 mm sideways (under ``recent_m``); a break keeps the direction it had, whatever its
    bias from a tilted estimate (here 0.2 of the vertical force, constant)."""
    bias = 0.2 * FEED
    still = [(0.01 * k, 0.0, bias, FEED, False, False) for k in range(50)]
    edge = [(0.5 + 0.01 * k, 0.0002 * k, bias + 0.25 * FEED * min(k / 20, 1.0), FEED, False, False) for k in range(31)]
    drop = (0.81, 0.007, 0.0, 0.0, True, True)
    w, reason = watch_over([*still, *edge, drop])
    assert reason is not None and "turned" in reason
    assert w.plan_retry(2, 0.1, 0.25) and w.shift[0] < 0.0  # re-approach against the outward push
    steady = [(0.5 + 0.01 * k, 0.0002 * k, bias * (1.0 + 0.2 * np.sin(k)), FEED, False, False) for k in range(31)]
    assert watch_over([*still, *steady, drop])[1] is None  # a break
    # the tilt in the detection's delay (the fall of a break) is left out
    late = [(0.5 + 0.01 * k, 0.0, bias + (0.4 * FEED if k > 22 else 0.0), FEED, False, k > 22) for k in range(31)]
    assert watch_over([*still, *late, drop])[1] is None


def test_a_force_gone_without_the_tool_going_down_is_a_slip_after_its_time() -> None:
    still = [(0.01 * k, 0.0, 0.0, FEED, False, False) for k in range(20)]
    lost = [(0.2 + 0.01 * k, 0.01, 0.0, 0.0, True, False) for k in range(26)]
    _, reason = watch_over([*still, *lost])
    assert reason is not None and "did not go down" in reason
    assert watch_over([*still, *lost[:15]])[1] is None  # 0.14 s: not yet (a bounce)


def test_a_lasting_tilt_of_the_force_is_a_slip_and_a_brief_or_light_one_is_not() -> None:
    fx = 0.6 * FEED  # 31 deg
    # with the tool sliding along the force and down the face (2 mm per sample, slope 0.3)
    _, reason = watch_over([(0.01 * k, 0.002 * k, fx, FEED, False, False) for k in range(12)], slope=0.3)
    assert reason is not None and "tilted 31 deg" in reason
    # the same estimate with the tool still, or moving against it, or level: the estimate's
    # sideways part alone (a wrong model on a flat rock, mc_compact campaign run 38) is no slip
    assert watch_over([(0.01 * k, 0.0, fx, FEED, False, False) for k in range(30)])[1] is None
    assert watch_over([(0.01 * k, -0.001 * k, fx, FEED, False, False) for k in range(30)], slope=0.3)[1] is None
    assert watch_over([(0.01 * k, 0.001 * k, fx, FEED, False, False) for k in range(30)])[1] is None
    brief = [(0.01 * k, 0.002 * k, fx if k < 5 else 0.0, FEED, False, False) for k in range(15)]
    assert watch_over(brief, slope=0.3)[1] is None
    light = [(0.01 * k, 0.0, 0.6 * 3000.0, 3000.0, False, False) for k in range(30)]  # below the contact force
    assert watch_over(light)[1] is None


def test_the_re_approach_moves_against_the_slide_within_the_cell_and_is_bounded() -> None:
    w, _ = watch_over([(0.01 * k, 0.001 * k, 0.0, FEED, False, False) for k in range(50)], slope=0.3)  # slid towards +x
    assert w.plan_retry(2, 0.1, 0.25)
    assert np.allclose(w.shift, [-0.1, 0.0])
    cell = np.array([3.0, 1.0, 0.6, -np.pi])
    assert w.slid  # straight up from where the slide left the tool
    assert np.allclose(w.retract_goal(cell, np.array([3.05, 1.0, 0.3, -np.pi])), [3.05, 1.0, 0.6, -np.pi])
    assert np.allclose(w.approach_point(cell), [2.9, 1.0, 0.6, -np.pi])
    for _ in range(2):
        w.start(np.zeros(3))
        w.update(0.0, np.array([0.05, 0.0, -0.02]), np.array([0.0, 0.0, FEED]), True, False, False, LIMITS)
        retry = w.plan_retry(2, 0.1, 0.25)
    assert not retry and w.slips == 3
    assert np.linalg.norm(w.shift) <= 0.25 + 1e-12


def test_slip_settings_are_validated() -> None:
    for name, bad in (("slip_lateral_m", 0.0), ("slip_lost_s", 0.0), ("slip_tilt_ratio", -1.0), ("slip_retries", -1), ("slip_retries", 1.5)):
        with pytest.raises(InvalidParameter, match=name):
            SequenceConfig(**{name: bad})


# ------------------------------------------------------------------ the envelope's switch
def test_the_flat_disc_stays_available_and_the_convex_rock_takes_its_place() -> None:
    disc = Rock(3.0, 0.5, 0.3, radius=0.3, stiffness=2e7, break_time=3.0)
    values: dict[str, float] = {}
    assert shaped_rock(Envelope(), 0, 1, disc, 0.0, values) is disc and values["rock.shape"] == 0.0
    assert load_spec(None).rock_shape in ("flat", "convex")
    env = dataclasses.replace(load_spec(None), rock_shape="convex")
    rock = shaped_rock(env, 0, 1, disc, 0.0, values)
    assert isinstance(rock, ConvexRock)
    assert rock.base_z == pytest.approx(0.0) and rock.top_z == pytest.approx(0.3)
    assert rock.stiffness == 2e7 and rock.break_time == 3.0
    lo, hi = env.ranges["rock.friction"]
    assert lo <= rock.friction <= hi and values["rock.friction"] == rock.friction
    assert np.hypot(rock.x - 3.0, rock.y - 0.5) < 0.1
    assert rock.plan_area == pytest.approx(np.pi * 0.3**2, rel=1e-9)  # the disc's footprint
    with pytest.raises(InvalidParameter, match=r"rock\.shape"):
        parse_spec({"rock": {"shape": "cube"}})


# ------------------------------------------------------------------ closed loop
BOOM = breaker.load_boom()
SITE = default_site(BOOM.name)


def off_centre_rock(offset_m: float) -> ConvexRock:
    x, y = SITE.cell_center(23)
    return random_rock(np.random.default_rng(7), x + offset_m, y, SITE.grid_top_z_m, SITE.rock_top_z_m,
                       0.6 * SITE.cell_pitch_m, break_time=4.0)


def hammer_in_the_air(rec: object, rock: ConvexRock) -> float:
    """Longest stretch (s) the hammer ran with the tool over 1 cm from the unbroken rock (truth)."""
    t = rec.time  # type: ignore[attr-defined]
    state = rec.final.rocks[0]  # type: ignore[attr-defined]
    t_b = state.broken_at if state.broken else np.inf
    gap = rock.signed_distance(rec.tool_position)  # type: ignore[attr-defined]
    air = rec.hammer_on & (gap > 0.01) & (t < t_b)  # type: ignore[attr-defined]
    return float(air.sum()) * float(np.median(np.diff(t)))


def test_an_off_centre_rock_pushes_sideways_and_the_sequence_re_approaches_then_breaks_it() -> None:
    rock = off_centre_rock(0.2)
    rec = run_target(BOOM, SITE, 23, seed=0, rock=rock)
    rep = build_report(rec)
    side = np.hypot(*rec.tool_force_xy.T)[rec.rock_contact]
    assert side.max() > 0.3 * SITE.feed_force_n  # the flank pushes the tool outwards
    assert rec.final.slips >= 1  # and it slid (truth)
    assert rec.sequence.result.slips >= 1 and any("re-approach" in text for _, text in rec.sequence.events)
    assert rep["outcome"] == "broken" and rep["completed"] and rep["false_breaks"] == 0
    assert hammer_in_the_air(rec, rock) == 0.0
    assert rep["grid_impacts"] == 0


def test_a_centred_rock_breaks_without_a_slip_in_the_truth_or_the_controller() -> None:
    """The other side of the slide evidence: on the rock's plateau the force stays along the
    hammer axis until the rock gives way, and the drop is a break (simulator truth agrees)."""
    rock = off_centre_rock(0.0)
    rec = run_target(BOOM, SITE, 23, seed=0, rock=rock)
    rep = build_report(rec)
    assert rec.final.slips == 0 and rec.sequence.result.slips == 0
    assert rep["outcome"] == "broken" and rep["completed"] and rep["false_breaks"] == 0


def test_without_retries_a_slip_ends_the_target_slipped_with_the_hammer_off() -> None:
    rock = off_centre_rock(0.2)
    rec = run_target(BOOM, SITE, 23, seed=0, rock=rock, config=SequenceConfig(slip_retries=0))
    rep = build_report(rec)
    assert rep["outcome"] == "slipped" and not rep["completed"] and rep["false_breaks"] == 0
    assert not rec.final.rocks[0].broken and rec.final.slips >= 1
    assert hammer_in_the_air(rec, rock) == 0.0
    hammering = rec.time[rec.hammer_on]
    assert hammering.size and hammering[-1] - hammering[0] < 1.0  # stopped at the slip, not the time limit


def test_a_bounce_off_the_rock_is_no_slip_and_the_same_loss_level_with_the_rock_is() -> None:
    # the force gone for 0.3 s: with the tool above where the rock held it (it bounced up) the
    # hammer pauses and the feed presses it back, no slip; at that height, a slip
    w = SlipWatch()
    w.start(np.zeros(3))
    force = np.zeros(4)
    ts = [0.01 * k for k in range(30)]
    assert all(w.update(t, np.zeros(3), force, False, True, False, LIMITS, lifted=True) is None for t in ts)
    reasons = [w.update(0.3 + t, np.zeros(3), force, False, True, False, LIMITS) for t in ts]
    assert any(r is not None and "did not go down" in r for r in reasons)


def test_a_slide_back_the_other_way_halves_the_re_approach_step() -> None:
    # a ridge at x = 0.03 from the cell centre: the first contact (at 0) slides towards -x,
    # the re-approach at +0.1 slides towards +x; the next point must lie between the two tried
    # (a bisection), not back at 0 where it slid first
    w = SlipWatch()
    for x_contact, slide in ((0.0, -0.05), (0.1, +0.05)):
        w.start(np.array([x_contact, 0.0, 0.0]))
        w.update(0.0, np.array([x_contact + slide, 0.0, -0.02]), np.array([0.0, 0.0, FEED]), True, False, False, LIMITS)
        assert w.plan_retry(5, 0.1, 0.25)
    assert 0.0 < w.shift[0] < 0.1 and w.shift[0] == pytest.approx(0.05)
    # the same direction again keeps stepping (the top is further on)
    w = SlipWatch()
    for x_contact in (0.0, 0.1):
        w.start(np.array([x_contact, 0.0, 0.0]))
        w.update(0.0, np.array([x_contact - 0.05, 0.0, -0.02]), np.array([0.0, 0.0, FEED]), True, False, False, LIMITS)
        w.plan_retry(5, 0.1, 0.25)
    assert w.shift[0] == pytest.approx(0.2)


def test_a_break_like_slide_is_remembered_through_an_air_contact_until_the_rock_holds_the_tool() -> None:
    # slid 1.5 cm in 0.3 s, then the force went and the tool fell: kept as a possible break
    still = [(0.01 * k, 0.0, 0.0, FEED, False, False) for k in range(50)]
    slide = [(0.5 + 0.01 * k, 0.0005 * k, 0.0, FEED, False, False) for k in range(41)]
    w, reason = watch_over([*still, *slide, (0.91, 0.021, 0.0, 0.0, True, True)])
    assert reason is not None and w.break_like_t == pytest.approx(0.91)
    # the re-approach's air contact (detected, withdrawn before any hammering): still kept, so a
    # descent to the floor then reports the break (x88_540r campaign run 10)
    w.start(np.array([0.1, 0.0, 0.3]))
    assert w.break_like_t == pytest.approx(0.91)
    # a contact the rock holds (the watch runs while hammering): the rock is there, no break
    w.update(2.0, np.array([0.1, 0.0, 0.3]), np.array([0.0, 0.0, FEED, 0.0]), True, False, False, LIMITS)
    assert w.break_like_t is None


def test_a_sideways_slide_that_falls_as_a_break_does_is_kept_break_like() -> None:
    # 5 cm sideways and down within the break detection's delay (the force still read as pushing),
    # the tool falling: a slip to re-approach, kept as a possible break (x88_540r run 23)
    w = SlipWatch()
    w.start(np.zeros(3))
    reason = None
    for k in range(10):
        t = 0.01 * k
        reason = w.update(t, np.array([0.005 * k, 0.0, -0.004 * k]), np.array([0.0, 0.0, FEED, 0.0]), True, False, True, LIMITS)
        if reason is not None:
            break
    assert reason is not None and w.break_like_t == pytest.approx(t)
    # the same slide with the tool not falling (down a face at its pace): no break-like mark
    w = SlipWatch()
    w.start(np.zeros(3))
    for k in range(10):
        reason = w.update(0.01 * k, np.array([0.005 * k, 0.0, -0.004 * k]), np.array([0.0, 0.0, FEED, 0.0]), True, False, False, LIMITS)
        if reason is not None:
            break
    assert reason is not None and w.break_like_t is None
