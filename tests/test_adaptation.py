"""Online overlap and flow-gain adaptation against the orifice law (closed form) and the simulator's truth.

The synthetic valve below integrates the overlap model of :class:`ValveSpec` exactly (the flow
``Q = g Q_n x sqrt(dp / dp_n)`` with ``x = (|u| - o) / (1 - o)`` beyond the plant's overlap
``o``), written here from the formula, not from the code under test; the simulator test uses a
plant URDF whose lift valve differs from the controller's by a known amount.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import Phase, assume, given, settings
from hypothesis import strategies as st

from breaker.control.adaptation import AdaptationSettings, OverlapAdaptation
from breaker.control.deadband import DeadbandCompensation, ValveSpec
from breaker.control.sequence import SequenceConfig
from breaker.errors import InvalidParameter
from breaker.model import Boom, load_boom
from breaker.model.site import default_site
from breaker.runs.report import build_report
from breaker.runs.scenario import run_target

DT = 0.01
QN, DPN, AREA, SUPPLY = 1.6667e-3, 3.5e6, 0.012, 2.0e7
P_IN = 8.0e6  # meter-in chamber pressure (Pa): drop 12 MPa
#: The flow-gain adaptation on (off by default) with its fast start.
GAINS = {"gain_min_opening": 0.08, "prior_windows": 5.0}


def _valves(prior_pos: float, prior_neg: float, gain: float = 1.0) -> DeadbandCompensation:
    return DeadbandCompensation([ValveSpec(QN, DPN, prior_pos, prior_neg, AREA, AREA, gain, gain)], SUPPLY)


def _drive(ad: OverlapAdaptation, spools: list[float], overlap: float, gain: float, seconds: float) -> None:
    """Feed ``seconds`` of a stroke answering the spools through the exact orifice law of a valve
    with overlap ``overlap`` and flow gain ``gain``, each spool held for 0.5 s in turn."""
    c = 0.0
    hold = round(0.5 / DT)
    for k in range(round(seconds / DT)):
        u = spools[(k // hold) % len(spools)]
        x = max(abs(u) - overlap, 0.0) / (1.0 - overlap)
        c += math.copysign(1.0, u) * gain * QN * x * math.sqrt((SUPPLY - P_IN) / DPN) / AREA * DT
        ad.update(k * DT, np.array([c]), np.array([u]), np.array([P_IN]), np.array([P_IN]))


@settings(max_examples=25, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate))
@given(
    prior=st.floats(0.1, 0.3),
    delta=st.floats(-0.07, 0.07),
    opening=st.floats(0.02, 0.06),
    wide=st.floats(0.2, 0.4),
    gain=st.floats(0.6, 1.9),
)
def test_overlap_and_flow_gain_converge_to_the_plants(prior, delta, opening, wide, gain):
    """Whatever the plant's overlap within the bound of the URDF's and its flow gain within the
    ratio bound, spools that open it by a small and by a larger amount both ways make both
    estimates converge to the plant's, and the compensation then puts the spool exactly where
    the plant's deadband ends plus the opening the demand needs at the plant's gain.

    The small openings must read as small: a window whose flow shows at least
    ``gain_min_opening`` at the gain estimate feeds the gain, so a small opening times a large
    plant gain past that line leaves the overlap unlearnt (found by hypothesis: opening 0.06 at
    gain 1.5 reads 0.09 > 0.08; the gain then converges to a wrong 0.84). That is the method's
    identifiability limit, kept out of this property and said in the settings' docs."""
    assume(opening * gain < 0.9 * GAINS["gain_min_opening"])
    truth = prior + delta
    valves = _valves(prior, prior)
    ad = OverlapAdaptation(valves, DT, AdaptationSettings(significance=0.0, gain_significance=0.0, **GAINS))
    u1 = truth + (1.0 - truth) * opening
    u2 = truth + (1.0 - truth) * wide
    _drive(ad, [u1, -u1, u2, -u2], truth, gain, 300.0)
    for est in (ad.overlap_pos[0], ad.overlap_neg[0]):
        assert est == pytest.approx(truth, abs=2e-3)
    for est in (ad.gain_pos[0], ad.gain_neg[0]):
        assert est == pytest.approx(gain, rel=1e-2)
    v = gain * QN * 0.1 * math.sqrt((SUPPLY - P_IN) / DPN) / AREA  # the plant's speed at an opening of 0.1
    spool = valves.spool(np.array([v]), np.array([P_IN]), np.array([P_IN]))[0]
    assert spool == pytest.approx(truth + (1.0 - truth) * 0.1, abs=3e-3)


