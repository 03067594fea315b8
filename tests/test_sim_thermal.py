"""The oil's heat balance, the pump line and the hammer inlet against closed forms, and the
signals they give on the bus."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from can_support import channel, no_open_buses  # noqa: F401

import breaker
from breaker.errors import InvalidParameter, ModelError
from breaker.plants.can import CanConfig, CanPlant, VirtualBoomNode
from breaker.plants.sim import SimConfig, Simulator
from breaker.plants.sim.thermal import OilThermal, ThermalParams, line_pressure, read_thermal
from breaker.signals import Command

BOOM = breaker.load_boom("x88_540r")


def _small_tank(sim: Simulator, t0: float = 300.0) -> ThermalParams:
    """A few litres of oil: a time constant of seconds, so a short run shows the response."""
    prm = dataclasses.replace(sim.thermal.params, oil_volume=2e-3, initial_temperature=t0)
    sim.thermal = OilThermal(BOOM, sim.hydraulics, prm)
    sim._sample = sim._take_sample()  # the initial sample with the new oil
    return prm


def test_standstill_follows_the_first_order_closed_form() -> None:
    """Valves shut, boom still: all pump flow goes over the relief, the losses are the shaft
    power p_s Q_p / eta, and T(t) = T_inf + (T0 - T_inf) exp(-t / tau)."""
    sim = Simulator(BOOM, SimConfig(ideal_sensors=True), seed=0)
    prm = _small_tank(sim)
    hyd = sim.hydraulics
    power = hyd.supply_pressure * hyd.pump_flow / prm.pump_efficiency
    g = prm.tank_conductance + prm.cooler_conductance
    tau = prm.oil_volume * prm.oil_density * prm.oil_specific_heat / g
    t_inf = prm.ambient_temperature + power / g
    assert 1.0 < tau < 30.0
    for k in range(1, 301):
        sim.write(Command.neutral(4))
        sim.advance()
        if k % 50 == 0:
            t = sim.time
            expected = t_inf + (prm.initial_temperature - t_inf) * math.exp(-t / tau)
            # the boom settles a little (piston work ~ W against ~50 kW of losses)
            assert sim.read().extra["oil_temperature_k"] == pytest.approx(expected, abs=2e-3 * abs(expected - 300.0) + 1e-3)


def test_work_done_on_the_load_leaves_the_oil() -> None:
    """Raising the boom (work out of the oil) heats it less than holding it; lowering more."""
    rises = {}
    for name, lift in (("hold", 0.0), ("raise", 0.6), ("lower", -0.6)):
        sim = Simulator(BOOM, SimConfig(ideal_sensors=True), seed=0)
        _small_tank(sim)
        for _ in range(60):
            sim.write(Command(np.array([0.0, lift, 0.0, 0.0]), enable=True))
            sim.advance()
        rises[name] = sim.read().extra["oil_temperature_k"] - 300.0
    assert rises["raise"] < rises["hold"] < rises["lower"]


def test_pump_line_of_one_saturated_edge_is_the_closed_form() -> None:
    """One turbulent edge o sqrt(p_line - p) taking the whole pump flow: p_line = p + (Q_p / o)^2."""
    ps, qp, o, p = 21e6, 2e-3, 4e-6, 5e6
    demand = o * math.sqrt(ps - p)
    assert demand > qp
    assert line_pressure(ps, qp, demand, demand * (ps - p)) == pytest.approx(p + (qp / o) ** 2, rel=1e-12)
    assert line_pressure(ps, qp, 0.5 * qp, 0.5 * qp * (ps - p)) == ps


def test_supply_drops_when_the_valves_ask_for_more_than_the_pump() -> None:
    sim = Simulator(BOOM, SimConfig(ideal_sensors=True), seed=0)
    sim.write(Command.neutral(4))
    sim.advance()
    assert sim.read().extra["supply_pressure_pa"] == sim.hydraulics.supply_pressure
    low = []
    for _ in range(20):
        sim.write(Command(np.array([1.0, -1.0, 1.0, -1.0]), enable=True))
        sim.advance()
        low.append(sim.read().extra["supply_pressure_pa"])
    assert max(low[5:]) < 0.5 * sim.hydraulics.supply_pressure


def test_hammer_inlet_runs_at_its_operating_pressure_and_pulses() -> None:
    sim = Simulator(BOOM, SimConfig(ideal_sensors=True), seed=0)
    prm = sim.thermal.params
    on = []
    for k in range(100):
        sim.write(Command(np.zeros(4), hammer_on=k >= 50, enable=True))
        sim.advance()
        x = sim.read().extra["hammer_pressure_pa"]
        if k < 50:
            assert x == sim.hydraulics.tank_pressure
        else:
            on.append(x)
    on_ = np.array(on)
    assert np.all(np.abs(on_ / prm.hammer_pressure - 1.0) <= prm.hammer_ripple + 1e-12)
    assert on_.std() > 0.3 * prm.hammer_ripple * prm.hammer_pressure / math.sqrt(2)


def test_signals_on_the_bus_follow_the_physics() -> None:
    """Over CAN: the oil warms at P / C, the hammer inlet rises with the hammer, the pump line
    drops under full valve demand; none is a constant."""
    sim = Simulator(BOOM, seed=2)
    prm = _small_tank(sim)
    cfg = CanConfig(channel=channel(), realtime=False)
    seen: list[dict[str, float]] = []
    with VirtualBoomNode(sim, config=cfg), CanPlant(BOOM, cfg) as plant:
        for k in range(120):
            spool = np.array([1.0, -1.0, 1.0, -1.0]) if 80 <= k < 120 else np.zeros(4)
            plant.write(Command(spool, hammer_on=40 <= k < 80, enable=True))
            plant.advance()
            seen.append(dict(plant.read().extra))
        assert plant.fault is None
    temp = np.array([s["oil_temperature_k"] for s in seen])
    hammer = np.array([s["hammer_pressure_pa"] for s in seen])
    supply = np.array([s["supply_pressure_pa"] for s in seen])
    assert np.all(np.isfinite(temp)) and np.all(np.diff(temp) >= -0.1 - 1e-9)  # one 0.1 K count
    power = sim.hydraulics.supply_pressure * sim.hydraulics.pump_flow / prm.pump_efficiency
    t_inf = prm.ambient_temperature + power / prm.conductance
    for k in (5, 15, 25, 35):  # the frame every 10th SYNC: the value of cycle k - k % 10 - 1
        t = (k - k % 10) * 0.01
        expected = t_inf + (300.0 - t_inf) * math.exp(-t / prm.time_constant)
        assert temp[k] == pytest.approx(expected, abs=0.1)
    assert np.median(hammer[:30]) < 1e6 < 0.5 * prm.hammer_pressure < np.median(hammer[55:80])
    assert np.median(supply[:30]) == pytest.approx(sim.hydraulics.supply_pressure, abs=0.5e5)
    assert np.median(supply[100:]) < 0.5 * sim.hydraulics.supply_pressure


def test_thermal_parameters_are_validated() -> None:
    with pytest.raises(InvalidParameter, match="pump_efficiency"):
        ThermalParams(0.1, 10.0, 100.0, 15e6, 1e-3, pump_efficiency=1.5)
    with pytest.raises(InvalidParameter, match="oil_volume"):
        ThermalParams(-0.1, 10.0, 100.0, 15e6, 1e-3)
    desc = dataclasses.replace(BOOM.description, extension={**BOOM.description.extension,
                                                             "thermal": ({"oil_volum": "0.1"},)})
    with pytest.raises(ModelError, match="oil_volum"):
        read_thermal(desc, BOOM.hydraulics)
    desc = dataclasses.replace(BOOM.description, extension={**BOOM.description.extension,
                                                             "thermal": ({"oil_volume": "lots"},)})
    with pytest.raises(ModelError, match="lots"):
        read_thermal(desc, BOOM.hydraulics)
    prm = read_thermal(BOOM.description, BOOM.hydraulics)  # the documented defaults
    assert prm.oil_volume == pytest.approx(90.0 * BOOM.hydraulics.pump_flow)
    assert prm.cooler_conductance == pytest.approx(BOOM.hydraulics.supply_pressure * BOOM.hydraulics.pump_flow / 40.0)
