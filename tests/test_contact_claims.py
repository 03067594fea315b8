"""The sequence's own outcome agrees with the truth: a slide-off whose re-approach finds no rock
was a break, the contact threshold grows after air contacts (bounded), and the settings are
checked. Synthetic evidence traces with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from breaker.control.sequence import SequenceConfig
from breaker.control.slip import SlipLimits, SlipWatch
from breaker.errors import InvalidParameter

FEED = 20000.0
LIMITS = SlipLimits(lateral_m=0.04, lost_s=0.2, tilt_ratio=0.5, tilt_s=0.1, min_force_n=0.15 * FEED)


def _feed(w: SlipWatch, track: list[tuple[float, float, float, float, bool, bool]]) -> str | None:
    for t, x, fx, fz, dropped, falling in track:
        reason = w.update(t, np.array([x, 0.0, 0.0]), np.array([fx, 0.0, fz, 0.0]), not dropped, dropped, falling, LIMITS)
        if reason is not None:
            return reason
    return None


def test_a_drop_judged_a_slide_off_is_remembered_as_break_like_until_the_next_contact() -> None:
    w = SlipWatch()
    w.start(np.zeros(3))
    still = [(0.01 * k, 0.0, 0.0, FEED, False, False) for k in range(50)]
    slide = [(0.5 + 0.01 * k, 0.0005 * k, 0.0, FEED, False, False) for k in range(41)]
    reason = _feed(w, [*still, *slide, (0.91, 0.021, 0.0, 0.0, True, True)])
    assert reason is not None and w.break_like_t == pytest.approx(0.91)
    w.start(np.array([0.1, 0.0, 0.0]))  # the re-approach declared a contact: an air contact keeps it
    assert w.break_like_t == pytest.approx(0.91)
    w.update(1.5, np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, FEED, 0.0]), True, False, False, LIMITS)
    assert w.break_like_t is None  # the rock holds the tool (the hammer runs): it is still there


def test_a_slip_without_a_fall_is_not_break_like() -> None:
    w = SlipWatch()
    w.start(np.zeros(3))
    reason = None
    for t in np.arange(0.0, 1.0, 0.01):  # slid 4 cm down a face of 8.5 deg, the force held
        tool = np.array([0.06 * t, 0.0, -0.15 * 0.06 * t])
        reason = w.update(t, tool, np.array([0.0, 0.0, FEED, 0.0]), True, False, False, LIMITS)
        if reason is not None:
            break
    assert reason is not None and w.break_like_t is None
    flat = SlipWatch()  # the same drift over a flat top (a slew in its overlap): no slide at all
    flat.start(np.zeros(3))
    assert _feed(flat, [(t, 0.06 * t, 0.0, FEED, False, False) for t in np.arange(0.0, 1.0, 0.01)]) is None
    w2 = SlipWatch()
    w2.start(np.zeros(3))
    gone = [(0.01 * k, 0.0, 0.0, FEED, False, False) for k in range(20)]
    gone += [(0.2 + 0.01 * k, 0.0, 0.0, 0.0, True, False) for k in range(40)]  # beside the rock
    assert _feed(w2, gone) is not None and w2.break_like_t is None


def test_air_contact_settings_are_validated() -> None:
    with pytest.raises(InvalidParameter, match="air_threshold_growth"):
        SequenceConfig(air_threshold_growth=0.9)
    with pytest.raises(InvalidParameter, match="air_check_s"):
        SequenceConfig(air_check_s=0.0)


def test_the_threshold_grows_geometrically_after_air_contacts_up_to_its_cap() -> None:
    from types import SimpleNamespace

    from breaker.control.contact_detector import ContactDetector
    from breaker.control.sequence.approach import raise_threshold

    cfg = SequenceConfig()
    det = ContactDetector(3000.0, 1500.0)
    events: list[str] = []
    ctx = SimpleNamespace(config=cfg, parts=SimpleNamespace(detector=det), site=SimpleNamespace(feed_force_n=FEED),
                          event=events.append)
    seen = []
    for _ in range(12):
        raise_threshold(ctx)  # type: ignore[arg-type]
        seen.append(det.on_threshold)
    cap = cfg.contact_force_fraction * FEED
    expected = [min(3000.0 * cfg.air_threshold_growth ** (k + 1), cap) for k in range(12)]
    assert seen == pytest.approx(expected)
    assert det.off_threshold == pytest.approx(cfg.contact_release_ratio * cap)
    assert len(events) == sum(1 for a, b in zip([3000.0, *expected], expected, strict=False) if b > a)