def test_without_gain_adaptation_a_flow_gain_error_biases_the_sample_by_the_closed_form():
    """Flow-gain adaptation off, the plant's flow gain 15 % above the model's: the opening read
    from the flow is 1.15 x the true one, so the overlap converges to
    ``(|u| - 1.15 x) / (1 - 1.15 x)``; the bias grows with the opening (the reason only small
    openings feed the overlap, and the flow gain is learnt beside it)."""
    prior, truth, opening = 0.2, 0.23, 0.08
    ad = OverlapAdaptation(_valves(prior, prior), DT, AdaptationSettings(significance=0.0, gain_min_opening=1.0))
    u = truth + (1.0 - truth) * opening
    _drive(ad, [u], truth, 1.15, 60.0)
    x_read = 1.15 * opening
    expected = (u - x_read) / (1.0 - x_read)
    assert ad.overlap_pos[0] == pytest.approx(expected, abs=1e-4)
    # the bias in closed form: -(1 - o) (x_read - x) / (1 - x_read), about 1 % of travel here
    bias = -(1.0 - truth) * (x_read - opening) / (1.0 - x_read)
    assert ad.overlap_pos[0] - truth == pytest.approx(bias, abs=1e-4)
    assert ad.samples[0, 1] == 0  # the negative side never opened: not touched
    assert ad.overlap_neg[0] == prior
    assert ad.gain_pos[0] == 1.0 and ad.gain_samples.sum() == 0


def test_the_gain_sample_follows_the_closed_form_at_a_wrong_overlap():
    """Overlap learning starved (no small openings), the overlap estimate stays at the URDF's
    0.2 while the plant's is 0.23: a window at the commanded opening ``x_c = (|u| - 0.2) / 0.8``
    reads the gain ``g x / x_c`` (``x`` the plant's opening), the closed-form bias of a wrong
    overlap, and the compensation's speed at that spool is then the plant's."""
    prior, truth, gain, opening = 0.2, 0.23, 1.4, 0.3
    valves = _valves(prior, prior)
    ad = OverlapAdaptation(valves, DT, AdaptationSettings(significance=0.0, gain_significance=0.0, max_opening=0.05, **GAINS))
    u = truth + (1.0 - truth) * opening
    _drive(ad, [u], truth, gain, 60.0)
    assert ad.overlap_pos[0] == prior and ad.samples.sum() == 0
    x_c = (u - prior) / (1.0 - prior)
    assert ad.gain_pos[0] == pytest.approx(gain * opening / x_c, rel=1e-6)
    v = gain * QN * opening * math.sqrt((SUPPLY - P_IN) / DPN) / AREA
    assert valves.spool(np.array([v]), np.array([P_IN]), np.array([P_IN]))[0] == pytest.approx(u, abs=1e-9)


@settings(max_examples=10, deadline=None)
@given(ratio=st.sampled_from([0.2, 5.0]), bound=st.floats(1.2, 3.0))
def test_the_gain_estimate_stays_within_its_ratio_bound(ratio, bound):
    prior = 0.2
    ad = OverlapAdaptation(_valves(prior, prior, gain=1.3), DT, AdaptationSettings(gain_ratio_bound=bound, significance=0.0, **GAINS))
    u = prior + (1.0 - prior) * 0.9  # wide: even a fifth of the gain shows an opening of 0.18
    _drive(ad, [u], prior, 1.3 * ratio, 40.0)
    assert 1.3 / bound - 1e-12 <= ad.gain_pos[0] <= 1.3 * bound + 1e-12
    assert ad.gain_pos[0] == pytest.approx(1.3 * bound ** math.copysign(1.0, ratio - 1.0))


