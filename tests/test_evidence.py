"""Contact and break evidence (breaker/control/evidence.py) against hand-built signals."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from breaker.control.contact_detector import ContactDetector
from breaker.control.evidence import (
    ForceTare,
    VerticalSpeed,
    contact_threshold,
    tool_falling,
    tool_held,
    tool_stopped,
)
from breaker.control.sequence import SequenceConfig
from breaker.errors import InvalidParameter

DT = 0.01


def test_tare_removes_a_free_air_offset():
    rng = np.random.default_rng(0)
    offset = np.array([120.0, -40.0, -6500.0, 300.0])  # a model lighter/heavier than the plant
    tare = ForceTare(4)
    assert np.array_equal(tare.apply(offset), offset)  # no tare yet: unchanged
    tare.start()
    for _ in range(200):
        tare.add(offset + rng.normal(0.0, 50.0, 4))
    assert tare.samples == 200
    fixed = tare.fix()
    assert np.allclose(fixed, offset, atol=4 * 50.0 / np.sqrt(200))
    # a true contact force on top of the same offset comes out as itself
    contact = np.array([0.0, 0.0, 20000.0, 0.0])
    assert np.allclose(tare.apply(offset + contact), contact + (offset - fixed))
    # a new window keeps the old offset until fixed; an empty window keeps it too
    tare.start()
    assert np.array_equal(tare.fix(), fixed)
    tare.clear()
    assert np.array_equal(tare.offset, np.zeros(4))


def test_the_tare_spread_is_the_windows_standard_deviation():
    rng = np.random.default_rng(1)
    tare = ForceTare(1, window=50)
    values = rng.normal(-3000.0, 700.0, 120)
    tare.start()
    for v in values:
        tare.add(np.array([v]))
    tare.fix()
    last = values[-50:].tolist()  # the window keeps the latest 50
    assert tare.spread[0] == pytest.approx(statistics.pstdev(last), rel=1e-12)
    assert tare.offset[0] == pytest.approx(statistics.fmean(last), rel=1e-12)
    tare.clear()
    assert tare.spread[0] == 0.0


@given(floor=st.floats(1.0, 1e5), spread=st.floats(0.0, 1e5), factor=st.floats(0.0, 10.0))
def test_the_contact_threshold_is_the_larger_of_floor_and_spread_multiple(floor, spread, factor):
    on = contact_threshold(floor, spread, factor)
    assert on >= floor and on >= factor * spread
    assert on in (floor, factor * spread)


def test_the_contact_threshold_keeps_gaussian_noise_below_it():
    """4 sigma: Gaussian noise of the measured spread crosses it on about 3e-5 of the samples
    (the normal tail, erfc(4 / sqrt 2) / 2), so two samples on end practically never do."""
    rng = np.random.default_rng(2)
    sigma = 2500.0
    on = contact_threshold(100.0, sigma, 4.0)
    noise = rng.normal(0.0, sigma, 200_000)
    rate = float(np.mean(noise > on))
    assert rate == pytest.approx(0.5 * math.erfc(4.0 / math.sqrt(2.0)), abs=3e-5)
    for bad in ((0.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, math.nan)):
        with pytest.raises(InvalidParameter):
            contact_threshold(*bad)


@given(measured=st.floats(-1.0, 1.0), commanded=st.floats(0.0, 0.5), ratio=st.floats(0.01, 0.99))
def test_a_tool_going_up_or_down_fast_is_never_held(measured, commanded, ratio):
    held = tool_held(measured, commanded, ratio)
    assert held == (commanded > 0.0 and abs(measured) < ratio * commanded)
    if held:
        assert tool_stopped(measured, commanded, ratio)  # held implies stopped (not conversely)
    assert tool_held(measured, commanded, ratio) == tool_held(-measured, commanded, ratio)


def test_a_hunting_tool_turning_round_is_not_held():
    """A tool hunting +-3 cm at 1.4 Hz across the valve overlap (the thesis plant in free air)
    while commanded down at 0.05 m/s: its force estimate peaks at the top turning point, where the
    tool stops going up for a moment. The one-sided stop evidence passes on every upward half;
    the two-sided one only near the turning points, never for long."""
    t = np.arange(0.0, 3.0, DT)
    z = 0.8 - 0.05 * t + 0.03 * np.sin(2.0 * math.pi * 1.4 * t)
    speed = VerticalSpeed(DT, 12.0)
    down = np.array([-speed.update(float(zk)) for zk in z])
    stopped = np.array([tool_stopped(d, 0.05, 0.5) for d in down])
    held = np.array([tool_held(d, 0.05, 0.5) for d in down])
    assert stopped.mean() > 0.4
    assert held.mean() < 0.1
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, held.astype(int), 0]) != 0))[::2]
    assert runs.max() <= 3  # at most 30 ms on end


def test_vertical_speed_follows_a_constant_descent():
    v = -0.05  # m/s
    speed = VerticalSpeed(DT, 12.0)
    out = [speed.update(1.0 + v * k * DT) for k in range(100)]
    assert out[0] == 0.0
    assert out[-1] == pytest.approx(v, rel=1e-6)  # a ramp's finite difference is its slope
    speed.reset()
    assert speed.update(0.3) == 0.0
    with pytest.raises(InvalidParameter):
        VerticalSpeed(DT, 60.0)  # above Nyquist
    with pytest.raises(InvalidParameter):
        VerticalSpeed(0.0, 5.0)


def _contact_decisions(z: np.ndarray, force: np.ndarray, commanded_down: float) -> list[bool]:
    det = ContactDetector(5000.0, 2500.0, 2, 3)
    speed = VerticalSpeed(DT, 12.0)
    out = []
    for zk, fk in zip(z, force, strict=True):
        vz = speed.update(float(zk))
        out.append(det.update(float(fk)) and tool_stopped(-vz, commanded_down, 0.5))
    return out


def test_force_rise_without_the_tool_stopping_is_not_contact():
    n = 100
    force = np.where(np.arange(n) > 40, 8000.0, 0.0)  # a force step, e.g. an offset appearing
    moving = 0.8 - 0.05 * DT * np.arange(n)  # the tool keeps descending at the commanded 0.05 m/s
    assert not any(_contact_decisions(moving, force, 0.05))
    # the same rise with the tool stopped (it met a rock at sample 30) is contact
    stopped = np.maximum(moving, moving[30])
    decisions = _contact_decisions(stopped, force, 0.05)
    assert any(decisions) and not any(decisions[:41])
    # nothing commanded down: the tool standing still is no evidence
    assert not tool_stopped(0.0, 0.0, 0.5)


def test_force_drop_without_downward_motion_is_not_a_break():
    assert not tool_falling(0.0, 0.0, 0.003, 0.05)
    assert not tool_falling(-0.01, -0.2, 0.003, 0.05)  # going up is not a fall
    assert tool_falling(0.004, 0.0, 0.003, 0.05)  # dropped below where it met the rock
    assert tool_falling(0.0, 0.08, 0.003, 0.05)  # moving down fast


@pytest.mark.parametrize(
    ("field", "value"),
    [("tare_window_s", 0.0), ("tare_window_s", 3.0), ("tare_warn_fraction", -0.1), ("speed_cutoff_hz", 80.0),
     ("contact_stop_ratio", 1.0), ("break_drop_m", 0.0), ("break_speed_m_s", float("nan"))],
)
def test_evidence_settings_are_validated(field, value):
    with pytest.raises(InvalidParameter) as err:
        SequenceConfig(**{field: value})
    assert err.value.name == field


def test_actuator_integral_works_off_a_constant_error_within_its_limit():
    from breaker.control.actuator_controller import ActuatorController
    from breaker.control.deadband import compensation_for
    from breaker.control.filtered_p import FilteredPGains
    from breaker.model import load_boom

    boom = load_boom("x88_540r")
    gains = FilteredPGains((1.0,) * len(boom.actuators), (0.2228,) * len(boom.actuators))
    valves = compensation_for(boom)
    n = len(boom.actuators)
    e = np.full(n, 0.002)
    plain = ActuatorController(gains, valves, DT)
    pi = ActuatorController(gains, valves, DT, integral_gain=2.0, integral_limit=0.01)
    for k in range(1, 51):
        plain.step(e, np.zeros(n))
        pi.step(e, np.zeros(n), integrate=True)
        # forward Euler of K_i e: 2 * 0.002 * k * dt, below the limit here
        assert np.allclose(pi.velocity_demand - plain.velocity_demand, 2.0 * 0.002 * k * DT)
    for _ in range(2000):
        pi.step(e, np.zeros(n), integrate=True)
    assert np.allclose(pi.integral, 0.01)  # clamped
    held = pi.integral.copy()
    pi.step(-e, np.zeros(n))  # not integrating: held
    assert np.array_equal(pi.integral, held)
    pi.reset_integral()
    assert not pi.integral.any()
    with pytest.raises(InvalidParameter):
        ActuatorController(gains, valves, DT, integral_gain=-1.0)


def test_actuator_integral_limit_per_actuator():
    from breaker.control.actuator_controller import ActuatorController
    from breaker.control.deadband import compensation_for
    from breaker.control.filtered_p import FilteredPGains
    from breaker.model import load_boom

    boom = load_boom("x88_540r")
    n = len(boom.actuators)
    gains = FilteredPGains((1.0,) * n, (0.2228,) * n)
    valves = compensation_for(boom)
    limit = 0.1 * np.minimum(*valves.max_velocity())  # what the sequence gives it
    pi = ActuatorController(gains, valves, DT, integral_gain=5.0, integral_limit=limit)
    e = np.array([1.0, -0.05, 0.05, -0.05])[:n]
    for _ in range(3000):
        pi.step(e, np.zeros(n), integrate=True)
    assert np.allclose(pi.integral, np.sign(e) * limit)  # each at its own bound
    with pytest.raises(InvalidParameter):
        ActuatorController(gains, valves, DT, integral_gain=1.0, integral_limit=np.ones(n + 1))
    with pytest.raises(InvalidParameter):
        ActuatorController(gains, valves, DT, integral_gain=1.0, integral_limit=-1.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [("hammer_on_fraction", 1.0), ("hammer_on_fraction", 0.0), ("feed_timeout_s", 0.0),
     ("reapproach_drop_m", -0.01), ("max_reapproaches", -1), ("max_reapproaches", 1.5),
     ("integral_limit_fraction", 1.5), ("integral_gain", -1.0), ("hammer_on_percussion_ratio", -1.0)],
)
def test_gate_and_integral_settings_are_validated(field, value):
    with pytest.raises(InvalidParameter) as err:
        SequenceConfig(**{field: value})
    assert err.value.name == field
