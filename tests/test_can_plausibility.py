"""Plausibility beyond the range check, with faults injected on the virtual bus: a transducer
offset inside the plausible range found at standby, a frozen value behind a live frame; and no
false alarm on plants that differ from the model."""

from __future__ import annotations

import logging
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from can_support import channel, no_open_buses  # noqa: F401

import breaker
from breaker.errors import InvalidParameter
from breaker.plants.can import CanConfig, CanDatabase, CanPlant, VirtualBoomNode
from breaker.plants.can.plausibility import Plausibility
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command

BOOM = breaker.load_boom("x88_540r")
DB = CanDatabase.for_boom(BOOM)
LIFT_A = "ChamberPressures1.PressureALift"
TILT_A = "ChamberPressures2.PressureATilt"


def _cfg(**kw: float) -> CanConfig:
    return CanConfig(channel=channel(), realtime=False, **kw)  # type: ignore[arg-type]


def _hold(plant: CanPlant, cycles: int) -> None:
    for _ in range(cycles):
        plant.write(Command.neutral(len(BOOM.actuators)))
        plant.advance()


def _move(plant: CanPlant, cycles: int, hammer: bool = False) -> None:
    for k in range(cycles):
        spool = 0.4 * np.sin(0.05 * k + np.arange(len(BOOM.actuators)))
        plant.write(Command(spool, hammer_on=hammer, enable=True))
        plant.advance()


def _assert_safe(node: VirtualBoomNode, plant: CanPlant) -> None:
    """The valves neutral and the hammer off at the node, whatever the controller asks."""
    plant.write(Command(np.full(len(BOOM.actuators), 0.5), hammer_on=True, enable=True))
    plant.advance()
    assert not node.applied.enable and not node.applied.hammer_on
    assert np.all(node.applied.spool == 0.0)


@pytest.mark.parametrize(("signal", "offset", "limit", "said"), [
    (LIFT_A, 40e5, 5e5, "actuator 'lift_cylinder' implausible at standby"),
    (LIFT_A, -30e5, 5e5, "actuator 'lift_cylinder' implausible at standby"),
    # a chamber at tank reading about -3.5 bar: inside the plausible range, and too little
    # force for the gravity check; a tighter accepted offset finds it against the tank
    (TILT_A, -5.5e5, 2e5, "below the tank pressure"),
])
def test_offset_at_start_refuses_to_enable(
    signal: str, offset: float, limit: float, said: str, caplog: pytest.LogCaptureFixture
) -> None:
    msg, sig = signal.split(".")
    lo, hi = DB.message(msg).get_signal_by_name(sig).minimum, DB.message(msg).get_signal_by_name(sig).maximum
    cfg = _cfg(offset_limit_pa=limit)
    sim = Simulator(BOOM, seed=4)
    with caplog.at_level(logging.INFO), VirtualBoomNode(sim, config=cfg) as node:
        node.offsets[signal] = offset
        with CanPlant(BOOM, cfg) as plant:
            reading = plant.read().p1[list(BOOM.actuator_names).index(
                "lift_cylinder" if signal == LIFT_A else "tilt_cylinder")]
            assert lo <= reading <= hi  # the range check cannot see it
            assert plant.fault is not None and said in plant.fault
            _assert_safe(node, plant)
    assert "standby pressure check" in caplog.text and "CAN plant safe stop" in caplog.text


def test_offset_appearing_at_standby_mid_run() -> None:
    cfg = _cfg()
    with VirtualBoomNode(Simulator(BOOM, seed=5), config=cfg) as node, CanPlant(BOOM, cfg) as plant:
        _move(plant, 80)
        _hold(plant, 40)
        assert plant.fault is None
        node.offsets[LIFT_A] = 45e5
        _hold(plant, cfg.standby_min_samples + 2)  # a window of readings with the offset
        assert plant.fault is not None and "implausible at standby" in plant.fault
        _assert_safe(node, plant)


def test_offset_while_moving_is_left_to_the_next_standby() -> None:
    """Moving, the pressures carry inertia and friction: no verdict then, one once it stands."""
    cfg = _cfg()
    with VirtualBoomNode(Simulator(BOOM, seed=5), config=cfg) as node, CanPlant(BOOM, cfg) as plant:
        _move(plant, 1)
        node.offsets[LIFT_A] = 45e5
        _move(plant, 60)
        assert plant.fault is None
        held = 0
        while plant.fault is None and held < 150:  # the boom rings out after the stop
            _hold(plant, 1)
            held += 1
        assert plant.fault is not None and "implausible at standby" in plant.fault
        assert held > cfg.standby_settle_cycles + cfg.standby_min_samples - 1


@pytest.mark.parametrize("signal", [LIFT_A, "ChamberPressures2.PressureBBreaker"])
def test_frozen_value_with_a_live_counter(signal: str) -> None:
    cfg = _cfg()
    with VirtualBoomNode(Simulator(BOOM, seed=6), config=cfg) as node, CanPlant(BOOM, cfg) as plant:
        _move(plant, 60, hammer=True)
        assert plant.fault is None
        node.stuck.add(signal)
        for k in range(cfg.frozen_window + 2):  # noqa: B007 (k read after the loop)
            _move(plant, 1, hammer=True)
            if plant.fault is not None:
                break
        assert plant.fault is not None and "frozen" in plant.fault and signal in plant.fault, plant.fault
        assert k >= cfg.frozen_window // 2  # not before most of the window holds stuck readings
        _assert_safe(node, plant)