def test_no_motion_only_raises_an_estimate_below_the_spool():
    prior = 0.2
    ad = OverlapAdaptation(_valves(prior, prior), DT, AdaptationSettings(significance=0.0))
    _drive(ad, [0.15, -0.15], 0.3, 1.0, 20.0)  # inside the estimated deadband, no flow: no news
    assert ad.overlap_pos[0] == prior and ad.overlap_neg[0] == prior
    _drive(ad, [0.26], 0.3, 1.0, 60.0)  # open beyond the estimate and still nothing moves
    assert 0.259 < ad.overlap_pos[0] <= 0.26  # at least the spool, never more than it


@settings(max_examples=20, deadline=None)
@given(delta=st.sampled_from([-0.19, 0.3]), bound=st.floats(0.02, 0.1))
def test_the_estimate_stays_within_its_bound(delta, bound):
    prior = 0.2
    ad = OverlapAdaptation(_valves(prior, prior), DT, AdaptationSettings(bound=bound, significance=0.0))
    truth = prior + delta
    u = truth + (1.0 - truth) * 0.05
    _drive(ad, [u], truth, 1.0, 40.0)
    assert prior - bound - 1e-12 <= ad.overlap_pos[0] <= prior + bound + 1e-12
    assert ad.overlap_pos[0] == pytest.approx(prior + math.copysign(bound, delta))


def test_an_insignificant_estimate_leaves_the_urdf_compensation():
    """A plant 0.005 off the URDF: the estimate finds it, the compensation keeps the URDF's
    overlap (the estimate is within its significance), so a valve as its URDF says is compensated
    exactly as without the adaptation."""
    prior = 0.2
    valves = _valves(prior, prior)
    reference = _valves(prior, prior)
    ad = OverlapAdaptation(valves, DT, AdaptationSettings(significance=0.01))
    _drive(ad, [0.25, -0.25], prior + 0.005, 1.0, 60.0)
    assert ad.overlap_pos[0] == pytest.approx(prior + 0.005, abs=1e-3)
    demand = np.array([0.01])
    assert valves.spool(demand)[0] == reference.spool(demand)[0]
    assert ad.events == []  # below the log step too


def test_settings_are_checked():
    for kw in (
        {"window_s": 0.0}, {"bound": 1.5}, {"significance": 0.2}, {"hold_s": -1.0}, {"max_opening": 0.0},
        {"prior_windows": 0.5}, {"gain_min_opening": 0.0}, {"gain_ratio_bound": 1.0}, {"gain_significance": 2.0},
        {"gain_log_step": 0.0}, {"still_step": 1.5},
    ):
        with pytest.raises(InvalidParameter):
            AdaptationSettings(**kw)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameter):
        OverlapAdaptation(_valves(0.2, 0.2), 0.0)
    with pytest.raises(InvalidParameter):
        _valves(0.2, 0.2).set_overlap(0, 1.0, 0.2)
    with pytest.raises(InvalidParameter):
        _valves(0.2, 0.2).set_flow_gain(0, 0.0, 1.0)


def _lift_plant(delta: float) -> tuple[Boom, Boom, float, float]:
    boom = load_boom("x88_540r")
    xml = boom.description.xml
    k = [a.name for a in boom.actuators].index("lift_cylinder")
    valve = boom.hydraulics.actuators[k].valve
    starts = [m.start() for m in re.finditer(r"<breaker:valve ", xml)]
    i = starts[k]
    j = xml.index("/>", i)
    pos, neg = valve.overlap_extend + delta, valve.overlap_retract + delta
    seg = re.sub(r'overlap_extend="[^"]*"', f'overlap_extend="{pos:.4f}"', xml[i:j])
    seg = re.sub(r'overlap_retract="[^"]*"', f'overlap_retract="{neg:.4f}"', seg)
    plant = Boom.from_xml(xml[:i] + seg + xml[j:])
    assert plant.hydraulics.actuators[k].valve.overlap_extend == pytest.approx(pos)
    return boom, plant, pos, neg


