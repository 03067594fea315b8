"""The break's early evidence and the catch after it (control/sequence/catch.py).

Unit checks against closed forms (a ramp's slope, the compliance's column, the valves' full
opening), and closed loop on the simulator with its truth as the judge: blows that bounce the
tool off a rock that never breaks never make a break (or a catch); a real break is seen within
a few control periods and caught.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from breaker.control.sequence import SequenceConfig
from breaker.control.sequence.assembly import assemble
from breaker.control.sequence.catch import (
    Catch,
    ReleaseWatch,
    catch_rate,
    early_break,
    stored_compression,
)
from breaker.errors import InvalidParameter
from breaker.model import load_boom
from breaker.model.resources import boom_names
from breaker.model.site import default_site
from breaker.plants.sim import Rock
from breaker.runs.report import build_report
from breaker.runs.scenario import run_target

BOOM = load_boom("x88_540r")
SITE = default_site("x88_540r")


def test_release_rate_is_the_slope_of_a_ramp():
    watch = ReleaseWatch(0.01)
    assert watch.update(1000.0) == 0.0 and watch.update(900.0) == 0.0  # two samples: no rate yet
    for k in range(2, 10):
        rate = watch.update(1000.0 - 100.0 * k)
    assert rate == pytest.approx(-1.0e4)
    watch.reset()
    assert watch.update(0.0) == 0.0
    with pytest.raises(InvalidParameter, match="dt"):
        ReleaseWatch(0.0)


def test_released_needs_both_the_level_and_the_rate():
    feed = 10000.0
    watch = ReleaseWatch(0.01)
    for f in (9000.0, 8000.0, 7000.0):  # falling at 10 feed forces per second, below 0.8 feed
        watch.update(f)
    assert watch.released(7000.0, feed, 0.8, 6.0)
    assert not watch.released(7000.0, feed, 0.8, 12.0)  # not fast enough
    assert not watch.released(8500.0, feed, 0.8, 6.0)  # not low enough
    slow = ReleaseWatch(0.01)
    for f in (7200.0, 7100.0, 7000.0):  # low, but the slow sag of a softening rock
        slow.update(f)
    assert not slow.released(7000.0, feed, 0.8, 6.0)


@pytest.mark.parametrize("name", boom_names())
def test_stored_compression_against_the_simulators_static_deflection(name: str) -> None:
    """The columns' deflection on all four task axes (x, y, z, pitch) against the simulator (an
    independent engine: its own chambers, valves closed, no friction) holding the same upward
    tool force: the mean of the undamped ringing about the new equilibrium, mapped to the task
    axes through the task Jacobian (a first-order map, the deflection being millimetres)."""
    from breaker.plants.sim import SimConfig, Simulator
    from breaker.signals import Command

    boom, site = load_boom(name), default_site(name)
    q = np.asarray(site.standby_q, float)
    force = 2.0e4
    # both chambers pre-loaded so that neither reaches tank pressure and the columns act as springs
    cfg = SimConfig(friction=False, leakage=False, ideal_sensors=True, hold_low_pressure=60e5)
    with Simulator(boom, cfg, q0=q) as sim:
        hold = Command(np.zeros(len(boom.actuators)))
        q0 = sim.truth.q.copy()
        track = []
        # the force ramps on over 2 s (slower than the columns' modes): a step would ring the
        # chamber held at the floor pressure back down to it, and its make-up valve would pump up
        for k in range(400):
            sim.set_tool_force(np.array([0.0, 0.0, force * min(1.0, k / 200.0)]))
            sim.write(hold)
            sim.advance()
            track.append(sim.truth.q.copy())
    moved = boom.state(q0).J_task @ (np.mean(track[250:], axis=0) - q0)
    d = stored_compression(boom, q, force)
    assert d[2] > 0.0  # released, the tool goes down: the catch lifts
    assert moved == pytest.approx(d, rel=0.04, abs=0.03 * float(np.max(np.abs(d))))
    assert np.all(stored_compression(boom, q, -5.0) == 0.0)  # no load held, nothing stored


def test_catch_rate_drives_the_slowest_actuator_at_full_opening():
    parts = assemble(BOOM, SITE, SequenceConfig())
    state = BOOM.state(np.asarray(SITE.standby_q, float))
    travel = stored_compression(BOOM, state.q, SITE.feed_force_n)
    rate = catch_rate(state, parts.valves, travel, np.linalg.inv(state.J_task))
    strokes = rate * (state.J_c @ np.linalg.solve(state.J_task, travel))
    pos, neg = parts.valves.max_velocity()
    full = np.where(strokes >= 0.0, np.abs(pos), np.abs(neg))
    assert np.all(np.abs(strokes) <= full * (1 + 1e-9))
    assert np.max(np.abs(strokes) / full) == pytest.approx(1.0)
    assert catch_rate(state, parts.valves, np.zeros(4), np.linalg.inv(state.J_task)) == 0.0


def test_the_catch_feeds_exactly_its_travel_then_nothing():
    travel = np.array([0.02, -0.007, 0.017, 0.0068])
    catch = Catch()
    assert not catch.active and np.all(catch.velocity(0.01, 0.0, 0.3) == 0.0)
    catch.start(travel, 29.0)  # 1/29 s: three full periods and a part
    fed = np.zeros(4)
    for k in range(10):
        fed += 0.01 * catch.velocity(0.01, 0.01 * k, 0.3)
    assert fed == pytest.approx(travel, abs=1e-15) and not catch.active
    catch.start(travel, 1.0)  # one second of feed, cut at max_s
    fed = sum(0.01 * catch.velocity(0.01, 0.01 * k, 0.05) for k in range(20))
    assert fed == pytest.approx(0.05 * travel) and not catch.active
    catch.start(travel, 0.0)
    assert not catch.active


def test_early_break_needs_the_tool_through_what_the_rock_gives():
    # a landing from a bounce: released-looking force, fast, but at the held height
    assert not early_break(0.00004, 0.053, True, 0.0005, 0.05)
    assert early_break(0.003, 0.129, True, 0.0014, 0.05)  # x88_540r 20 ms after a break
    assert not early_break(0.003, 0.129, False, 0.0014, 0.05)  # the force says no
    assert not early_break(0.003, 0.02, True, 0.0014, 0.05)  # slow: the filtered path decides


def test_bounces_on_a_rock_that_never_breaks_are_never_a_break():
    """A feed of 6 kN under x88_540r's 8 kN blows, the gate told to start the hammer anyway: the
    blows throw the tool off the rock (the truth: contact made and lost again and again, 48 times
    in 6 s) and it comes back down fast, the unfiltered estimate falling at over 20 feed forces
    per second as it lands. The rock never breaks: no break, no catch, ``no_break`` at the limit
    (with the speed alone as motion evidence the early path called the fourth landing a break)."""
    site = dataclasses.replace(SITE, feed_force_n=6000.0, hammer_time_limit_s=6.0)
    x, y = site.cell_center(35)
    rock = Rock(x, y, site.rock_top_z_m, radius=0.15, break_time=1e9)
    # the contact threshold above the estimate's noise at this small feed
    cfg = SequenceConfig(hammer_on_percussion_ratio=0.0, hammer_pause_fraction=0.01, hammer_on_fraction=0.3,
                         contact_on_fraction=0.5)
    run = run_target(BOOM, site, 35, seed=35, config=cfg, rock=rock, max_time_s=200.0)
    hammering = run.hammer_on
    touched = run.rock_contact
    lost = np.flatnonzero(hammering[1:] & touched[:-1] & ~touched[1:])
    assert lost.size >= 5, "the case: blows bounce the tool off the rock"
    report = build_report(run)
    assert report["controller_outcome"] == "no_break" and report["false_breaks"] == 0
    assert not any("catch" in text for _, text in run.sequence.events)


@pytest.mark.parametrize("name", ["x88_540r", "ql_twin"])
def test_a_break_is_seen_within_three_periods_and_caught(name):
    """The truth's break instant against the controller's: the early evidence sees it within 30
    ms (the filtered estimate alone took 50-60 ms), the stop feeds the columns' deflection."""
    boom, site = load_boom(name), default_site(name)
    run = run_target(boom, site, 35, seed=35)
    rock = run.final.rocks[0]
    res = run.sequence.result
    assert rock.broken and res is not None and res.broken_at is not None
    assert 0.0 <= res.broken_at - rock.broken_at <= 0.03 + 1e-9
    assert any(text.startswith("catch:") for _, text in run.sequence.events)
