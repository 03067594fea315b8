"""Collision distances (kinematics/collision.py) and the minimum distance in the QP IK and in the
autopilot's travel, checked with an independent distance computation (coal called directly on
shapes read from the URDF text here) and closed forms."""

from __future__ import annotations

import importlib
import math
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from breaker.errors import InvalidParameter
from breaker.kinematics import QpIK
from breaker.kinematics.collision import CollisionLimit, CollisionModel
from breaker.model import load_boom
from breaker.model.site import default_site
from breaker.plants.sim import ConvexRock
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.runs.autopilot import AutopilotConfig, run_autopilot
from breaker.runs.autopilot_collision import TRAVEL

coal: Any = importlib.import_module("coal")


@pytest.fixture(scope="module")
def x88():
    return load_boom("x88_540r"), default_site("x88_540r")


def _box_points(x: float, y: float, lx: float, ly: float, h: float) -> np.ndarray:
    c = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (0.0, 1.0)])
    return c * [lx, ly, h] + [x, y, 0.0]


class _Independent:
    """The boom's collision shapes read from the URDF text and placed by forward kinematics; the
    distance to obstacles by coal directly (not through Pinocchio's geometry model)."""

    def __init__(self, boom, obstacles: list[np.ndarray], grid: tuple[np.ndarray, np.ndarray] | None):
        self.model, self.data = boom.model, boom.model.createData()
        self.shapes = []
        for link in ET.fromstring(boom.description.xml).iter("link"):
            for col in link.findall("collision"):
                o, g = col.find("origin"), col.find("geometry")[0]
                xyz = np.array([float(v) for v in o.get("xyz").split()])
                rpy = np.array([float(v) for v in o.get("rpy").split()])
                shape = (coal.Box(*[float(v) for v in g.get("size").split()]) if g.tag == "box"
                         else coal.Cylinder(float(g.get("radius")), float(g.get("length"))))
                self.shapes.append((self.model.getFrameId(link.get("name")), shape, pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)))
        self.obstacles = []
        for pts in obstacles:
            vec = coal.StdVec_Vec3s()
            for p in pts:
                vec.append(np.asarray(p, float))
            self.obstacles.append((coal.Convex.convexHull(vec, False, None), coal.Transform3s()))
        if grid is not None:
            size, centre = grid
            self.obstacles.append((coal.Box(*size), coal.Transform3s(np.eye(3), centre)))

    def min_distance(self, q: np.ndarray) -> float:
        pin.framesForwardKinematics(self.model, self.data, q)
        best = math.inf
        for fid, shape, offset in self.shapes:
            m = self.data.oMf[fid] * offset
            for obstacle, placement in self.obstacles:
                res = coal.DistanceResult()
                coal.distance(shape, coal.Transform3s(m.rotation, m.translation), obstacle, placement, coal.DistanceRequest(), res)
                best = min(best, res.min_distance)
        return best


def test_every_shipped_boom_has_collision_geometry() -> None:
    for name in ("x88_540r", "mc_compact", "pc_pedestal", "ql_twin"):
        cm = CollisionModel(load_boom(name), default_site(name))
        assert {"boom_0", "arm_0", "hammer_0"} <= set(cm.boom_shapes)


def test_chisel_to_grid_is_the_tool_height_when_vertical(x88) -> None:
    """Closed form: the chisel's end is the tool tip, so above the grid with the hammer vertical its
    distance to the grid frame's top is the tip's height."""
    boom, site = x88
    cm = CollisionModel(boom, site, self_collision=False)
    q = np.array(site.standby_q)
    d, _ = cm.distances(q)
    k = cm.pairs.index(("hammer_1", "grid_frame"))
    tip = boom.tool_position(q)
    assert d[k] == pytest.approx(tip[2] - site.grid_top_z_m, abs=1e-6)


def test_distance_rates_match_finite_differences(x88) -> None:
    boom, site = x88
    cm = CollisionModel(boom, site, [_box_points(2.25, 0.0, 0.5, 0.5, 1.0)])
    q = np.array(site.standby_q) + np.array([0.3, 0.1, -0.1, 0.05])  # no face parallel to another
    _, J = cm.distances(q, jacobians=True)
    for i in range(boom.nq):
        dq = np.zeros(boom.nq)
        dq[i] = 1e-3
        fd = (cm.distances(q + dq)[0] - cm.distances(q - dq)[0]) / 2e-3
        np.testing.assert_allclose(J[:, i], fd, atol=2e-3)


def test_distances_agree_with_coal_called_directly(x88) -> None:
    boom, site = x88
    rock = _box_points(2.6, 0.3, 0.5, 0.4, 0.6)
    cm = CollisionModel(boom, site, [rock], self_collision=False)
    ind = _Independent(boom, [rock], None)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.array(site.standby_q) + rng.normal(0, 0.1, boom.nq)
        d, _ = cm.distances(q)
        rock_pairs = [k for k, (_, b) in enumerate(cm.pairs) if b == "rock_0"]
        assert float(d[rock_pairs].min()) == pytest.approx(ind.min_distance(q), abs=1e-6)


def test_limit_validates(x88) -> None:
    boom, site = x88
    cm = CollisionModel(boom, site)
    with pytest.raises(InvalidParameter):
        CollisionLimit(cm, -0.1)
    with pytest.raises(InvalidParameter):
        CollisionLimit(cm, 0.2, damper=(0.1, 0.3))