@pytest.mark.parametrize("delta", [0.04, -0.04])
def test_on_the_simulator_the_estimate_finds_the_plants_overlap_and_the_static_error_falls(delta):
    """The simulated lift valve's overlap 0.04 of travel wider (narrower) than the URDF's: over
    one target's moves the estimate converges to the simulator's overlap within 0.01 (friction,
    the flow-gain scatter and the valve's own dynamics included), and the static error above the
    cell is smaller than with the URDF's overlap compensated."""
    boom, plant, pos, neg = _lift_plant(delta)
    site = default_site("x88_540r")
    k = [a.name for a in boom.actuators].index("lift_cylinder")
    run = run_target(boom, site, 35, seed=35, plant_boom=plant)
    ad = run.sequence.parts.actuator.adaptation
    assert ad is not None
    assert abs(ad.overlap_pos[k] - pos) < 0.01 and abs(ad.overlap_neg[k] - neg) < 0.01
    adapted = build_report(run)
    fixed = build_report(run_target(boom, site, 35, seed=35, plant_boom=plant, config=SequenceConfig(adaptation=None)))
    assert adapted["completed"] and adapted["false_contacts"] == 0 and adapted["false_breaks"] == 0
    assert adapted["static_error_m"] < fixed["static_error_m"]
    assert any("lift_cylinder" in text and "adapted" in text for _, text in run.sequence.events)


def test_a_still_window_beyond_the_estimate_raises_it_by_its_weight():
    """A spool held beyond the estimate with nothing moving proves the overlap at least that
    spool: with ``still_step`` 1 the first such window puts the estimate on the spool."""
    prior = 0.2
    ad = OverlapAdaptation(_valves(prior, prior), DT, AdaptationSettings(significance=0.0, still_step=1.0))
    _drive(ad, [0.24], 0.3, 1.0, 0.25)  # one window: 0.1 s hold, 0.1 s window
    assert ad.samples[0, 0] == 1
    assert ad.overlap_pos[0] == pytest.approx(0.24, abs=1e-12)


def _wrist_plant(overlap_delta: float, gain: float) -> tuple[Boom, Boom, int]:
    """x88_540r and a plant whose breaker (wrist) valve's retract side has ``overlap_delta`` more
    overlap and the flow gain ``gain``: the campaign's strongest correlate of tilt and tracking
    error (the wrist lags while it retracts slowly in the move above the cell)."""
    boom = load_boom("x88_540r")
    xml = boom.description.xml
    k = [a.name for a in boom.actuators].index("breaker_cylinder")
    valve = boom.hydraulics.actuators[k].valve
    i = [m.start() for m in re.finditer(r"<breaker:valve ", xml)][k]
    j = xml.index("/>", i)
    seg = re.sub(r'overlap_retract="[^"]*"', f'overlap_retract="{valve.overlap_retract + overlap_delta:.4f}"', xml[i:j])
    seg = re.sub(r'\s*flow_gain_retract="[^"]*"', "", seg) + f' flow_gain_retract="{gain:g}"'
    plant = Boom.from_xml(xml[:i] + seg + xml[j:])
    assert plant.hydraulics.actuators[k].valve.flow_gain_retract == pytest.approx(gain)
    return boom, plant, k


