"""The default envelope's rocks are physical on every shipped site: on the grid over the chosen
cell, too big to pass the grid, as tall as their size implies, met by the vertical through the cell
centre. Checked with plain geometry on the drawn rock, over seeds and run indices (hypothesis)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from breaker.model import load_boom
from breaker.model.site import Site
from breaker.plants.sim import ConvexRock, Rock
from breaker.runs.campaign import draw_run, make_tasks
from breaker.runs.envelope import load_spec

SITES = sorted((Path(__file__).resolve().parent.parent / "sites").glob("*.toml"))
_CACHE: dict[str, tuple[object, Site, list[int]]] = {}


def _setup(path: Path) -> tuple[object, Site, list[int]]:
    if path.name not in _CACHE:
        site = Site.from_toml(path)
        boom = load_boom(site.boom)
        _CACHE[path.name] = (boom, site, list(site.cell_numbers()))
    return _CACHE[path.name]


def _opening(site: Site) -> float:
    return site.cell_pitch_m - (site.grid_bar_width_m or 0.0)


def _outline_centroid(xy: np.ndarray) -> np.ndarray:
    """Centroid of the outline seen from above (shoelace over the 2-D hull)."""
    poly = xy[ConvexHull(xy).vertices]
    x, y = poly[:, 0], poly[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2.0
    return np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6.0 * area)


def _check(rock: Rock | ConvexRock, site: Site, cell: tuple[float, float]) -> None:
    opening = _opening(site)
    grid = site.grid_top_z_m
    if isinstance(rock, ConvexRock):
        assert abs(rock.base_z - grid) < 1e-9  # rests on the grid top
        centre = _outline_centroid(rock.vertices[:, :2])
        assert rock.plan_area > math.pi * (opening / 2.0) ** 2  # more than a disc that passes the opening
    else:
        centre = np.array([rock.x, rock.y])
        assert 2.0 * rock.radius > opening  # too big to pass the grid
        height = rock.top_z - grid
        assert height >= 0.5 * 2.0 * rock.radius - 1e-12  # at least half as tall as wide
    d = centre - np.array(cell)
    c, s = math.cos(site.grid_yaw_rad), math.sin(site.grid_yaw_rad)
    along, across = c * d[0] + s * d[1], -s * d[0] + c * d[1]
    assert max(abs(along), abs(across)) < site.cell_pitch_m / 2.0  # centre inside the cell
    if isinstance(rock, Rock):
        assert math.hypot(*d) < opening / 2.0  # a disc's centre even over the opening
    # the vertical through the cell centre meets it above the approach floor (plain geometry)
    top = rock.top_z + 1.0
    hit = float(rock.ray_cast(np.array([cell[0], cell[1], top]), np.array([0.0, 0.0, -1.0]))) if isinstance(
        rock, ConvexRock) else (1.0 if math.hypot(rock.x - cell[0], rock.y - cell[1]) < rock.radius else math.inf)
    assert math.isfinite(hit)
    assert rock.top_z > site.floor_z_m
    assert rock.top_z < site.travel_z_m - 0.5 * site.clearance_m + 1e-9  # the tool passes over it


@pytest.mark.parametrize("path", SITES, ids=[p.stem for p in SITES])
@pytest.mark.parametrize("shape", ["flat", "convex", "mixed"])
@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), index=st.integers(0, 10_000))
def test_default_envelope_draws_physical_rocks_on_every_site(path, shape, seed, index):
    boom, site, cells = _setup(path)
    env = dataclasses.replace(load_spec(None), rock_shape=shape, real_plants=())
    task = make_tasks(boom.description.xml, site, env, cells, 1, seed, indices=[index])[0]  # type: ignore[attr-defined]
    drawn = draw_run(task, boom)  # type: ignore[arg-type]
    cell = site.cell_center(drawn.target)
    _check(drawn.rock, site, cell)
    assert drawn.values["truth.reachable"] == 1.0


def test_offcentre_envelope_keeps_the_old_absolute_draw():
    """The old file draws tops +-0.3 m and offsets up to 0.25 m on every boom: on mc_compact some
    of its rocks are below the approach floor or beside the vertical (their outcome: no_contact)."""
    spec = Path(__file__).resolve().parent.parent / "campaigns" / "offcentre.toml"
    env = load_spec(spec)
    assert env.range("rock.top_offset_m") == (-0.3, 0.3) and env.range("rock.center_offset_m") == (0.0, 0.25)
    boom, site, cells = _setup(Path(spec).parent.parent / "sites" / "mc_compact.toml")
    tasks = make_tasks(boom.description.xml, site, env, cells, 30, 0)  # type: ignore[attr-defined]
    reach = [draw_run(t, boom).values["truth.reachable"] for t in tasks]  # type: ignore[arg-type]
    assert 0.0 in reach and 1.0 in reach


def test_a_spec_cannot_give_one_draw_in_two_units(tmp_path):
    from breaker.errors import InvalidParameter

    p = tmp_path / "s.toml"
    p.write_text("[rock]\ntop_offset_m = [-0.1, 0.1]\ntop_height_scale = [0.8, 1.2]\n")
    with pytest.raises(InvalidParameter, match="top_height_scale"):
        load_spec(p)
