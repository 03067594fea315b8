"""The oil-column test of ``breaker commission`` against closed forms and known plants.

References: a mass on two trapped oil columns integrated from the chamber equations
``dp_1/dt = -B A_1 v / V_1(x)``, ``dp_2/dt = +B A_2 v / V_2(x)`` (not from the fit's law), whose
ringing must have the hydraulic natural frequency ``omega = sqrt(k_h / m)``,
``k_h = B (A_1^2 / V_1 + A_2^2 / V_2)``; simulators of plants with a known modulus; the thesis
plant's slew hose, whose effective modulus follows from the port capacitances
``C = V / B + V_h / B_h``.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st

import breaker
from breaker.control.sequence.catch import stored_compression
from breaker.errors import ImplausibleValue, ModelError
from breaker.model import Boom
from breaker.plants.sim import SimConfig, Simulator
from breaker.runs.commission import first_side, start_pose, with_modulus
from breaker.runs.commission_report import modulus_urdf
from breaker.runs.commission_steps import CommissionSettings, Driver, Guard
from breaker.runs.commission_stiffness import (
    StiffnessMeasurement,
    StiffnessSettings,
    combine,
    fit_column,
    ringing_frequency,
    stiffness_test,
)


def _ring(bulk: float, mass: float, a1: float, a2: float, v1: float, v2: float, v0: float, seed: int):  # type: ignore[no-untyped-def]
    """A mass on two trapped columns, integrated at 0.1 ms, sampled at 10 ms: t, x (quantised), f."""
    rng = np.random.default_rng(seed)
    h, n = 1e-4, 12000
    x, v = 0.0, v0
    p1, p2 = 8.0e6, 4.0e6
    load = a1 * p1 - a2 * p2  # in equilibrium at the start
    damping = 0.02 * 2.0 * math.sqrt(bulk * (a1 * a1 / v1 + a2 * a2 / v2) * mass)
    ts, xs, fs = [], [], []
    for i in range(n):
        if i % 100 == 0:
            ts.append(i * h)
            xs.append(np.round(x / 1e-5) * 1e-5)
            fs.append(a1 * (p1 + rng.normal(0, 3e4)) - a2 * (p2 + rng.normal(0, 3e4)))
        acc = (a1 * p1 - a2 * p2 - load - damping * v) / mass
        v += acc * h
        x += v * h
        p1 += -bulk * a1 * v / (v1 + a1 * x) * h
        p2 += bulk * a2 * v / (v2 - a2 * x) * h
    return np.array(ts), np.array(xs), np.array(fs)


@settings(max_examples=15, deadline=None, phases=(Phase.explicit, Phase.generate))
@example(bulk=2.0e8, omega=44.53544918873528, bore=0.08, volume=0.006792705246408897, seed=73)  # CI's find
@given(
    bulk=st.floats(2.0e8, 2.0e9), omega=st.floats(15.0, 60.0), bore=st.floats(0.08, 0.2),
    volume=st.floats(1.0e-3, 8.0e-3), seed=st.integers(0, 100),
)
def test_the_column_fit_recovers_the_modulus_and_the_ringing_has_the_hydraulic_frequency(
    bulk: float, omega: float, bore: float, volume: float, seed: int
) -> None:
    a1 = math.pi * bore**2 / 4.0
    a2 = 0.6 * a1
    v1, v2 = volume, 0.8 * volume
    k_h = bulk * (a1 * a1 / v1 + a2 * a2 / v2)
    mass = k_h / omega**2  # the boom's load on this column, so that it rings at omega
    # about 2 mm of ringing, more where the column is soft: the ringing's force must stand 40 x
    # above the transducers' 0.3 bar noise (the fit's error grows as that ratio falls: 3.6-7 % at
    # 12 x, found by hypothesis at a soft 80 mm column; 1.6 % at most at 40 x over 26 seeds)
    noise_force = 3.0e4 * math.hypot(a1, a2)
    amplitude = max(2.0e-3, 40.0 * noise_force / k_h)
    t, x, f = _ring(bulk, mass, a1, a2, v1, v2, amplitude * omega, seed)
    fit = fit_column([(t, x, f)])
    assert fit.stiffness == pytest.approx(k_h, rel=0.03)
    assert fit.r2 > 0.95
    assert ringing_frequency(t, x) == pytest.approx(math.sqrt(fit.stiffness / mass), rel=0.04)


def test_separate_windows_keep_their_own_constants() -> None:
    t = np.linspace(0.0, 1.0, 101)
    c1 = 0.003 * np.sin(20.0 * t)
    c2 = 0.05 + 0.002 * np.cos(17.0 * t)
    k = 4.0e7
    f1 = 1.0e5 - k * c1 + 300.0 * t
    f2 = 2.5e5 - k * c2 - 100.0 * t
    fit = fit_column([(t, c1, f1), (t, c2, f2)])
    assert fit.stiffness == pytest.approx(k, rel=1e-9)
    assert fit.r2 == pytest.approx(1.0)


@functools.cache
def _site():  # type: ignore[no-untyped-def]
    from breaker.cli.run import boom_and_site

    return boom_and_site("x88_540r", None)[1]


def _with_bulk(xml: str, bulk: float) -> str:
    i = xml.index("<breaker:hydraulics")
    m = re.search(r'bulk_modulus="([^"]+)"', xml[i:])
    assert m is not None
    return xml[: i + m.start()] + f'bulk_modulus="{bulk:.6g}"' + xml[i + m.end():]


def _measure(plant: Boom, stiffness: StiffnessSettings | None = None, cfg: SimConfig | None = None):  # type: ignore[no-untyped-def]
    model = breaker.load_boom("x88_540r")
    cs = CommissionSettings()
    grid = _site().grid_top_z_m
    sim = Simulator(plant, cfg or SimConfig(grid_top_z=grid), q0=start_pose(model, cs), seed=3)
    with sim:
        drv = Driver(sim, Guard(model, cs, grid), model)
        q = np.asarray(drv.sample.q, float)
        sides = tuple(first_side(model, q, k, cs) for k in range(len(model.actuators)))
        ov = tuple((a.valve.overlap_extend, a.valve.overlap_retract) for a in plant.hydraulics.actuators)
        return stiffness_test(drv, model, sides, ov, stiffness)


@settings(max_examples=3, deadline=None, derandomize=True, phases=(Phase.explicit, Phase.generate))  # each a simulation
@given(scale=st.floats(0.5, 1.5))
def test_a_plant_with_a_known_modulus_is_recovered_within_4_percent(scale: float) -> None:
    model = breaker.load_boom("x88_540r")
    bulk = model.hydraulics.bulk_modulus * scale
    plant = Boom.from_xml(_with_bulk(model.description.xml, bulk))
    cfg = SimConfig(grid_top_z=_site().grid_top_z_m, encoder_resolution=3.8e-4, pressure_noise=0.6e5)
    result = _measure(plant, cfg=cfg)
    assert result.identified
    assert result.modulus == pytest.approx(bulk, rel=0.04)
    assert sum(m.weight for m in result.actuators if m.used) > 0.5  # most of C_zz measured
    for m in result.actuators:
        if m.used:
            assert m.modulus == pytest.approx(bulk, rel=0.05)
        else:  # a stiff column rings too little for 14-bit encoders: left out, saying why
            assert m.fit is not None and m.fit.r2 < StiffnessSettings().min_r2, m.note


def test_the_thesis_slew_hose_gives_the_modulus_of_its_port_capacitances() -> None:
    """The hose's port capacitances in closed form, measured on the thesis plant without its slew
    gear play (the columns alone: within 1 %); with the play (3 mrad) in series the motor turns
    some of the swing without loading its columns, so the measure reads softer (5-7 % here: 4.8 %
    on the plant before its 35-only refit, 6.6 % after), never stiffer."""
    model = breaker.load_boom("x88_540r")
    xml = (Path(breaker.__file__).resolve().parents[1] / "urdf" / "plants" / "thesis_boom.urdf").read_text()
    play = '<breaker:backlash angle="0.003"/>'
    assert play in xml
    plant = Boom.from_xml(xml.replace(play, ""))
    k = model.actuator_names.index("slew_motor")
    act = plant.hydraulics.actuators[k]
    assert act.hose is not None
    b = plant.hydraulics.bulk_modulus
    d = float(plant.area_1[k])
    ca = act.chambers.dead_volume_a / b + act.hose.volume_a / b + act.hose.compliance_a
    cb = act.chambers.dead_volume_b / b + act.hose.volume_b / b + act.hose.compliance_b
    k_true = d * d * (1.0 / ca + 1.0 / cb)
    mch = model.hydraulics.actuators[k].chambers
    expected = k_true / (d * d * (1.0 / mch.dead_volume_a + 1.0 / mch.dead_volume_b))
    assert _measure(plant).actuators[k].modulus == pytest.approx(expected, rel=0.01)
    with_play = _measure(Boom.from_xml(xml)).actuators[k].modulus
    assert 0.9 * expected < with_play < expected, with_play


def test_a_modulus_out_of_physics_is_refused_with_its_bound() -> None:
    model = breaker.load_boom("x88_540r")
    plant = Boom.from_xml(_with_bulk(model.description.xml, 5.0e7))
    with pytest.raises(ImplausibleValue, match="effective bulk modulus") as err:
        _measure(plant)
    assert err.value.value < err.value.lower == StiffnessSettings().bulk_min_pa


def test_a_pulse_too_small_to_measure_keeps_the_nominal_and_says_why() -> None:
    model = breaker.load_boom("x88_540r")
    result = _measure(model, StiffnessSettings(min_counts=1.0e6))
    assert not result.identified
    assert result.modulus == model.hydraulics.bulk_modulus
    assert all("encoder counts" in m.note for m in result.actuators)


def test_the_boom_modulus_makes_the_model_vertical_compliance_the_measured_one() -> None:
    model = breaker.load_boom("x88_540r")
    q = start_pose(model)
    moduli = [1.6e9, 0.7e9, 0.9e9, 1.2e9]
    weights = [0.1, 0.4, 0.3, 0.2]
    ms = tuple(StiffnessMeasurement(n, None, b, 0.0, float("nan"), w, "") for n, b, w in zip(model.actuator_names, moduli, weights, strict=True))
    result = combine(model, ms, q)
    assert 1.0 / result.modulus == pytest.approx(sum(w / b for b, w in zip(moduli, weights, strict=True)))
    unused = tuple(StiffnessMeasurement(m.actuator, None, float("nan"), float("nan"), float("nan"), m.weight, "x") for m in ms)
    assert combine(model, unused, q).modulus == model.hydraulics.bulk_modulus


def test_the_catch_feeds_the_deflection_of_the_written_modulus() -> None:
    model = breaker.load_boom("x88_540r")
    soft = with_modulus(model, 0.5 * model.hydraulics.bulk_modulus)
    assert soft.hydraulics.bulk_modulus == pytest.approx(0.5 * model.hydraulics.bulk_modulus)
    q = start_pose(model)
    np.testing.assert_allclose(stored_compression(soft, q, 2.0e4), 2.0 * stored_compression(model, q, 2.0e4), rtol=1e-9)


def test_modulus_urdf_changes_only_the_modulus() -> None:
    xml = breaker.load_boom("x88_540r").description.xml
    out = modulus_urdf(xml, 6.5e8)
    assert Boom.from_xml(out).hydraulics.bulk_modulus == pytest.approx(6.5e8)
    assert re.sub(r'bulk_modulus="[^"]*"', "", out) == re.sub(r'bulk_modulus="[^"]*"', "", xml)
    with pytest.raises(ModelError):
        modulus_urdf("<robot/>", 1e9)


def test_a_command_delay_shows_in_the_response_delay() -> None:
    model = breaker.load_boom("x88_540r")
    xml = model.description.xml
    tag = re.search(r"<breaker:hydraulics\b[^>]*/>", xml, flags=re.S)
    assert tag is not None and "command_delay" not in tag.group(0)
    slow = Boom.from_xml(xml[: tag.end() - 2] + ' command_delay="0.05"' + xml[tag.end() - 2:])
    assert slow.hydraulics.command_delay == 0.05
    fast, late = _measure(model), _measure(slow)
    # whole 10 ms periods, and the valve's opening against a noise threshold: two periods
    assert late.response_delay_s - fast.response_delay_s == pytest.approx(0.05, abs=0.021)


def test_settings_are_validated() -> None:
    from breaker.errors import InvalidParameter

    for kw in ({"pulse_open": 0.0}, {"min_r2": 1.0}, {"bulk_min_pa": 3e9}, {"ring_s": -1.0}):
        with pytest.raises(InvalidParameter):
            StiffnessSettings(**kw)  # type: ignore[arg-type]