def test_on_the_simulator_a_wider_weaker_wrist_valve_is_learnt_and_the_tilt_falls():
    """The wrist valve's retract side 0.05 of travel wider and with 0.8 of the URDF's flow gain:
    with the flow-gain adaptation and the stand-still weight on, the adapted run tracks closer and holds the tool nearer vertical than the run that keeps the
    URDF's compensation, and its retract overlap estimate ends nearer the plant's than the URDF's."""
    boom, plant, k = _wrist_plant(0.05, 0.8)
    site = default_site("x88_540r")
    truth = plant.hydraulics.actuators[k].valve.overlap_retract
    prior = boom.hydraulics.actuators[k].valve.overlap_retract
    opt_in = SequenceConfig(adaptation=AdaptationSettings(**GAINS, still_step=0.5))
    run = run_target(boom, site, 35, seed=35, plant_boom=plant, config=opt_in)
    adapted = build_report(run)
    fixed = build_report(run_target(boom, site, 35, seed=35, plant_boom=plant, config=SequenceConfig(adaptation=None)))
    ad = run.sequence.parts.actuator.adaptation
    assert ad is not None
    assert abs(ad.overlap_neg[k] - truth) < abs(prior - truth) / 2.0
    assert adapted["completed"] and adapted["false_contacts"] == 0 and adapted["false_breaks"] == 0
    assert adapted["max_tool_tilt_deg"] < fixed["max_tool_tilt_deg"]
    assert adapted["max_cartesian_error_m"] < fixed["max_cartesian_error_m"]


def _free_then_held(ad: OverlapAdaptation, overlap: float, u: float, free_s: float, held_s: float,
                    contact_at: float | None) -> None:
    """The stroke answers ``u`` through the exact orifice law for ``free_s``, then a rock holds it
    still with the spool still open for ``held_s``; contact is reported at ``contact_at`` (s)."""
    c = 0.0
    for k in range(round((free_s + held_s) / DT)):
        t = k * DT
        if contact_at is not None and t >= contact_at and not ad.in_contact:
            ad.set_contact(t, True)
        if t < free_s:
            x = max(abs(u) - overlap, 0.0) / (1.0 - overlap)
            c += math.copysign(1.0, u) * QN * x * math.sqrt((SUPPLY - P_IN) / DPN) / AREA * DT
        ad.update(t, np.array([c]), np.array([u]), np.array([P_IN]), np.array([P_IN]))


def test_a_tool_held_by_a_rock_widens_the_overlap_unless_contact_freezes_the_learning():
    """A valve exactly as its URDF (overlap 0.2), the spool at 0.22 (open 0.025 beyond it): while
    the stroke moves, the estimate stays on 0.2 (the orifice law's own answer). A rock then holds
    the stroke still with the spool open: unfrozen, the stand-stills read as an overlap of at least
    0.22 and the estimate leaves 0.2 upwards; with the contact reported 0.15 s after the stop
    (within ``contact_lookback_s``), the windows of the stop are undone, nothing after is learnt,
    and the estimate is the free motion's, as an adaptation that never saw the stop."""
    prior, u = 0.2, 0.22
    settings_ = AdaptationSettings(significance=0.0, still_step=0.5, contact_freeze=True, contact_lookback_s=0.2)
    free_only = OverlapAdaptation(_valves(prior, prior), DT, settings_)
    _free_then_held(free_only, prior, u, 2.0, 0.0, None)
    assert free_only.overlap_pos[0] == pytest.approx(prior, abs=2e-3)
    unfrozen = OverlapAdaptation(_valves(prior, prior), DT, settings_)
    _free_then_held(unfrozen, prior, u, 2.0, 1.0, None)
    assert unfrozen.overlap_pos[0] > prior + 0.01  # the rock reads as overlap
    frozen = OverlapAdaptation(_valves(prior, prior), DT, settings_)
    _free_then_held(frozen, prior, u, 2.0, 1.0, contact_at=2.15)
    assert frozen.in_contact
    assert frozen.overlap_pos[0] == pytest.approx(free_only.overlap_pos[0], abs=1e-12)
    assert frozen.samples[0, 0] == free_only.samples[0, 0]
    assert frozen.undone >= 1
    # and the compensation uses what the free motion taught: a spool at the URDF's deadband end
    v = QN * 0.1 * math.sqrt((SUPPLY - P_IN) / DPN) / AREA
    assert frozen.valves.spool(np.array([v]), np.array([P_IN]), np.array([P_IN]))[0] == pytest.approx(
        prior + (1.0 - prior) * 0.1, abs=3e-3)