def _heavier(tmp_path: Path, scale: float) -> breaker.Boom:
    """The x88 with every link's mass and inertia times ``scale`` (a plant unlike its model)."""
    src = Path(BOOM.description.path)  # type: ignore[arg-type]
    for f in src.parent.glob("breaker_*"):
        shutil.copy(f, tmp_path / f.name)
    text = src.read_text()
    text = re.sub(r'<mass value="([0-9.eE+-]+)"', lambda m: f'<mass value="{float(m.group(1)) * scale:.6g}"', text)
    text = re.sub(r'(i[xyz]{2})="([0-9.eE+-]+)"', lambda m: f'{m.group(1)}="{float(m.group(2)) * scale:.6g}"', text)
    out = tmp_path / "heavier.urdf"
    out.write_text(text)
    return breaker.load_boom(str(out))


@pytest.mark.parametrize(("scale", "noise"), [(1.2, 0.1e5), (0.8, 0.6e5)])
def test_no_false_alarm_on_a_plant_unlike_its_model(tmp_path: Path, scale: float, noise: float) -> None:
    """Masses 20 % off, transducer noise a third to twice the nominal one, offsets of +-4 bar
    (near the campaign's +-5 bar: at -5 bar a chamber emptied to 0 bar absolute while moving
    reads below the DBC's plausible -5 bar, which the range check refuses): start, standby,
    motion with the hammer, standby again."""
    plant_boom = _heavier(tmp_path, scale)
    cfg = _cfg()
    sim = Simulator(plant_boom, SimConfig(pressure_noise=noise, pressure_offset=0.0), seed=7)
    with VirtualBoomNode(sim, database=CanDatabase.for_boom(plant_boom), config=cfg) as node:
        for i, (msg, sig) in enumerate(DB.p1_signals + DB.p2_signals):
            node.offsets[f"{msg}.{sig}"] = 4e5 if i % 2 else -4e5
        with CanPlant(BOOM, cfg) as plant:
            _hold(plant, 40)
            _move(plant, 150, hammer=True)
            _hold(plant, 80)
            assert plant.fault is None
            assert plant.watchdog.plausibility.checked > 60
            offsets = plant.watchdog.plausibility.standby_offsets
            assert set(offsets) == set(BOOM.actuator_names)


def test_plausibility_on_its_own_numbers() -> None:
    """Fed directly: the gravity-holding pressures pass, an offset of the bound plus margin
    fails, a constant reading is frozen after exactly one window and a noisy one never."""
    cfg = CanConfig(gravity_uncertainty=0.0, offset_limit_pa=2e5)
    pl = Plausibility(DB, cfg)
    q = BOOM.neutral()
    f = BOOM.actuator_forces(q, BOOM.gravity(q))
    a1, a2 = np.array(BOOM.area_1), np.array(BOOM.area_2)
    tank = 2e5
    p1 = np.where(f >= 0, (f + a2 * tank) / a1, tank)
    p2 = np.where(f >= 0, tank, (a1 * tank - f) / a2)
    counts = np.full(BOOM.nq, 1e-4)
    assert pl.standby(q, p1, p2, counts, at_boot=True) is None
    static = np.array([a.friction.static for a in BOOM.hydraulics.actuators])
    k = 1  # the lift: the bound is static friction + the accepted offset + 5 noise deviations
    bound = (static[k] + a1[k] * 2e5 + 5 * 0.3e5 * np.hypot(a1[k], a2[k])) / a1[k]
    for extra, bad in ((-0.2e5, False), (0.2e5, True)):
        p = p1.copy()
        p[k] += bound + extra
        pl.end_standby()
        assert ("lift_cylinder" in str(pl.standby(q, p, p2, counts, at_boot=True))) is bad
    # after boot a window of still samples is needed; its noise term shrinks with sqrt(n)
    pl.end_standby()
    p = p1.copy()
    p[k] += bound - 0.2e5
    reasons = [pl.standby(q, p, p2, counts) for _ in range(cfg.standby_min_samples)]
    assert all(r is None for r in reasons[:-1]) and "lift_cylinder" in str(reasons[-1])
    rng = np.random.default_rng(0)
    n = cfg.frozen_window
    p = np.concatenate([p1, p2])
    fresh = np.ones(p.size, dtype=bool)
    for _ in range(20 * n):
        assert pl.frozen(p + rng.normal(0.0, 0.1e5, p.size), fresh) is None  # a third of the nominal noise
    pl2 = Plausibility(DB, cfg)
    reasons = [pl2.frozen(p, fresh) for _ in range(n)]
    assert all(r is None for r in reasons[:-1]) and "frozen" in str(reasons[-1])


def test_bad_plausibility_settings() -> None:
    for kw in ({"frozen_window": 2}, {"frozen_noise_fraction": 1.0}, {"gravity_uncertainty": -0.1},
               {"offset_limit_pa": -1.0}, {"standby_settle_cycles": -1}, {"pressure_noise_pa": 0.0}):
        with pytest.raises(InvalidParameter):
            CanConfig(**kw)  # type: ignore[arg-type]
