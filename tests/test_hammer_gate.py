"""The hammer runs only on established contact, closed loop on the simulator (ground truth judges).

The simulator's truth (``rock_contact``, ``blank_firing_time``) is independent of the controller's
estimate, so these tests check the controller's own outcome against it.
"""

from __future__ import annotations

import numpy as np

from breaker.control.sequence import SequenceConfig
from breaker.model import Boom, load_boom
from breaker.model.site import default_site
from breaker.runs.campaign import run_rng
from breaker.runs.envelope import Drawer, parse_spec
from breaker.runs.perturb import perturb_urdf
from breaker.runs.report import build_report
from breaker.runs.scenario import run_target

BOOM = load_boom("x88_540r")
SITE = default_site("x88_540r")


def _plant(plant: dict[str, list[float]]) -> Boom:
    env = parse_spec({"plant": plant})
    return Boom.from_xml(perturb_urdf(BOOM.description.xml, Drawer(env, run_rng(0, 0))))


def test_a_detector_firing_in_the_air_never_starts_the_hammer():
    """A hair-trigger detector (2 % of the feed force, one sample, any slowdown counts as held)
    declares contact in free air again and again. Each time the rising force reference pushes the
    tool down with nothing holding it: the contact is withdrawn and the descent resumes, the hammer
    never runs. The force never reached the hammer-on level, so these are air contacts: they do
    not count against ``max_reapproaches`` (0 here) but against ``max_air_contacts``, after which
    the controller reports that nothing held the tool, which is the truth (it never touched the
    rock)."""
    cfg = SequenceConfig(contact_on_fraction=0.02, contact_on_samples=1, contact_stop_ratio=0.99, contact_spread_factor=0.0,
                         max_reapproaches=0, max_air_contacts=3)
    run = run_target(BOOM, SITE, 35, seed=35, config=cfg, max_time_s=200.0)
    report = build_report(run)
    res = run.sequence.result
    assert res is not None and len(res.air_contacts) == cfg.max_air_contacts + 1
    assert res.withdrawn_contacts == []
    assert not run.hammer_on.any() and report["blank_firing_s"] == 0.0
    assert run.first_contact_time is None  # the truth: never touched
    assert report["controller_outcome"] == "no_hold" and report["false_contacts"] == 0


def test_wider_valve_overlaps_hammer_only_on_the_rock():
    """Every valve overlap 0.05 of spool travel wider than the URDF (the envelope's edge): the
    position loop alone leaves a large static error and the feed force short. With the integral
    action the tool settles above the cell, the hammer starts only once the rock holds the force
    (the simulator's truth: in contact at that instant) and the run completes with the blank
    firing within its target."""
    plant = _plant({"overlap_offset": [0.05, 0.05]})
    cfg = SequenceConfig()
    run = run_target(BOOM, SITE, 35, seed=35, plant_boom=plant)
    report = build_report(run)
    assert report["completed"], report
    assert report["false_contacts"] == 0 and report["false_breaks"] == 0
    assert report["blank_firing_s"] <= 0.2
    lg = run.sequence.log
    on = np.flatnonzero(np.array(lg.hammer))
    k = int(on[0])
    assert lg.force[k][2] >= cfg.hammer_on_fraction * SITE.feed_force_n
    j = int(np.searchsorted(run.time, lg.time[k]))
    assert run.rock_contact[j]
    # the integral action (and the overlap adaptation) against the overlap: without either the
    # same plant is left far off
    plain = build_report(run_target(BOOM, SITE, 35, seed=35, plant_boom=plant,
                                    config=SequenceConfig(integral_gain=0.0, adaptation=None)))
    assert report["static_error_m"] < 0.25 * plain["static_error_m"]


def test_a_feed_below_the_blows_does_not_start_the_hammer():
    """A hammer-on level of 0.1 x feed (4.5 kN) is far below pc_pedestal's 12 kN percussive
    amplitude: each blow would lift the tool off the rock. The gate waits for the held force to
    outweigh the blows, so the tool touches nothing with the hammer on only after the rock broke
    (until the break is seen), never in a bounce before."""
    boom, site = load_boom("pc_pedestal"), default_site("pc_pedestal")
    amplitude = boom.hydraulics.hammer.percussive_force
    assert 0.1 * site.feed_force_n < amplitude  # the case the rule is for
    cfg = SequenceConfig(hammer_on_fraction=0.1, hammer_pause_fraction=0.05)
    run = run_target(boom, site, 31, seed=31, config=cfg)
    rock = run.final.rocks[0]
    assert rock.broken and rock.broken_at is not None
    blank = run.hammer_on & ~run.rock_contact
    assert not np.any(blank & (run.time < rock.broken_at))
    first_on = int(np.flatnonzero(run.hammer_on)[0])
    assert run.tool_force_z[first_on] >= amplitude
