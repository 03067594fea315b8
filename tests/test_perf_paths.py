"""The simulator's faster paths are the plain ones: the sensor sample (fewer numpy calls, in-place
quantisation) is the documented measurement; the compiled step without contact (taken where the
tool is high above every surface) leaves the trajectory bitwise that of the exact contact test."""

from __future__ import annotations

import numpy as np
import pytest

import breaker
from breaker.plants.sim import Rock, SimConfig, Simulator
from breaker.plants.sim.sensors import Sensors
from breaker.signals import Command


@pytest.mark.parametrize("ideal", [False, True])
def test_sample_is_quantised_truth_plus_offset_and_seeded_noise(ideal: bool) -> None:
    cfg = SimConfig(ideal_sensors=ideal, encoder_resolution=1e-3, pressure_noise=2e4, pressure_offset=3e4)
    sensors = Sensors(cfg, np.random.default_rng(11), ["lift", "tilt"], 2.1e7, 3e5)
    twin = np.random.default_rng(11)  # the same draws, in the documented order
    offset = twin.normal(0.0, cfg.pressure_offset, 4)
    aux = np.random.default_rng(twin.bit_generator.seed_seq.spawn(1)[0])  # type: ignore[attr-defined]
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, p, spool = rng.uniform(-2, 2, 2), rng.uniform(1e5, 2e7, 4), rng.uniform(-1, 1, 2)
        hyd = (float(rng.uniform(1e7, 2e7)), float(rng.uniform(0, 1e7)), 320.0)
        s = sensors.sample(1.5, q, p, spool, True, None, hyd)
        if ideal:
            q_ref, p_ref, unit = q, p, (hyd[0], 3e5, hyd[1])
        else:
            counts = np.array([round(x / 1e-3) for x in q.tolist()])  # nearest whole count
            q_ref = counts * 1e-3
            p_ref = p + offset + twin.normal(0.0, cfg.pressure_noise, 4)
            noise = aux.normal(0.0, cfg.pressure_noise, 3)
            unit = (hyd[0] + noise[0], 3e5 + noise[1], hyd[1] + noise[2])
        np.testing.assert_array_equal(s.q, q_ref)
        np.testing.assert_array_equal(np.concatenate([s.p1, s.p2]), p_ref)
        assert (s.extra["supply_pressure_pa"], s.extra["tank_pressure_pa"], s.extra["hammer_pressure_pa"]) == unit
        assert s.extra["oil_temperature_k"] == 320.0
        assert (s.extra["spool_lift"], s.extra["spool_tilt"]) == tuple(spool.tolist())
        assert s.q is not q and not np.shares_memory(s.p1, p)  # the sample owns its arrays


def _trajectory(boom: breaker.Boom, fast: bool, probe: bool) -> np.ndarray:
    """States of a run that swings the tool (from 1 cm above a rock) one way and the other: onto
    the rock and far above its engage height; then the truth's first contact and tool heights."""
    x, y, z = boom.tool_position(boom.neutral())
    sim = Simulator(boom, config=SimConfig(fast_path=fast), seed=5, rocks=[Rock(float(x), float(y), float(z) - 0.01)])
    if not probe:
        sim._integrator._probe = None  # every step takes the exact test (SE3.act, then the height)
    m = len(boom.actuators)
    lift = [k for k, n in enumerate(boom.actuator_names) if "lift" in n]  # (ql_twin: two cylinders)
    states, heights = [], []
    for k in range(200):
        u = np.zeros(m)
        u[lift] = 0.5 if k < 40 or k >= 100 else -0.5  # the lift one way, the other, back
        sim.write(Command(u, hammer_on=150 < k < 170, enable=True))
        sim.advance()
        states.append(sim._state.buf.copy())
        heights.append(sim.truth.tool_position[2])
    first = sim.truth.first_contact_time
    return np.concatenate([*states, [-1.0 if first is None else first, min(heights), max(heights)]])


@pytest.mark.parametrize(("name", "fast"), [("x88_540r", True), ("x88_540r", False), ("ql_twin", False)])
def test_compiled_free_step_leaves_the_trajectory_bitwise(name: str, fast: bool) -> None:
    boom = breaker.load_boom(name)
    with_probe = _trajectory(boom, fast, probe=True)
    assert np.array_equal(with_probe, _trajectory(boom, fast, probe=False))
    first, _, high = with_probe[-3:]
    z = boom.tool_position(boom.neutral())[2]
    assert first > 0.0 and high > z + 0.05  # the tool touched the rock and rose past its engage height
