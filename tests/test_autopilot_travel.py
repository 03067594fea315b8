"""The autopilot's minimum distance in free travel, judged on the simulator's truth: the plant's
own boom (perturbed from the controller's) against the world's true rocks and the grid frame,
at the true joints of every control cycle (Pinocchio/coal distances on the truth geometry, never
the planner's hulls of the seen pile)."""

from __future__ import annotations

import numpy as np
import pytest

from breaker.kinematics.collision import CollisionModel
from breaker.model import Boom, load_boom
from breaker.model.site import default_site
from breaker.plants.sim import ConvexRock
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile
from breaker.runs.autopilot import AutopilotConfig, PileWorld, run_autopilot
from breaker.runs.autopilot_collision import TRAVEL
from breaker.runs.envelope import Drawer, load_spec, run_rng
from breaker.runs.perturb import perturb_urdf

D_MIN = 0.1


@pytest.fixture(scope="module")
def x88():
    return load_boom("x88_540r"), default_site("x88_540r")


@pytest.mark.parametrize("pile_seed", [5, 13, 80])
def test_no_travel_comes_closer_than_the_distance_to_the_true_pile(x88, pile_seed: int) -> None:
    """Random piles (80: the pile whose rocks reach up to the boom at standby), a plant drawn
    from the default envelope: every true configuration of free travel keeps the distance to
    the true rocks of that attempt and the grid frame; the session's reported least distance is
    that truth."""
    boom, site = x88
    plant = Boom.from_xml(perturb_urdf(boom.description.xml, Drawer(load_spec(None), run_rng(0, pile_seed))))
    cfg = AutopilotConfig(max_motions=2, min_distance_m=D_MIN)
    world = PileWorld([p.rock for p in random_pile(site, pile_seed)], site, pile_seed, cfg)
    closest = [np.inf]
    travel_cycles = [0]

    def on_attempt(sim, seq):
        truth = CollisionModel(plant, site, [r.vertices for r in world.rocks], self_collision=False)

        def hook():
            if seq.phase in TRAVEL:
                travel_cycles[0] += 1
                closest[0] = min(closest[0], truth.min_distance(np.array(sim.truth.q))[0])

        return hook

    res = run_autopilot(boom, site, world, DepthSensor(site, seed=pile_seed), seed=pile_seed, config=cfg,
                        plant_boom=plant, on_attempt=on_attempt)
    if res.motions == 0:  # refused to start: then the boom stood inside the distance, and said so
        assert "no travel starts" in res.stop_reason and travel_cycles[0] == 0
        return
    assert travel_cycles[0] > 100
    assert closest[0] >= D_MIN, (closest[0], res.stop_reason)
    assert res.min_distance_m is not None and res.min_distance_m == pytest.approx(closest[0], abs=1e-9)


def test_a_boom_standing_inside_the_distance_never_starts_a_travel(x88) -> None:
    """A tall rock raised to within 0.05 m (truth) of the boom at standby: nothing moves."""
    boom, site = x88
    q = np.array(site.standby_q)
    tip = boom.tool_position(q)
    corners = np.array([[sx, sy, sz] for sx in (-0.25, 0.25) for sy in (-0.25, 0.25) for sz in (0.0, 1.0)])

    def pillar(top: float) -> ConvexRock:
        return ConvexRock.from_points(corners * [1.0, 1.0, top - site.grid_top_z_m] + [tip[0], tip[1], site.grid_top_z_m])

    lo, hi = site.grid_top_z_m + 0.1, float(tip[2])
    for _ in range(30):  # the pillar's top that puts it 0.05 m from the boom (truth, bisection)
        mid = 0.5 * (lo + hi)
        d = CollisionModel(boom, site, [pillar(mid).vertices], self_collision=False).min_distance(q)[0]
        lo, hi = (mid, hi) if d > 0.05 else (lo, mid)
    rock = pillar(lo)
    target = ConvexRock.from_points(corners * [2.4, 2.0, 0.4] + [site.grid_center_m[0] + 0.6, site.grid_center_m[1] - 0.6, 0.0])
    res = run_autopilot(boom, site, [rock, target], DepthSensor(site, seed=1), config=AutopilotConfig(min_distance_m=D_MIN))
    assert res.motions == 0 and "no travel starts" in res.stop_reason
