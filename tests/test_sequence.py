"""The rock-breaking sequence closed loop on the simulator (realistic sensors, overlap, friction).

A representative subset of cells runs by default (near corners and the centre on both booms);
set ``BREAKER_FULL_SWEEP=1`` to run every reachable cell of both booms (a few minutes).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from breaker.control.sequence import BreakingSequence, Phase, SequenceConfig
from breaker.errors import ControlError, UnknownName, UnreachableTarget
from breaker.model import boom_names, load_boom
from breaker.model.site import default_site
from breaker.plants.sim import Rock, SimConfig, Simulator
from breaker.runs.report import REPORT_KEYS, build_report, meets
from breaker.runs.scenario import default_rock, run_target

BOOMS = {name: (load_boom(name), default_site(name)) for name in boom_names()}
SUBSET = {"x88_540r": (11, 35, 64), "mc_compact": (12, 46, 63), "pc_pedestal": (11, 15, 23), "ql_twin": (11, 35, 23)}
#: Every target must be met on every boom, the break lunge's 3 cm included (issue 13's target):
#: released, the feed's oil-column compression swings the tool through up to 2 F C_zz (3.0-3.1
#: cm at the feed on x88_540r and ql_twin, :func:`~breaker.control.stability.break_release`);
#: the early break evidence and the catch (control/sequence/catch.py) keep the first trough within
#: it. The overshoot no longer counts the same drop again (runs/report.py).


def _reachable(name: str) -> list[int]:
    boom, site = BOOMS[name]
    seq = BreakingSequence(boom, site)
    out = []
    for cell in site.cell_numbers():
        try:
            seq.plan_target(cell)
            out.append(cell)
        except UnreachableTarget:
            pass
    return out


#: Cases known to miss a target, and why (strict: the day they pass, the mark must go).
KNOWN = {
    ("ql_twin", 35): "issue 14, open: feed-force error 11.0 % on ql_twin cell 35 (force loop; as on main 2fa0ec3; "
    "passes with SequenceConfig(feed_integral_ratio=0.25, feed_feedforward_fraction=0.75, feed_ramp_feedback=2.0))",
}


def _cases() -> list[object]:
    if os.environ.get("BREAKER_FULL_SWEEP"):
        cases = [(name, cell) for name in BOOMS for cell in _reachable(name)]
    else:
        cases = [(name, cell) for name, cells in SUBSET.items() for cell in cells]
    return [pytest.param(*c, marks=pytest.mark.xfail(strict=True, reason=KNOWN[c])) if c in KNOWN else c for c in cases]


@pytest.mark.parametrize(("name", "cell"), _cases())
def test_target_completes_without_grid_impact(name, cell):
    boom, site = BOOMS[name]
    report = build_report(run_target(boom, site, cell, seed=cell))
    assert report["completed"], report
    assert report["grid_impacts"] == 0
    missed = {k: report[k] for k in REPORT_KEYS if meets(k, report[k]) is False}
    assert not missed, missed


@pytest.mark.parametrize("name", sorted(BOOMS))
def test_unreachable_target_refused_before_moving(name):
    boom, site = BOOMS[name]
    unreachable = sorted(set(site.cell_numbers()) - set(_reachable(name)))
    assert unreachable, "the shipped sites have cells beyond reach"
    seq = BreakingSequence(boom, site)
    with Simulator(boom, rocks=[default_rock(site, unreachable[0])], q0=site.rest_q) as sim:
        with pytest.raises(UnreachableTarget, match=f"cell {unreachable[0]}"):
            seq.start(unreachable[0])
        q0 = sim.truth.q.copy()
        for _ in range(100):
            sim.write(seq.step(sim.read()))
            sim.advance()
        assert seq.phase is Phase.REST
        assert np.max(np.abs(sim.truth.q - q0)) < 1e-3
    with pytest.raises(UnknownName):
        seq.start(77)


def test_unbreakable_rock_lifts_and_reports():
    boom, site = BOOMS["mc_compact"]
    cell = 34
    x, y = site.cell_center(cell)
    rock = Rock(x, y, site.rock_top_z_m, radius=0.15, break_time=1e9)
    run = run_target(boom, site, cell, rock=rock, max_time_s=200.0)
    report = build_report(run)
    assert report["outcome"] == "no_break"
    assert not report["completed"] and not run.timed_out
    assert run.sequence.phase is Phase.STANDBY  # lifted and back at standby
    assert report["grid_impacts"] == 0
    res = run.sequence.result
    assert res is not None and res.contact_at is not None
    hammer_time = np.sum(np.asarray(run.sequence.log.hammer)) * 0.01
    assert hammer_time == pytest.approx(site.hammer_time_limit_s, abs=0.1)
    assert report["blank_firing_s"] <= 0.2


def test_operator_stop_holds_safely_and_resumes():
    boom, site = BOOMS["x88_540r"]
    seq = BreakingSequence(boom, site)
    seq.start(23)
    with Simulator(boom, rocks=[default_rock(site, 23)], q0=site.rest_q) as sim:
        for k in range(3000):
            cmd = seq.step(sim.read())
            sim.write(cmd)
            sim.advance()
            if seq.phase is Phase.MOVE and k > 100:
                break
        seq.stop()
        cmd = seq.step(sim.read())
        assert seq.phase is Phase.HOLD and seq.phase == "hold"
        assert not cmd.enable and not cmd.hammer_on and np.all(cmd.spool == 0.0)
        with pytest.raises(ControlError, match="resume"):
            seq.start(11)
        seq.return_to_rest()  # leaves the hold along a joint move to standby, then folds
        for _ in range(6000):
            sim.write(seq.step(sim.read()))
            sim.advance()
            if seq.phase is Phase.REST:
                break
        assert seq.phase is Phase.REST
        assert np.max(np.abs(sim.truth.q - site.rest_q)) < 0.02
        assert seq.result is not None and seq.result.outcome == "stopped"


def test_plant_fault_goes_to_safe_hold():
    boom, site = BOOMS["mc_compact"]
    seq = BreakingSequence(boom, site)
    seq.start(23)
    with Simulator(boom, q0=site.rest_q) as sim:
        for _ in range(50):
            sim.write(seq.step(sim.read()))
            sim.advance()
        sample = sim.read()
        faulty = type(sample)(sample.time, sample.q, sample.p1, sample.p2, False, "encoder 0x21 stale")
        cmd = seq.step(faulty)
    assert seq.phase is Phase.HOLD and not cmd.enable and not seq.hammer_on
    assert seq.faults == ["plant fault: encoder 0x21 stale"]


@pytest.mark.parametrize("name", sorted(BOOMS))
def test_force_estimate_recovers_injected_force_at_rest(name):
    """Thesis Eq. 3.3 in the loop: a force pushed up at the tool tip of the boom held at standby."""
    boom, site = BOOMS[name]
    seq = BreakingSequence(boom, site, config=SequenceConfig(), record=False)
    force = np.array([0.0, 0.0, 0.8 * site.feed_force_n])
    with Simulator(boom, SimConfig(), q0=site.standby_q, seed=3) as sim:
        est = []
        for k in range(700):
            if k == 100:
                sim.set_tool_force(force)
            sim.write(seq.step(sim.read()))
            sim.advance()
            if k >= 500:
                est.append(seq.force[:3].copy())
    assert seq.phase is Phase.STANDBY
    mean = np.mean(est, axis=0)
    assert abs(mean[2] - force[2]) <= 0.05 * force[2]
    assert np.all(np.abs(mean[:2]) <= 0.05 * force[2])


def test_front_end_view_during_a_run():
    """What the operator page reads: state name, hammer, force estimate, faults, own report."""
    boom, site = BOOMS["x88_540r"]
    run = run_target(boom, site, 35, seed=5)
    seq = run.sequence
    assert seq.phase == "standby" and not seq.busy and not seq.hammer_on and seq.faults == []
    assert seq.force_estimate.shape == (3,)
    own = seq.report
    assert own is not None and own["outcome"] == "broken" and own["target"] == 35
    truth = build_report(run)
    # the controller's measured errors agree with the ground truth's to encoder resolution
    assert own["measured_static_error_m"] == pytest.approx(truth["static_error_m"], abs=2e-3)
    assert abs(own["estimated_feed_force_n"] - site.feed_force_n) < 0.1 * site.feed_force_n
    assert own["contact_at_s"] - run.first_contact_time == pytest.approx(truth["contact_detection_delay_s"])
    # the hammer starts only on the rock holding the feed: in true contact, once the true force
    # has reached the hammer-on level, and no later than the hold time (plus the estimate's lag)
    cfg = seq.config
    gate = cfg.hammer_on_fraction * site.feed_force_n
    first_on = int(np.flatnonzero(run.hammer_on)[0])
    first_held = int(np.flatnonzero(run.tool_force_z >= gate)[0])
    assert run.rock_contact[first_on]
    assert 0.0 <= run.time[first_on] - run.time[first_held] <= cfg.hammer_on_hold_s + 0.1
    reach = seq.reachability()
    assert reach[35] is None and reach[61] is not None and "tilt" in reach[61]


@pytest.mark.parametrize(("name", "dz"), [("x88_540r", 0.2), ("mc_compact", -0.12), ("pc_pedestal", 0.25)])
def test_rock_taller_or_lower_than_expected(name, dz):
    boom, site = BOOMS[name]
    cell = 33
    rock = default_rock(site, cell, top_z=site.rock_top_z_m + dz)
    report = build_report(run_target(boom, site, cell, rock=rock, seed=2))
    assert report["completed"] and report["grid_impacts"] == 0
    assert report["contact_force_overshoot_rel"] <= 0.25
    assert report["contact_detection_delay_s"] <= 0.1


def test_thesis_times_of_flight():
    boom, site = BOOMS["x88_540r"]
    run = run_target(boom, site, 11, config=SequenceConfig(travel_time_s=15.0), seed=11)
    ev = {text: t for t, text in run.sequence.events}
    assert ev["phase settle"] - ev["phase move_above"] == pytest.approx(15.0, abs=0.02)
    report = build_report(run)
    assert report["completed"] and report["max_cartesian_error_m"] <= 0.05


def test_sequence_on_the_qp_ik():
    """The sequence on the QP differential IK (what a boom without a closed form gets)."""
    from breaker.control.qp_pose_solver import QpPoseSolver

    boom, site = BOOMS["mc_compact"]
    ik = QpPoseSolver(boom, np.array(site.standby_q), 0.01, site.floor_z_m - 0.01)
    report = build_report(run_target(boom, site, 34, seed=4, ik=ik))
    assert report["completed"] and report["grid_impacts"] == 0
    missed = {k: report[k] for k in REPORT_KEYS if meets(k, report[k]) is False}
    assert not missed, missed


@pytest.mark.xfail(strict=True, reason="issue 14, open: pc_pedestal does not reach the 45 kN feed force on rows 5-6")
def test_pedestal_boom_far_rows_reach_the_feed_force():
    boom, site = BOOMS["pc_pedestal"]
    report = build_report(run_target(boom, site, 53, seed=53))
    assert report["completed"] and meets("contact_force_error_rel", report["contact_force_error_rel"])


def test_pedestal_far_row_with_the_fed_ramp_and_integral():
    """The same row with the ramp's oil-column flow fed forward and the integral action on
    (SequenceConfig's feed_* settings): the feed force is reached and held."""
    boom, site = BOOMS["pc_pedestal"]
    cfg = SequenceConfig(feed_integral_ratio=0.25, feed_feedforward_fraction=0.75, feed_ramp_feedback=2.0)
    report = build_report(run_target(boom, site, 53, seed=53, config=cfg))
    assert report["completed"] and meets("contact_force_error_rel", report["contact_force_error_rel"])


def test_lighter_hammer_than_the_model_fakes_no_contact():
    """A plant whose hammer is 20 % lighter than the model (the campaign's URDF perturbation):
    the untared estimate reads an upward force in the air. The free-air tare and the motion
    evidence keep the sequence from hammering the air: the rock is met, broken, and no contact
    or break is reported where the truth has none."""
    from breaker.model import Boom
    from breaker.runs.campaign import run_rng
    from breaker.runs.envelope import Drawer, parse_spec
    from breaker.runs.perturb import perturb_urdf

    boom, site = BOOMS["x88_540r"]
    env = parse_spec({"plant": {"hammer_mass_scale": [0.8, 0.8]}})
    plant = Boom.from_xml(perturb_urdf(boom.description.xml, Drawer(env, run_rng(0, 0))))
    run = run_target(boom, site, 35, seed=35, plant_boom=plant)
    report = build_report(run)
    assert report["false_contacts"] == 0
    assert report["false_breaks"] == 0
    assert report["completed"], report
    # the tare took the model error out: what the estimate reads in the air is the model's fault
    # (closed form: the missing hammer weight, 0.2 m g, seen as an upward force; the simulator's
    # pressure sensor offsets and seal friction add their share)
    missing = (boom.model.inertias[boom.model.njoints - 1].mass - plant.model.inertias[plant.model.njoints - 1].mass) * 9.81
    offset = float(run.sequence.parts.tare.offset[2])
    assert offset == pytest.approx(missing, rel=0.1)
