"""The simulated sensors' faster sample (fewer numpy calls, in-place quantisation) is the documented
measurement: joint angles rounded to whole encoder counts, pressures plus each sensor's fixed
offset plus fresh white noise, the hydraulic unit's transducers noised from their own stream."""

from __future__ import annotations

import numpy as np
import pytest

from breaker.plants.sim import SimConfig
from breaker.plants.sim.sensors import Sensors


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