@pytest.mark.parametrize("damper", [None, (0.4, 0.3)])
def test_qp_ik_travel_never_comes_closer_than_the_distance(x88, damper) -> None:
    """The tool driven straight through a pillar: with the limit every step keeps the distance
    (coal directly); without it the same travel goes closer (the test can fail)."""
    boom, site = x88
    pillar = _box_points(2.3, 0.0, 0.2, 0.2, 1.05)
    d_min = 0.1
    ind = _Independent(boom, [pillar], None)

    def travel(limit: CollisionLimit | None) -> float:
        ik = QpIK.vertical(boom, floor_z=0.05, q_posture=np.array(site.standby_q), extra_limits=[] if limit is None else [limit])
        q = np.array(site.standby_q)
        start = boom.tool_position(q)
        goal = np.array([3.2, 0.0, 0.9])
        closest = math.inf
        for k in range(600):
            s = min(1.0, k / 400)
            q = ik.step(q, 0.01, start + s * (goal - start)).q_next
            closest = min(closest, ind.min_distance(q))
        return closest

    cm = CollisionModel(boom, site, [pillar], self_collision=False)
    guarded = travel(CollisionLimit(cm, d_min, active=True, damper=damper))
    free = travel(None)
    assert guarded >= d_min - 1e-6
    assert free < d_min


def test_autopilot_travel_keeps_the_distance_to_the_true_pile(x88) -> None:
    """A pillar (it passes the grid: not a target) between standby and the rock: every true
    configuration of free travel stays the configured distance from the true pile and the grid
    frame (coal directly on the simulator's true rocks)."""
    boom, site = x88
    target = ConvexRock.from_points(_box_points(3.25, 0.0, 0.6, 0.6, 0.35), break_time=1.0)
    pillar = ConvexRock.from_points(_box_points(2.3, 0.0, 0.2, 0.2, 0.9))
    qs: list[np.ndarray] = []

    def on_attempt(sim, seq):
        def hook():
            if seq.phase in TRAVEL:
                qs.append(np.array(sim.truth.q))
        return hook

    d_min = 0.1
    cfg = AutopilotConfig(max_motions=1, fragments=(1, 1), min_distance_m=d_min)
    res = run_autopilot(boom, site, [target, pillar], DepthSensor(site, seed=0), config=cfg, on_attempt=on_attempt)
    assert res.motions == 1 and res.broken == 1
    grid = (np.array([site.rows * site.cell_pitch_m, site.columns * site.cell_pitch_m, 0.2]),
            np.array([*site.grid_center_m, site.grid_top_z_m - 0.1]))
    ind = _Independent(boom, [target.vertices, pillar.vertices], grid)
    assert len(qs) > 100
    assert min(ind.min_distance(q) for q in qs[::3]) >= d_min
    assert res.min_distance_m is not None and res.min_distance_m >= d_min


def test_broad_phase_bounds_never_exceed_the_distance_and_near_pairs_are_exact(x88) -> None:
    """The broad phase's value of a culled pair is a lower bound of its exact distance (and at
    least the cutoff); a pair below the cutoff gets the exact distance and rates."""
    boom, site = x88
    rocks = [_box_points(2.25 + 0.6 * k, 0.4 * (k - 1), 0.5, 0.4, 0.3 + 0.2 * k) for k in range(3)]
    cm = CollisionModel(boom, site, rocks)
    rng = np.random.default_rng(3)
    culled = 0
    for _ in range(12):
        q = np.array(site.standby_q) + rng.normal(0, 0.25, boom.nq)
        exact, _ = cm.distances(q)
        for cutoff in (0.2, 0.6):
            d, Jc = cm.distances(q, jacobians=True, cutoff=cutoff)
            left = np.ones(len(d), bool)
            left[cm.last_evaluated] = False  # answered by the broad phase
            culled += int(left.sum())
            assert np.all(d[left] <= exact[left] + 1e-5) and np.all(d[left] >= cutoff)  # a lower bound
            assert not Jc[left].any()
            np.testing.assert_allclose(d[~left], exact[~left], atol=1e-5)  # (coal's GJK tolerance, warm starts)
            assert not np.any(left & (exact < cutoff))  # every pair closer than the cutoff is evaluated
    assert culled > 0  # the broad phase answered some pairs


def test_an_inactive_collision_limit_leaves_the_qp_step_unchanged(x88) -> None:
    """With the collision limit off, the QP IK (then on its compiled kernels) steps exactly as the
    IK without it and evaluates no distance; switched on, it does."""
    boom, site = x88
    cm = CollisionModel(boom, site, [_box_points(2.3, 0.0, 0.6, 0.6, 1.2)])
    limit = CollisionLimit(cm, 0.1, active=False, damper=(0.4, 0.5))
    plain = QpIK.vertical(boom, q_posture=np.array(site.standby_q))
    guarded = QpIK.vertical(boom, q_posture=np.array(site.standby_q), extra_limits=[limit])
    q = np.array(site.standby_q)
    target = boom.tool_position(q) + np.array([0.3, 0.0, -0.6])
    a, b = plain.step(q, 0.01, target), guarded.step(q, 0.01, target)
    np.testing.assert_allclose(b.q_next, a.q_next, atol=1e-12)
    assert cm.evaluated == 0  # no distance was needed
    limit.active = True
    guarded.step(q, 0.01, target)
    assert cm.evaluated > 0
