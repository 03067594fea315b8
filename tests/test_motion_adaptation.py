"""The motion adaptation (a second valve learning used only in the large moves, its windows held
off after a reversal), against the exact orifice law of a synthetic valve.

The valve below integrates ``Q = g Q_n x sqrt(dp / dp_n)`` with ``x = (|u| - o) / (1 - o)``
beyond the plant's overlap ``o`` (the formula of :class:`ValveSpec`, written here, not taken from
the code under test), optionally after a stand-still of ``play_s`` at each reversal of the spool
(a gear's play taken up, static friction broken).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from breaker.control.actuator_controller import ActuatorController
from breaker.control.adaptation import AdaptationSettings, OverlapAdaptation
from breaker.control.deadband import DeadbandCompensation, ValveSpec
from breaker.control.filtered_p import FilteredPGains
from breaker.control.sequence.config import MOTION_LEARNING
from breaker.control.sequence.motion import LARGE_MOVES
from breaker.control.sequence.phase import Phase
from breaker.control.sequence.phases import ADAPTING, IN_CONTACT
from breaker.errors import InvalidParameter

DT = 0.01
QN, DPN, AREA, SUPPLY = 1.6667e-3, 3.5e6, 0.012, 2.0e7
P_IN = 8.0e6  # meter-in chamber pressure (Pa): drop 12 MPa
GAINS = (2.0,)
TAUS = (0.05,)
#: The motion adaptation's settings as shipped (fast start, gain learning, still windows, hold).
MOTION = {f.name: getattr(MOTION_LEARNING, f.name) for f in dataclasses.fields(MOTION_LEARNING)}


def _valves(overlap: float, gain: float = 1.0) -> DeadbandCompensation:
    return DeadbandCompensation([ValveSpec(QN, DPN, overlap, overlap, AREA, AREA, gain, gain)], SUPPLY)


def _speed(u: float, overlap: float, gain: float) -> float:
    """The stroke speed the exact orifice law gives at spool ``u`` (m/s)."""
    x = max(abs(u) - overlap, 0.0) / (1.0 - overlap)
    return math.copysign(1.0, u) * gain * QN * x * math.sqrt((SUPPLY - P_IN) / DPN) / AREA


def _drive(ad: OverlapAdaptation, spools: list[float], overlap: float, gain: float, seconds: float,
           play_s: float = 0.0, hold_s: float = 0.5) -> None:
    """Feed ``seconds`` of a stroke answering the spools (each held ``hold_s`` in turn) through
    the orifice law, still for ``play_s`` after every change of the spool's side; the reference
    moves along the open side."""
    c, side, since = 0.0, 0.0, 0.0
    hold = round(hold_s / DT)
    for k in range(round(seconds / DT)):
        u = spools[(k // hold) % len(spools)]
        s = math.copysign(1.0, u)
        if s != side:
            side, since = s, 0.0
        since += DT
        if since > play_s:
            c += _speed(u, overlap, gain) * DT
        ad.update(k * DT, np.array([c]), np.array([u]), np.array([P_IN]), np.array([P_IN]), np.array([s * 0.05]))


@settings(max_examples=8, deadline=None)
@given(play=st.floats(0.15, 0.45), opening=st.floats(0.02, 0.06), wide=st.floats(0.2, 0.4), gain=st.floats(0.7, 1.3))
def test_a_reversals_stand_still_is_not_read_as_overlap(play, opening, wide, gain):
    """A valve exactly as its URDF's overlap, behind a stand-still of up to 0.45 s at every
    reversal (gear play, static friction): with the windows held off for ``hold_s`` 0.5 s after
    a reversal the overlap estimate never rises past the truth by more than the scatter
    ``significance`` (the small openings read below ``gain_min_opening``: the method's
    identifiability condition, test_adaptation)."""
    assume(opening * gain < 0.9 * MOTION["gain_min_opening"])
    truth = 0.2
    spools = [truth + (1 - truth) * opening, -(truth + (1 - truth) * opening),
              truth + (1 - truth) * wide, -(truth + (1 - truth) * wide)]
    held = OverlapAdaptation(_valves(truth), DT, AdaptationSettings(**MOTION))
    _drive(held, spools, truth, gain, 24.0, play_s=play, hold_s=1.5)
    assert held.samples.sum() > 0
    assert max(held.overlap_pos[0], held.overlap_neg[0]) <= truth + held.settings.significance


def test_with_the_short_hold_the_same_stand_stills_widen_the_overlap():
    """The contrast: the default hold (0.1 s) reads a 0.3 s stand-still at each reversal as
    overlap (the relay the thesis plant's slew showed with it: x88_540r campaign run 29)."""
    truth = 0.2
    spools = [truth + (1 - truth) * 0.03, -(truth + (1 - truth) * 0.03)]
    bare = OverlapAdaptation(_valves(truth), DT, AdaptationSettings(**{**MOTION, "hold_s": 0.1}))
    _drive(bare, spools, truth, 1.0, 12.0, play_s=0.3, hold_s=1.5)
    assert max(bare.overlap_pos[0], bare.overlap_neg[0]) > truth + bare.settings.significance


def test_a_long_stand_still_inside_a_wider_overlap_is_still_learnt():
    """The hold does not hide the overlap's own stand-still: a spool held 2 s inside a valve 0.05
    wider than its URDF (no flow at all) proves the overlap at least that spool."""
    prior = 0.2
    ad = OverlapAdaptation(_valves(prior), DT, AdaptationSettings(**MOTION))
    u = prior + 0.03
    _drive(ad, [u], prior + 0.05, 1.0, 2.0, hold_s=2.0)
    assert ad.samples[0, 0] > 0
    assert ad.overlap_pos[0] == pytest.approx(u, abs=2e-3)


def _pair(**motion: float) -> tuple[ActuatorController, ActuatorController, OverlapAdaptation, OverlapAdaptation]:
    """A loop with the slow adaptation and a motion adaptation, and one with the slow only."""
    prior = 0.2
    slow_ref = OverlapAdaptation(_valves(prior), DT)
    ref = ActuatorController(FilteredPGains(GAINS, TAUS), slow_ref.valves, DT, adaptation=slow_ref)
    slow = OverlapAdaptation(_valves(prior), DT)
    fast = OverlapAdaptation(_valves(prior), DT, AdaptationSettings(**{**MOTION, **motion}))
    both = ActuatorController(FilteredPGains(GAINS, TAUS), slow.valves, DT, adaptation=slow, motion_adaptation=fast)
    return both, ref, slow, fast


class _Plant:
    """One stroke through the orifice law of a valve 0.05 wider and with 0.7 of the URDF's gain."""

    def __init__(self) -> None:
        self.c = 0.0

    def step(self, u: float) -> float:
        self.c += _speed(u, 0.25, 0.7) * DT
        return self.c


def _run(loop: ActuatorController, seconds: float, motion: bool, t0: float = 0.0, plant: _Plant | None = None) -> list[float]:
    """Track a sinusoidal stroke reference in free air; the spools."""
    from breaker.model import BoomState  # noqa: F401  (the loop reads ``state.strokes`` only)

    plant = plant or _Plant()
    out = []
    p = np.array([P_IN])
    for k in range(round(seconds / DT)):
        t = t0 + k * DT
        ref, vref = 0.05 * math.sin(0.5 * t), 0.025 * math.cos(0.5 * t)
        state = _Strokes(plant.c)
        u = loop.step(np.array([ref - plant.c]), np.array([vref]), p, p, state=state, adapt=True, t=t,  # type: ignore[arg-type]
                      motion=motion)[0]
        out.append(float(u))
        plant.step(float(u))
    return out


class _Strokes:
    """The part of a model update the actuator loop reads: the measured strokes."""

    def __init__(self, c: float) -> None:
        self.strokes = np.array([c])


def test_outside_the_large_moves_the_loop_is_the_one_without_motion_adaptation():
    """Not marked ``motion``, a loop with a motion adaptation gives the spools of the same loop
    without one, cycle for cycle, and the motion adaptation learns nothing."""
    both, ref, _, fast = _pair()
    got = _run(both, 20.0, motion=False)
    want = _run(ref, 20.0, motion=False)
    assert got == want
    assert fast.samples.sum() == 0 and fast.gain_samples.sum() == 0


def test_in_the_large_moves_the_motion_compensation_gives_the_spool_and_learns_the_valve():
    """Marked ``motion``, the spools follow the motion adaptation's own compensation (the slow
    one's is untouched by its estimates) and it learns the plant's lower flow gain."""
    both, _, slow, fast = _pair()
    _run(both, 40.0, motion=True)
    assert fast.gain_samples.sum() > 0
    assert fast.gain_pos[0] == pytest.approx(0.7, rel=0.1)
    assert fast.gain_neg[0] == pytest.approx(0.7, rel=0.1)
    assert slow.gain_pos[0] == 1.0  # the slow adaptation learns no gains (its defaults)
    v = np.array([0.01])
    p = np.array([P_IN])
    assert both.step(np.zeros(1), v, p, p, motion=True)[0] == pytest.approx(fast.valves.spool(both.velocity_demand, p, p)[0])
    assert both.step(np.zeros(1), v, p, p, motion=False)[0] == pytest.approx(slow.valves.spool(both.velocity_demand, p, p)[0])


def test_in_contact_the_motion_adaptation_learns_nothing():
    """A cycle marked ``motion`` and ``contact`` (never so in the sequence) does not feed it."""
    both, _, _, fast = _pair()
    p = np.array([P_IN])
    for k in range(200):
        both.step(np.array([0.01]), np.array([0.02]), p, p, state=_Strokes(0.0), adapt=True, t=k * DT,  # type: ignore[arg-type]
                  contact=True, motion=True)
    assert fast.samples.sum() == 0 and fast.gain_samples.sum() == 0


def test_the_motion_adaptation_needs_a_compensation_of_its_own():
    slow = OverlapAdaptation(_valves(0.2), DT)
    with pytest.raises(InvalidParameter):
        ActuatorController(FilteredPGains(GAINS, TAUS), slow.valves, DT, adaptation=slow,
                           motion_adaptation=OverlapAdaptation(slow.valves, DT))


def test_a_compensation_copy_has_the_urdf_values_not_the_estimates():
    """A copy gives the spool of a fresh compensation of the same valves, whatever was written
    into the original."""
    valves = _valves(0.2)
    fresh = valves.copy()
    valves.set_overlap(0, 0.3, 0.3)
    valves.set_flow_gain(0, 0.5, 0.5)
    copy = valves.copy()
    v, p = np.array([0.004]), np.array([P_IN])
    assert copy.spool(v, p, p)[0] == fresh.spool(v, p, p)[0] == pytest.approx(
        0.2 + 0.8 * 0.004 * AREA / (QN * math.sqrt((SUPPLY - P_IN) / DPN)))


def test_the_large_moves_are_free_air_phases_the_adaptation_learns_in():
    """Every large move is a learning phase and none is a contact phase; the settle and the
    descent are not large moves (their compensation shapes the contact evidence)."""
    assert LARGE_MOVES <= ADAPTING
    assert not LARGE_MOVES & IN_CONTACT
    assert Phase.SETTLE not in LARGE_MOVES and Phase.APPROACH not in LARGE_MOVES and Phase.HAMMER not in LARGE_MOVES




def test_the_rest_loops_integral_waits_out_the_large_moves():
    """The integral belongs to the rest loop (the slow compensation's uncovered overlap): in a large
    move the velocity demand is the filtered P and the feedforward alone, the same as a loop
    without an integral; outside it the held integral adds again, unchanged by the move."""
    def pair() -> tuple[ActuatorController, ActuatorController]:
        with_i = ActuatorController(FilteredPGains(GAINS, TAUS), _valves(0.2), DT, integral_gain=5.0, integral_limit=1.0,
                                    motion_adaptation=OverlapAdaptation(_valves(0.2), DT, MOTION_LEARNING))
        without = ActuatorController(FilteredPGains(GAINS, TAUS), _valves(0.2), DT,
                                     motion_adaptation=OverlapAdaptation(_valves(0.2), DT, MOTION_LEARNING))
        return with_i, without
    loop, plain = pair()
    e = np.array([0.01])
    for _ in range(50):  # wind the integral at rest (the same filter history in both)
        loop.step(e, np.zeros(1), integrate=True)
        plain.step(e, np.zeros(1), integrate=True)
    held = loop.integral.copy()
    assert held[0] > 0.0
    for k in range(30):
        ref = np.array([0.02 * math.sin(0.3 * k)])
        loop.step(e, ref, motion=True)
        plain.step(e, ref, motion=True)
        assert loop.velocity_demand[0] == plain.velocity_demand[0]
    assert loop.integral[0] == held[0]
    loop.step(e, np.zeros(1))
    plain.step(e, np.zeros(1))
    assert loop.velocity_demand[0] == pytest.approx(plain.velocity_demand[0] + held[0], rel=1e-12, abs=1e-15)