def test_in_contact_the_actuator_loop_compensates_with_the_urdf_values():
    """Gains and an overlap learnt in free motion (a valve 0.05 wider and with 0.7 of the URDF's
    flow gain): out of contact the spool follows the estimates; in contact (the hammering) the
    actuator loop's spool equals that of a loop with the URDF's compensation and no adaptation,
    cycle for cycle; after the contact the learnt values again."""
    from breaker.control.actuator_controller import ActuatorController
    from breaker.control.filtered_p import FilteredPGains

    prior = 0.2
    cfg = AdaptationSettings(significance=0.0, gain_significance=0.0, contact_freeze=True, contact_urdf_overlaps=True,
                             **GAINS)
    ad = OverlapAdaptation(_valves(prior, prior), DT, cfg)
    truth_o, truth_g = prior + 0.05, 0.7
    _drive(ad, [truth_o + (1 - truth_o) * 0.04, -(truth_o + (1 - truth_o) * 0.04),
                truth_o + (1 - truth_o) * 0.3, -(truth_o + (1 - truth_o) * 0.3)], truth_o, truth_g, 60.0)
    assert ad.gain_pos[0] == pytest.approx(truth_g, rel=0.05)
    gains = FilteredPGains((2.0,), (0.05,))
    adapted = ActuatorController(gains, ad.valves, DT, adaptation=ad)
    urdf = ActuatorController(gains, _valves(prior, prior), DT)
    p = np.array([P_IN])
    errors = [0.004, 0.01, -0.006, 0.002]
    learnt = [adapted.step(np.array([e]), np.zeros(1), p, p, t=i * DT)[0] for i, e in enumerate(errors)]
    reference = [urdf.step(np.array([e]), np.zeros(1), p, p)[0] for e in errors]
    assert not np.allclose(learnt, reference, atol=1e-3)  # the estimates differ from the URDF
    for i, e in enumerate(errors):
        got = adapted.step(np.array([e]), np.zeros(1), p, p, t=1.0 + i * DT, contact=True)[0]
        want = urdf.step(np.array([e]), np.zeros(1), p, p)[0]
        assert got == pytest.approx(want, abs=1e-12)
    assert ad.in_contact
    adapted.step(np.array([errors[0]]), np.zeros(1), p, p, t=2.0)
    assert not ad.in_contact  # the learnt values again: the inverse model with the estimates
    v = np.array([0.01])
    o, g = ad.overlap_pos[0], ad.gain_pos[0]
    x_open = v[0] * AREA / (g * QN * math.sqrt((SUPPLY - P_IN) / DPN))
    assert ad.valves.spool(v, p, p)[0] == pytest.approx(o + (1.0 - o) * x_open, abs=1e-9)


def test_the_sequence_marks_contact_from_the_first_force_rise_to_the_end_of_the_hammering():
    """The phases' rule: a move learns and is free; the approach learns, and is in contact from
    its first force rise (the adaptation's opt-in ``contact_freeze`` stops the learning there);
    the hammering is in contact and does not learn; the stop after it neither."""
    from types import SimpleNamespace

    from breaker.control.sequence.phase import Phase as P
    from breaker.control.sequence.phases import valve_learning

    def ask(phase: P, began: bool) -> tuple[bool, bool]:
        return valve_learning(SimpleNamespace(phase=phase, work=SimpleNamespace(contact_began=began)))  # type: ignore[arg-type]

    assert ask(P.MOVE, False) == (True, False)
    assert ask(P.APPROACH, False) == (True, False)
    assert ask(P.APPROACH, True) == (True, True)
    assert ask(P.HAMMER, False) == (False, True)
    assert ask(P.STOP, False) == (False, False)
    assert ask(P.RETRACT, True) == (True, False)
