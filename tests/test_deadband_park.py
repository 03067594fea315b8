"""The settle's park and sweep (breaker.control.deadband_park, breaker.control.sequence.settle).

References: a stroke behind a valve whose compensation is off by ``d`` of spool travel, simulated
from its own two-line law (an integrator fed by the real valve's opening, a pure command delay),
against the closed-form conditions of a relay loop with a delay; the park band against the
boom's forward kinematics (finite differences, not the Jacobians the band is built from).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from breaker.control.deadband_park import StrokePark
from breaker.control.sequence import SequenceConfig
from breaker.control.sequence.settle import park_band
from breaker.errors import InvalidParameter
from breaker.model import Boom

DT = 0.01
K = 2.0  # loop gain (1/s)
SPEED = 1.0  # stroke speed per unit of real opening (stroke units per s)


def _plant_step(c: float, u_real: float, overlap: float) -> float:
    """The stroke after one period behind a valve of ``overlap`` given spool ``u_real``."""
    opening = max(abs(u_real) - overlap, 0.0) / (1.0 - overlap)
    return c + math.copysign(SPEED * opening * DT, u_real) if opening > 0.0 else c


def _loop(error0: float, true_overlap: float, comp_overlap: float, delay: int, seconds: float,
          park: StrokePark | None, band: float) -> tuple[np.ndarray, np.ndarray]:
    """A P loop through an overlap compensation ``comp_overlap`` on a valve of ``true_overlap``
    with a command delay of ``delay`` cycles: errors and commanded spools per cycle."""
    c, ref = -error0, 0.0
    queue = [0.0] * delay
    errors, spools = [], []
    for _ in range(round(seconds / DT)):
        e = ref - c
        x = min(abs(K * e) / SPEED, 1.0)
        u = math.copysign(comp_overlap + (1.0 - comp_overlap) * x, e) if e != 0.0 else 0.0
        if park is not None:
            park.step(np.array([e]), np.array([band]))
            u = float(park.apply(np.array([u]))[0])
        queue.append(u)
        c = _plant_step(c, queue.pop(0), true_overlap)
        errors.append(e)
        spools.append(u)
    return np.array(errors), np.array(spools)


@given(st.floats(0.005, 0.03), st.integers(1, 5))
def test_a_relay_valve_limit_cycles_without_the_park_and_rests_in_the_band_with_it(excess, delay):
    """Overcompensated by ``excess``: every demand opens the real valve by at least that, a relay
    of speed ``w = SPEED excess / (1 - o)``. Around the reference the relay reverses only after
    the delay, so the plain loop keeps crossing the reference (a limit cycle of amplitude of the
    order ``w delay dt``); parked, the stroke stops within the coast ``w (delay + 1) dt`` past the
    band's edge, and a band wider than that coast is never left (closed-form condition)."""
    true_o = 0.2
    w = SPEED * excess / (1.0 - true_o)
    coast = w * (delay + 1) * DT
    band = 2.0 * coast
    plain, _ = _loop(0.05, true_o, true_o + excess, delay, 20.0, None, band)
    late = plain[len(plain) // 2:]
    assert np.any(late > 0.0) and np.any(late < 0.0)  # still crossing the reference
    park = StrokePark(1, DT, release=2.0)
    errors, spools = _loop(0.05, true_o, true_o + excess, delay, 20.0, park, band)
    first = int(np.argmax(np.abs(errors) < band))
    assert np.all(np.abs(errors[first:]) <= band + coast + 1e-12)
    assert np.all(spools[first + 1:] == 0.0)  # parked for good: no limit cycle


@given(st.floats(0.005, 0.06), st.floats(0.01, 0.05))
def test_a_dead_zone_is_swept_within_its_width_over_the_rate(deficit, rate):
    """Undercompensated by ``deficit``: a small error's demand stays inside the real overlap. The
    plain loop stands off for good; with the sweep the stroke starts moving once the push has
    covered the deficit left by the demand, at the latest ``deficit / rate`` plus the motion
    window after the start, and then rests in its band."""
    true_o = 0.2
    error0 = 0.004  # the demand's own opening K e0 / SPEED = 0.008: inside the deficit or not
    band = 0.001
    plain, _ = _loop(error0, true_o, true_o - deficit, 1, 5.0, None, band)
    window = 10
    own = (1.0 - (true_o - deficit)) * min(K * error0 / SPEED, 1.0)
    if own < deficit:
        assert np.all(plain == plain[0])  # stands off: no flow
    seconds = deficit / rate + 2.0
    park = StrokePark(1, DT, release=2.0, window=window, sweep_rate=rate, sweep_limit=0.08)
    errors, _ = _loop(error0, true_o, true_o - deficit, 1, seconds, park, band)
    moved = int(np.argmax(errors != errors[0]))
    assert errors[moved] != errors[0]
    assert moved * DT <= deficit / rate + (window + 2) * DT
    assert abs(errors[-1]) <= 2.0 * band


def test_the_push_grows_at_most_by_its_rate_and_drops_only_at_a_park_or_a_reversal():
    """The hand-over is continuous: per cycle the push changes by at most ``rate dt``, except where
    it is dropped (the stroke parked, or its error changed sign: then it starts again from zero)."""
    rng = np.random.default_rng(3)
    rate = 0.03
    park = StrokePark(3, DT, window=5, sweep_rate=rate, sweep_limit=0.08)
    band = np.array([0.01, 0.02, 0.0])
    e = np.array([0.05, -0.08, 0.3])
    last = park.push.copy()
    for _ in range(600):
        e = e + rng.normal(0.0, 0.004, 3) - 0.001 * np.sign(e)
        park.step(e, band)
        step = np.abs(park.push - last)
        restarted = np.abs(park.push) <= rate * DT + 1e-15
        assert np.all(restarted | (step <= rate * DT + 1e-15))
        assert np.all(np.abs(park.push) <= 0.08)
        assert np.all(park.push * e >= 0.0)  # never against the error
        assert not park.parked[2]  # a stroke without a band is never parked
        last = park.push.copy()


def test_one_valve_section_parks_only_with_all_its_members():
    park = StrokePark(2, DT)
    park.step(np.array([0.0, 0.5]), np.array([0.1, 0.1]), groups=((0, 1),))
    assert not park.parked.any()
    park.step(np.array([0.0, 0.05]), np.array([0.1, 0.1]), groups=((0, 1),))
    assert park.parked.all()


def test_the_park_band_shares_the_tolerance_over_the_strokes_by_forward_kinematics(reference_boom: Boom):
    """Moving stroke ``k`` alone by its band moves the tool tip by ``fraction tol / sqrt(n)``
    (finite difference through the forward kinematics of the joint motion that makes it)."""
    boom = reference_boom
    q = 0.5 * (boom.q_lower + boom.q_upper)
    s = boom.state(q)
    tol, fraction = 0.004, 0.5
    band = park_band(s, tol, fraction)
    n = s.J_c.shape[0]
    share = fraction * tol / math.sqrt(n)
    for k in range(n):
        dc = np.zeros(n)
        dc[k] = band[k]
        dq = np.linalg.pinv(s.J_c) @ dc
        moved = np.linalg.norm(boom.tool_position(q + dq) - boom.tool_position(q))
        assert moved == pytest.approx(share, rel=0.02)


def test_settings_are_checked():
    with pytest.raises(InvalidParameter):
        StrokePark(1, DT, release=1.0)
    with pytest.raises(InvalidParameter):
        StrokePark(1, DT, sweep_rate=-0.1)
    with pytest.raises(InvalidParameter):
        StrokePark(1, DT, sweep_limit=1.0)
    with pytest.raises(InvalidParameter):
        StrokePark(1, DT, window=0)
    for bad in ({"settle_park_fraction": 1.0}, {"settle_park_release": 1.0}, {"settle_sweep_rate": -1.0},
                {"settle_sweep_limit": 1.0}, {"settle_move_window_s": 0.0}):
        with pytest.raises(InvalidParameter):
            SequenceConfig(**bad)  # type: ignore[arg-type]


def test_parking_is_off_by_default():
    assert SequenceConfig().settle_park_fraction == 0.0
