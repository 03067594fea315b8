"""The hydraulic parameters read from the URDF extension (breaker.model.hydraulics)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

import breaker
from breaker.errors import ModelError, UnknownName
from breaker.model.description import read_description
from breaker.model.hydraulics import FrictionParams, Hydraulics, ValveParams, read_hydraulics

ROOT = Path(__file__).resolve().parent.parent


def _text(name: str) -> str:
    return (ROOT / "urdf" / f"{name}.urdf").read_text(encoding="utf-8")


def test_reference_boom_values_follow_the_parameter_sheet() -> None:
    hyd = read_hydraulics(breaker.load_boom("x88_540r").description)
    # ../shared/reference-boom.md: 210 bar supply, relief 230 bar, tank 2 bar, 120 l/min, 1.0 GPa
    assert hyd.supply_pressure == pytest.approx(210e5)
    assert hyd.relief_pressure == pytest.approx(230e5)
    assert hyd.tank_pressure == pytest.approx(2e5)
    assert hyd.pump_flow == pytest.approx(120e-3 / 60.0, rel=1e-3)
    assert hyd.bulk_modulus == pytest.approx(1.0e9)
    for act in hyd.actuators:
        # 100 l/min per section at 35 bar per metering edge, overlap about 20 %, 40 rad/s, 0.8
        assert act.valve.nominal_flow == pytest.approx(100e-3 / 60.0, rel=1e-3)
        assert act.valve.nominal_pressure_drop == pytest.approx(35e5)
        assert 0.15 <= act.valve.overlap_extend <= 0.25
        assert 0.15 <= act.valve.overlap_retract <= 0.25
        assert act.valve.bandwidth == pytest.approx(40.0)
        assert act.valve.damping == pytest.approx(0.8)
        assert act.chambers.leakage == pytest.approx(1e-13)
    for name in ("lift_cylinder", "tilt_cylinder", "breaker_cylinder"):
        act = hyd.actuator(name)
        assert 1.0e-3 <= act.chambers.dead_volume_a <= 1.5e-3
        assert 2e3 <= act.friction.coulomb <= 5e3
        assert act.friction.static == pytest.approx(1.5 * act.friction.coulomb)
        assert act.friction.stribeck_velocity == pytest.approx(0.01)
        assert act.friction.viscous == pytest.approx(10e3)


def test_both_booms_read_in_actuator_order(boom: breaker.Boom) -> None:
    hyd = Hydraulics.from_description(boom.description)
    assert tuple(a.name for a in hyd.actuators) == boom.actuator_names
    assert hyd.tank_pressure < hyd.supply_pressure <= hyd.relief_pressure


def test_unknown_actuator_lists_the_valid_names(reference_boom: breaker.Boom) -> None:
    hyd = read_hydraulics(reference_boom.description)
    with pytest.raises(UnknownName, match="lift_cylinder"):
        hyd.actuator("stick_cylinder")


def test_valve_opening_is_zero_inside_the_overlap_and_full_at_the_end() -> None:
    valve = ValveParams(1e-3, 35e5, 0.2, 0.3, 40.0, 0.8)
    assert valve.opening(0.19) == 0.0
    assert valve.opening(-0.29) == 0.0
    assert valve.opening(1.0) == pytest.approx(1.0)
    assert valve.opening(-1.0) == pytest.approx(-1.0)
    assert valve.opening(0.6) == pytest.approx(0.5)
    assert valve.flow_coefficient == pytest.approx(1e-3 / math.sqrt(35e5))


def test_friction_is_odd_smooth_and_tends_to_coulomb_plus_viscous() -> None:
    fr = FrictionParams(3000.0, 4500.0, 0.01, 1e4, 1e-3)
    assert fr.force(0.0) == 0.0
    assert fr.force(-0.05) == pytest.approx(-fr.force(0.05))
    assert fr.force(0.5) == pytest.approx(3000.0 + 1e4 * 0.5, rel=1e-6)
    # near the Stribeck velocity the force exceeds the sliding level (breakaway)
    assert fr.force(0.004) > 3000.0 + 1e4 * 0.004


def _edit(name: str, old: str, new: str) -> str:
    text = _text(name)
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "element", "words"),
    [
        ('bulk_modulus="1.0e9"', 'bulk_modulus="-1.0e9"', "breaker:hydraulics", "bulk_modulus"),
        ('pump_flow="2.0e-3" ', "", "breaker:hydraulics", "pump_flow"),
        ('tank_pressure="2.0e5"', 'tank_pressure="2.2e7"', "breaker:hydraulics", "tank_pressure"),
        ('min_feed_force="20000"', 'min_feed_force="abc"', "breaker:hammer", "number"),
        ('overlap_extend="0.20"', 'overlap_extend="1.2"', "lift_cylinder", "overlap_extend"),
        ('<breaker:chambers dead_volume="1.2e-3"', '<breaker:chambers dead_volume="-1.2e-3"', "lift_cylinder", "dead_volume_a"),
        ('coulomb="5000" static="7500"', 'coulomb="5000" static="2000"', "lift_cylinder", "static"),
        ('viscous="10000"', 'viscous="-1"', "lift_cylinder", "viscous"),
    ],
)
def test_bad_values_name_the_element_and_the_value(old: str, new: str, element: str, words: str) -> None:
    desc = read_description(_edit("x88_540r", old, new), is_xml=True)
    with pytest.raises(ModelError) as info:
        read_hydraulics(desc)
    message = str(info.value)
    assert element in message
    assert words in message


def test_missing_elements_are_named() -> None:
    text = re.sub(r"\s*<breaker:hydraulics[^>]*/>", "", _text("mc_compact"))
    with pytest.raises(ModelError, match="breaker:hydraulics"):
        read_hydraulics(read_description(text, is_xml=True))
    text = re.sub(r"\s*<breaker:friction[^>]*/>", "", _text("mc_compact"), count=1)
    with pytest.raises(ModelError, match=r"actuator 'slew_motor' breaker:friction.*missing"):
        read_hydraulics(read_description(text, is_xml=True))
    text = re.sub(r"\s*<breaker:hammer[^>]*/>", "", _text("mc_compact"))
    with pytest.raises(ModelError, match="breaker:hammer"):
        read_hydraulics(read_description(text, is_xml=True))


def test_boom_reads_its_hydraulics_once(reference_boom: breaker.Boom) -> None:
    hyd = reference_boom.hydraulics
    assert hyd is reference_boom.hydraulics
    assert hyd == read_hydraulics(reference_boom.description)
