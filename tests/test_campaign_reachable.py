"""The campaign's truth column ``truth.reachable``: whether the sequence's vertical descent through
the cell centre can meet the drawn rock above the approach floor, checked against plain geometry
(distances in the plane, a box's top face), and the summary's completion among reachable runs."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.model import load_boom
from breaker.model.site import default_site
from breaker.plants.sim import ConvexRock, Rock
from breaker.runs.campaign import draw_run, make_tasks, reachable
from breaker.runs.campaign_report import reachable_summary
from breaker.runs.envelope import load_spec

FLOOR = 0.05


@settings(max_examples=60, deadline=None)
@given(
    dx=st.floats(-0.6, 0.6), dy=st.floats(-0.6, 0.6), radius=st.floats(0.05, 0.5), top=st.floats(-0.1, 0.8),
)
def test_a_disc_is_reachable_iff_the_vertical_meets_its_top_above_the_floor(dx, dy, radius, top):
    rock = Rock(1.0 + dx, 2.0 + dy, top, radius=radius)
    expected = dx * dx + dy * dy <= radius * radius and top > FLOOR
    if abs(math.hypot(dx, dy) - radius) > 1e-9 and abs(top - FLOOR) > 1e-9:
        assert reachable(rock, 1.0, 2.0, FLOOR) is expected


def _box(cx: float, cy: float, half: float, top: float) -> ConvexRock:
    corners = [(cx + sx * half, cy + sy * half, z) for sx, sy, z in itertools.product((-1, 1), (-1, 1), (0.0, top))]
    return ConvexRock.from_points(np.array(corners, dtype=float))


def test_a_box_is_reachable_over_its_top_face_only():
    box = _box(0.0, 0.0, 0.2, 0.4)
    assert reachable(box, 0.0, 0.0, FLOOR)
    assert reachable(box, 0.19, -0.19, FLOOR)
    assert not reachable(box, 0.21, 0.0, FLOOR)  # beside it
    assert not reachable(_box(0.0, 0.0, 0.2, 0.04), 0.0, 0.0, FLOOR)  # its top below the floor


def test_every_drawn_run_carries_the_truth_and_agrees_with_the_geometry():
    boom = load_boom("x88_540r")
    site = default_site("x88_540r")
    offcentre = Path(__file__).resolve().parent.parent / "campaigns" / "offcentre.toml"
    tasks = make_tasks(boom.description.xml, site, load_spec(offcentre), [11, 35, 15, 31, 23], 30, 3)
    seen = set()
    for task in tasks:
        drawn = draw_run(task, boom)
        x, y = site.cell_center(drawn.target)
        rock = drawn.rock
        assert isinstance(rock, Rock)
        inside = math.hypot(rock.x - x, rock.y - y) <= rock.radius
        expected = inside and rock.top_z > site.floor_z_m
        assert drawn.values["truth.reachable"] == float(expected)
        seen.add(expected)
    assert seen == {True, False}  # the off-centre envelope draws both kinds


def test_summary_counts_completion_among_reachable_runs():
    rows = [
        {"truth.reachable": 1.0, "completed": True, "outcome": "broken"},
        {"truth.reachable": 1.0, "completed": False, "outcome": "no_hold"},
        {"truth.reachable": 0.0, "completed": False, "outcome": "no_contact"},
        {"truth.reachable": 0.0, "completed": False, "outcome": "no_contact"},
    ]
    s = reachable_summary(rows)
    assert s["reachable_runs"] == 2
    assert s["completed_rate_reachable"] == 0.5
    assert s["unreachable_outcomes"] == {"no_contact": 2}
    assert reachable_summary([{"completed": True}]) == {}
