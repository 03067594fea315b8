"""The simulator behind the plant interface: commands, sensors, seeds, errors, both step paths."""

from __future__ import annotations

import numpy as np
import pytest

import breaker
from breaker.errors import InvalidParameter, OutsideJointLimits, PlantError
from breaker.plants import Plant, run_loop
from breaker.plants.sim import Rock, SimConfig, Simulator
from breaker.signals import Command, SensorSample


def test_is_a_plant_with_a_sample_each_control_period(boom: breaker.Boom) -> None:
    with Simulator(boom) as sim:
        assert isinstance(sim, Plant)
        first = sim.read()
        assert isinstance(first, SensorSample)
        assert first.time == 0.0
        n, m = boom.nq, len(boom.actuators)
        assert first.q.shape == (n,) and first.p1.shape == (m,) and first.p2.shape == (m,)
        assert first.fault is None
        for _ in range(3):
            sim.advance()
        assert sim.read().time == pytest.approx(0.03)
        assert "supply_pressure_pa" in sim.read().extra
    assert sim.closed
    sim.close()  # safe twice
    with pytest.raises(PlantError, match="closed"):
        sim.read()


def test_disabled_command_keeps_spools_neutral_and_hammer_off(boom: breaker.Boom) -> None:
    m = len(boom.actuators)
    sim = Simulator(boom, SimConfig(ideal_sensors=True))
    sim.write(Command(np.ones(m), hammer_on=True, enable=False))
    for _ in range(20):
        sim.advance()
    truth = sim.truth
    assert np.all(truth.spool == 0.0) and not truth.hammer_on
    sim.write(Command(np.full(m, 0.5), hammer_on=True, enable=True))
    for _ in range(50):
        sim.advance()
    truth = sim.truth
    assert truth.hammer_on and sim.read().hammer_on
    # second-order spool (about 40 rad/s): settled at the set-point after 0.5 s
    assert np.allclose(truth.spool, 0.5, atol=1e-3)
    assert sim.read().extra[f"spool_{boom.actuator_names[0]}"] == pytest.approx(truth.spool[0])
    sim.safe_stop("test")
    for _ in range(50):
        sim.advance()
    assert np.allclose(sim.truth.spool, 0.0, atol=1e-3) and not sim.truth.hammer_on


def test_ideal_sensors_report_the_truth(boom: breaker.Boom) -> None:
    sim = Simulator(boom, SimConfig(ideal_sensors=True))
    sim.write(Command(np.full(len(boom.actuators), 0.4), enable=True))
    for _ in range(30):
        sim.advance()
    sample, truth = sim.read(), sim.truth
    assert np.array_equal(sample.q, truth.q)
    assert np.array_equal(sample.p1, truth.p1) and np.array_equal(sample.p2, truth.p2)


def test_encoders_quantise_and_pressures_carry_offset_and_noise(boom: breaker.Boom) -> None:
    cfg = SimConfig(pressure_noise=0.5e5, pressure_offset=0.3e5)
    sim = Simulator(boom, cfg, seed=7)
    res = cfg.encoder_resolution
    errors = []
    for _ in range(400):
        sim.advance()
        sample, truth = sim.read(), sim.truth
        counts = sample.q / res
        assert np.allclose(counts, np.round(counts), atol=1e-6)
        assert np.all(np.abs(sample.q - truth.q) <= 0.5 * res + 1e-12)
        errors.append(np.concatenate([sample.p1 - truth.p1, sample.p2 - truth.p2]))
    e = np.array(errors)
    offsets = e.mean(axis=0)
    noise = (e - offsets).std(axis=0)
    assert np.all(np.abs(noise / cfg.pressure_noise - 1.0) < 0.15)
    assert 0.3 < offsets.std() / cfg.pressure_offset < 2.5  # fixed per sensor, of the set size
    assert np.all(np.abs(offsets) < 5 * cfg.pressure_offset)


def test_runs_are_deterministic_for_a_seed(boom: breaker.Boom) -> None:
    def samples(seed: int) -> list[np.ndarray]:
        rocks = [Rock(2.5, 0.0, 0.3, break_time=(1.0, 9.0))]
        sim = Simulator(boom, rocks=rocks, seed=seed)
        sim.write(Command(np.full(len(boom.actuators), -0.5), enable=True))
        out = []
        for _ in range(30):
            sim.advance()
            s = sim.read()
            out.append(np.concatenate([s.q, s.p1, s.p2]))
        return out

    a, b, c = samples(11), samples(11), samples(12)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_runs_a_controller_through_the_loop(boom: breaker.Boom) -> None:
    class Hold:
        def step(self, sample: SensorSample) -> Command:
            return Command(np.zeros(len(sample.p1)), enable=True)

    with Simulator(boom) as sim:
        record = run_loop(sim, Hold(), 25)
    assert len(record.samples) == 25
    assert record.samples[-1].time == pytest.approx(0.24)


def test_bad_settings_are_refused(boom: breaker.Boom) -> None:
    with pytest.raises(InvalidParameter, match="physics_step"):
        SimConfig(physics_step=-1.0)
    with pytest.raises(InvalidParameter, match="pressure_noise"):
        SimConfig(pressure_noise=-1.0)
    with pytest.raises(InvalidParameter, match="whole multiple"):
        Simulator(boom, SimConfig(physics_step=0.003))
    with pytest.raises(InvalidParameter, match="q0"):
        Simulator(boom, q0=[0.0, 1.0])
    with pytest.raises(OutsideJointLimits):
        Simulator(boom, q0=boom.q_upper + 0.1)
    with pytest.raises(InvalidParameter, match="initial_pressures"):
        Simulator(boom, initial_pressures="full")
    sim = Simulator(boom)
    with pytest.raises(InvalidParameter, match="tool force"):
        sim.set_tool_force([1.0, 2.0])
    with pytest.raises(PlantError, match="shape"):
        sim.write(Command(np.zeros(len(boom.actuators) + 1)))


def test_tool_force_can_follow_a_function_of_time(boom: breaker.Boom) -> None:
    sim = Simulator(boom, SimConfig(ideal_sensors=True))
    sim.set_tool_force(lambda t: [0.0, 0.0, -5000.0 if 0.1 <= t < 0.2 else 0.0])
    seen = []
    for _ in range(30):
        sim.advance()
        seen.append(sim.truth.external_force[2])
    # evaluated at the start of each period: on for the ten periods starting in [0.1, 0.2)
    assert sum(1 for f in seen if f == -5000.0) == 10
    assert seen[-1] == 0.0
    with pytest.raises(InvalidParameter, match="tool force"):
        sim.set_tool_force(lambda t: [1.0])
    sim.set_tool_force([0.0, 0.0, -1.0])
    sim.advance()
    assert sim.truth.external_force[2] == -1.0
