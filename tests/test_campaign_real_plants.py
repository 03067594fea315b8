"""The campaign's envelope draws real-boom plants (urdf/plants/) as bases, for their controller only."""

from __future__ import annotations

import dataclasses

import pytest

from breaker.errors import InvalidParameter
from breaker.model import Boom, default_site, load_boom
from breaker.model.hydraulics import read_hydraulics
from breaker.runs.campaign import draw_run, make_tasks
from breaker.runs.envelope import load_spec, parse_spec


def draws(boom_name: str, real_plants: tuple[str, ...], runs: int = 12) -> list[dict[str, float]]:
    boom = load_boom(boom_name)
    env = dataclasses.replace(load_spec(None), real_plants=real_plants)
    tasks = make_tasks(boom.description.xml, default_site(boom_name), env, [23], runs, 7)
    out = []
    for t in tasks:
        d = draw_run(t, boom)
        plant = Boom.from_xml(d.plant_xml)
        hoses = any(a.hose is not None for a in read_hydraulics(plant.description).actuators)
        out.append({**d.values, "hoses": float(hoses), "thesis": float(plant.name == "thesis_boom")})
    return out


def test_default_envelope_judges_the_reference_controller_on_the_thesis_plant_too() -> None:
    assert "thesis_boom" in load_spec(None).real_plants
    rows = draws("x88_540r", ("thesis_boom",))
    bases = [r["plant.base"] for r in rows]
    assert 0.0 in bases and 1.0 in bases
    for r in rows:  # the thesis base carries its physics (hoses) into the perturbed plant
        assert r["hoses"] == r["thesis"] == r["plant.base"]


def test_a_plant_of_another_boom_is_never_drawn() -> None:
    assert all(r["plant.base"] == 0.0 and not r["thesis"] for r in draws("mc_compact", ("thesis_boom",), runs=6))


def test_the_base_draw_leaves_every_other_draw_unchanged() -> None:
    with_plants, without = draws("x88_540r", ("thesis_boom",), runs=6), draws("x88_540r", (), runs=6)
    for a, b in zip(with_plants, without, strict=True):
        a = {k: v for k, v in a.items() if k not in ("plant.base", "hoses", "thesis")}
        b = {k: v for k, v in b.items() if k not in ("hoses", "thesis")}
        assert a == b


def test_real_plants_must_be_names() -> None:
    with pytest.raises(InvalidParameter, match="real_plants"):
        parse_spec({"plant": {"real_plants": [3]}})


def test_the_real_plant_physics_is_perturbed_around_the_thesis_plant_only() -> None:
    """Every real-plant attribute scaled by its drawn factor (within its range); a nominal URDF unchanged."""
    import xml.etree.ElementTree as ET

    import numpy as np

    from breaker.runs.envelope import Drawer
    from breaker.runs.perturb import _REAL_PHYSICS, perturb_real_physics
    from breaker.runs.thesis_experiment import load_plant

    env = load_spec(None)
    nominal = load_boom("x88_540r").description.xml
    d0 = Drawer(env, np.random.default_rng(3))
    assert perturb_real_physics(nominal, d0) == nominal and d0.values == {}
    xml = load_plant("thesis_boom").description.xml
    d = Drawer(env, np.random.default_rng(3))
    out = perturb_real_physics(xml, d)
    ns = "{https://github.com/breaker-boom/breaker/urdf/1}"
    before, after = ET.fromstring(xml), ET.fromstring(out)
    keys = {k.split(".")[1] for k in d.values}
    assert {"side_flow_gain_scale", "notch_scale", "hose_modulus_scale", "backlash_scale", "command_delay_scale",
            "counterbalance_crack_scale", "counterbalance_pilot_ratio_scale", "counterbalance_time_constant_scale"} <= keys
    for column, factor in d.values.items():
        key, attr, name = column.split(".")[1:]
        lo, hi = env.range(f"plant.{key}")  # type: ignore[misc]
        assert lo <= factor <= hi
        if name == "hydraulics":
            old = before.find(f"{ns}hydraulics").attrib["command_delay"]  # type: ignore[union-attr]
            new = after.find(f"{ns}hydraulics").attrib["command_delay"]  # type: ignore[union-attr]
        else:
            tag = next(t for t, a, k, _ in _REAL_PHYSICS if a == attr and k == f"plant.{key}")
            old = before.find(f"{ns}actuator[@name='{name}']/{ns}{tag}").attrib[attr]  # type: ignore[union-attr]
            new = after.find(f"{ns}actuator[@name='{name}']/{ns}{tag}").attrib[attr]  # type: ignore[union-attr]
        assert float(new) == pytest.approx(float(old) * factor), column
    read_hydraulics(Boom.from_xml(out).description)  # still a valid plant
