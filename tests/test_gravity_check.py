"""The gravity check at standby against a closed form: a hammer heavier than its URDF by a mass
``dm`` is, to the pressure-based estimate, an extra downward force ``dm g`` at the tool (the
force part of a point weight's wrench does not depend on where the weight sits)."""

from __future__ import annotations

import pinocchio as pin
import pytest

from breaker.control.sequence import BreakingSequence, SequenceConfig
from breaker.model import Boom, load_boom
from breaker.model.site import default_site
from breaker.plants import run_loop
from breaker.plants.sim import SimConfig, Simulator
from breaker.runs.campaign import run_rng
from breaker.runs.envelope import Drawer, parse_spec
from breaker.runs.perturb import perturb_urdf

BOOM = load_boom("x88_540r")
SITE = default_site("x88_540r")
G = 9.81


def _standby_events(plant: Boom, warn: float = 0.3) -> tuple[BreakingSequence, list[str]]:
    seq = BreakingSequence(BOOM, SITE, config=SequenceConfig(gravity_warn_fraction=warn))
    cfg = SimConfig(pressure_noise=0.0, pressure_offset=0.0)
    with Simulator(plant, cfg, rocks=[], seed=0, q0=SITE.standby_q, control_period=seq.config.dt) as sim:
        run_loop(sim, seq, round(2.0 / seq.config.dt))
    return seq, [text for _, text in seq.events if "gravity check" in text]


def test_a_heavier_hammer_is_logged_at_standby_and_the_error_matches_its_weight():
    env = parse_spec({"plant": {"hammer_mass_scale": [1.3, 1.3]}})
    plant = Boom.from_xml(perturb_urdf(BOOM.description.xml, Drawer(env, run_rng(0, 0))))
    dm = pin.computeTotalMass(plant.model) - pin.computeTotalMass(BOOM.model)
    assert dm > 0.0
    # a bound at half the extra weight: logged once; at twice it: not
    seq, said = _standby_events(plant, warn=0.5 * dm * G / SITE.feed_force_n)
    assert seq.phase.value == "standby"
    error_z = float(seq.parts.gravity.offset[2])
    assert error_z == pytest.approx(-dm * G, rel=0.15)  # friction holds a little of it
    assert len(said) == 1
    assert _standby_events(plant, warn=2.0 * dm * G / SITE.feed_force_n)[1] == []


def test_the_nominal_plant_passes_the_gravity_check():
    seq, said = _standby_events(Boom(BOOM.description))
    assert said == []
    assert abs(float(seq.parts.gravity.offset[2])) < 0.05 * SITE.feed_force_n
