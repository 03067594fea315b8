"""Rocks, grid and hammer in the simulator: contact stiffness, breaking rules, counters."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import breaker
from breaker.errors import InvalidParameter
from breaker.model import RotaryMotor
from breaker.model.hydraulics import FrictionParams, Hydraulics, read_hydraulics
from breaker.plants.sim import Rock, SimConfig, Simulator
from breaker.signals import Command


def damped(boom: breaker.Boom) -> Hydraulics:
    """Hydraulics without Coulomb friction and leakage but with strong viscous damping."""
    hyd = read_hydraulics(boom.description)
    acts = []
    for spec, act in zip(boom.actuators, hyd.actuators, strict=True):
        visc = 30.0 if isinstance(spec, RotaryMotor) else 3.0e6
        fr = FrictionParams(0.0, 0.0, act.friction.stribeck_velocity, visc, act.friction.smoothing_velocity)
        acts.append(dataclasses.replace(act, friction=fr, chambers=dataclasses.replace(act.chambers, leakage=0.0)))
    return dataclasses.replace(hyd, actuators=tuple(acts))


def rock_under_tool(boom: breaker.Boom, **kw: object) -> Rock:
    """A rock whose top lies 2 mm below the tool tip at the neutral posture."""
    x, y, z = boom.tool_position(boom.neutral())
    return Rock(float(x), float(y), float(z) - 0.002, **kw)  # type: ignore[arg-type]


def threshold(boom: breaker.Boom) -> float:
    return read_hydraulics(boom.description).hammer.min_feed_force


def run(sim: Simulator, seconds: float, command: Command | None = None) -> None:
    if command is not None:
        sim.write(command)
    for _ in range(round(seconds / sim.control_period)):
        sim.advance()


def idle(boom: breaker.Boom, hammer: bool) -> Command:
    return Command(np.zeros(len(boom.actuators)), hammer_on=hammer, enable=True)


@pytest.mark.parametrize("stiffness", [1.0e7, 6.0e7])
def test_contact_force_follows_the_rock_stiffness(boom: breaker.Boom, stiffness: float) -> None:
    rock = rock_under_tool(boom, stiffness=stiffness, damping=1.0e5)
    push = np.array([0.0, 0.0, -1.5 * threshold(boom)])
    sim = Simulator(boom, SimConfig(ideal_sensors=True), rocks=[rock], hydraulics=damped(boom))
    sim.set_tool_force(push)
    run(sim, 4.0, idle(boom, hammer=False))
    truth = sim.truth
    assert truth.contact == "rock 0"
    depth = rock.top_z - boom.tool_position(truth.q)[2]
    assert depth > 0.0
    assert truth.tool_force[2] == pytest.approx(stiffness * depth, rel=1e-3)
    assert truth.rocks[0].contact_force == pytest.approx(truth.tool_force[2])
    # the pressures carry gravity minus everything acting at the tool: J_c^T f + J^T F = G
    q = truth.q
    f_c = truth.p1 * boom.area_1 - truth.p2 * boom.area_2
    f_ref = boom.actuator_forces(q, boom.gravity(q) - boom.tool_jacobian(q).T @ (push + truth.tool_force))
    assert np.allclose(f_c, f_ref, rtol=1e-3, atol=20.0)
    assert not truth.rocks[0].broken
    assert truth.first_contact_time is not None and truth.first_contact_time < 0.5


def test_rock_breaks_only_under_hammering_with_feed_force(boom: breaker.Boom) -> None:
    thr = threshold(boom)
    cases = [
        (False, 2.0 * thr),  # feed force but no hammering
        (True, 0.6 * thr),  # hammering without enough feed force
    ]
    for hammer, feed in cases:
        sim = Simulator(boom, SimConfig(ideal_sensors=True), rocks=[rock_under_tool(boom, break_time=0.5)], hydraulics=damped(boom))
        sim.set_tool_force([0.0, 0.0, -feed])
        run(sim, 3.0, idle(boom, hammer))
        state = sim.truth.rocks[0]
        assert state.in_contact
        assert not state.broken and state.hammered_time == 0.0, (hammer, feed)


def test_rock_breaks_after_its_hammering_time_then_its_contact_vanishes(boom: breaker.Boom) -> None:
    thr = threshold(boom)
    sim = Simulator(boom, SimConfig(ideal_sensors=True), rocks=[rock_under_tool(boom, break_time=1.0)], hydraulics=damped(boom))
    sim.set_tool_force([0.0, 0.0, -2.0 * thr])
    run(sim, 1.0, idle(boom, hammer=False))  # settle on the rock first
    assert sim.truth.rocks[0].contact_force > thr
    t_on = sim.time
    run(sim, 0.9, idle(boom, hammer=True))
    assert not sim.truth.rocks[0].broken
    run(sim, 0.2)
    state = sim.truth.rocks[0]
    assert state.broken
    assert state.broken_at == pytest.approx(t_on + state.break_time, abs=2 * sim.physics_step)
    assert state.hammered_time == pytest.approx(1.0, abs=sim.physics_step)
    # the tool moves into where the rock was and touches nothing: the hammer now fires blank
    run(sim, 0.5, idle(boom, hammer=True))
    truth = sim.truth
    assert not truth.rocks[0].in_contact and truth.contact is None
    assert truth.rocks[0].contact_force == 0.0 and np.all(truth.tool_force == 0.0)
    assert truth.blank_firing_time == pytest.approx(0.5 + (t_on + 1.1 - state.broken_at), abs=0.02)


def test_break_times_are_drawn_from_the_seed() -> None:
    boom = breaker.load_boom("mc_compact")
    rocks = [Rock(2.0, 0.0, 0.3, break_time=(2.0, 8.0)), Rock(2.5, 0.5, 0.25, break_time=(2.0, 8.0))]

    def draws(seed: int) -> list[float]:
        return [r.break_time for r in Simulator(boom, rocks=rocks, seed=seed).truth.rocks]

    assert draws(3) == draws(3)
    assert draws(3) != draws(4)
    assert all(2.0 <= t <= 8.0 for t in draws(3) + draws(4))
    fixed = Simulator(boom, rocks=[Rock(2.0, 0.0, 0.3, break_time=4.5)]).truth.rocks[0]
    assert fixed.break_time == 4.5


def test_blank_firing_counts_hammer_time_in_the_air(boom: breaker.Boom) -> None:
    sim = Simulator(boom, SimConfig(ideal_sensors=True))
    run(sim, 0.5, idle(boom, hammer=False))
    assert sim.truth.blank_firing_time == 0.0
    run(sim, 1.0, idle(boom, hammer=True))
    assert sim.truth.blank_firing_time == pytest.approx(1.0, abs=1e-9)
    assert sim.read().hammer_on
    run(sim, 0.5, Command(np.zeros(len(boom.actuators)), hammer_on=True, enable=False))
    assert sim.truth.blank_firing_time == pytest.approx(1.0, abs=1e-9)
    assert not sim.read().hammer_on


def test_grid_touches_are_counted(boom: breaker.Boom) -> None:
    q = boom.neutral()
    lift = [k for k, a in enumerate(boom.actuators) if a.joint == "lift"]  # twins move together
    k = lift[0]
    i = boom.actuators[k].index
    # which way the lift valve lowers the tool: dz/dc = J_tool[z, i] / J_c[k, i]
    down = -np.sign(boom.tool_jacobian(q)[2, i] / boom.actuator_jacobian(q)[k, i])
    spool = np.zeros(len(boom.actuators))
    sim = Simulator(boom, SimConfig(ideal_sensors=True))
    seen: list[str | None] = []
    for phase in range(2):
        spool[lift] = 0.45 * down
        sim.write(Command(spool.copy(), enable=True))
        for _ in range(1000):
            sim.advance()
            seen.append(sim.truth.contact)
            if sim.truth.contact == "grid":
                break
        assert sim.truth.contact == "grid"
        assert sim.truth.grid_impacts == phase + 1
        if phase == 0:
            first = seen.index("grid")
            assert sim.truth.first_contact_time == pytest.approx((first + 1) * sim.control_period, abs=sim.control_period)
            spool[lift] = -0.45 * down  # lift off, well clear, and come down again
            run(sim, 1.0, Command(spool.copy(), enable=True))
            assert boom.tool_position(sim.truth.q)[2] > 0.02
            assert sim.truth.contact is None


@pytest.mark.parametrize("above", [-0.15, -0.35])
def test_the_tool_comes_to_rest_on_a_grid_top_at_the_sites_height(boom: breaker.Boom, above: float) -> None:
    """A grid top not at Z = 0: the tip stops on it, pressed in by its weight over the stiffness."""
    q = boom.neutral()
    top = float(boom.tool_position(q)[2]) + above  # above Z = 0 for both booms
    assert top > 0.03
    lift = [k for k, a in enumerate(boom.actuators) if a.joint == "lift"]  # twins move together
    k = lift[0]
    i = boom.actuators[k].index
    down = -np.sign(boom.tool_jacobian(q)[2, i] / boom.actuator_jacobian(q)[k, i])
    spool = np.zeros(len(boom.actuators))
    spool[k] = 0.3 * down
    cfg = SimConfig(ideal_sensors=True, grid_top_z=top)
    sim = Simulator(boom, cfg)
    sim.write(Command(spool, enable=True))
    for _ in range(1000):
        sim.advance()
        if sim.truth.contact == "grid":
            break
    assert sim.truth.contact == "grid"
    assert sim.truth.grid_impacts == 1
    run(sim, 2.0, Command(np.zeros(len(boom.actuators)), enable=True))  # valves closed: it settles
    truth = sim.truth
    assert truth.contact == "grid"
    z = float(boom.tool_position(truth.q)[2])
    assert truth.tool_force[2] > 0.0
    # at rest the grid spring carries the contact force: depth = F / k
    assert z == pytest.approx(top - truth.tool_force[2] / cfg.grid_stiffness, abs=2e-4)
    assert np.max(np.abs(truth.v)) < 1e-3


def test_rock_parameters_are_checked() -> None:
    with pytest.raises(InvalidParameter, match="radius"):
        Rock(0.0, 0.0, 0.3, radius=-0.1)
    with pytest.raises(InvalidParameter, match="break_time"):
        Rock(0.0, 0.0, 0.3, break_time=(5.0, 2.0))
    with pytest.raises(InvalidParameter, match="top_z"):
        Rock(0.0, 0.0, float("nan"))
    assert Rock(1.0, 2.0, 0.3, radius=0.5).covers(1.3, 2.3)
    assert not Rock(1.0, 2.0, 0.3, radius=0.5).covers(1.5, 2.3)


def test_a_tool_moving_in_from_the_side_below_the_top_does_not_engage(boom: breaker.Boom) -> None:
    q = boom.neutral()
    k = next(k for k, a in enumerate(boom.actuators) if isinstance(a, RotaryMotor))
    q_side = q.copy()
    q_side[boom.actuators[k].index] += 0.25  # where the slew will carry the tip
    x, y, _ = boom.tool_position(q_side)
    rock = Rock(float(x), float(y), float(boom.tool_position(q)[2]) + 0.2, radius=0.3)
    sim = Simulator(boom, SimConfig(ideal_sensors=True), rocks=[rock])
    spool = np.zeros(len(boom.actuators))
    spool[k] = 0.5
    sim.write(Command(spool, enable=True))
    over = 0
    for _ in range(150):
        sim.advance()
        tip = boom.tool_position(sim.truth.q)
        over += rock.covers(float(tip[0]), float(tip[1]))
        assert sim.truth.contact is None
    assert over > 5  # the tip did pass under the rock's top face


def test_hammer_shakes_the_contact_at_its_blow_frequency(boom: breaker.Boom) -> None:
    hammer = read_hydraulics(boom.description).hammer
    step = SimConfig().physics_step
    sim = Simulator(
        boom, SimConfig(ideal_sensors=True), rocks=[rock_under_tool(boom, break_time=100.0)],
        hydraulics=damped(boom), control_period=step,
    )
    sim.set_tool_force([0.0, 0.0, -2.0 * hammer.min_feed_force])
    run(sim, 1.0, idle(boom, hammer=True))
    force = []
    for _ in range(round(2.0 / step)):
        sim.advance()
        force.append(sim.truth.tool_force[2])
    f = np.array(force) - np.mean(force)
    spectrum = np.abs(np.fft.rfft(f * np.hanning(len(f))))
    freqs = np.fft.rfftfreq(len(f), step)
    assert freqs[np.argmax(spectrum)] == pytest.approx(hammer.blow_frequency, abs=0.6)
    assert np.ptp(f) > 0.5 * hammer.percussive_force
    assert sim.truth.rocks[0].in_contact
