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
