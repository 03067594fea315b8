"""Convex rocks: geometry against closed forms, the contact law against mechanics references.

The contact law (:class:`~breaker.plants.sim.contact.SurfaceContact`) is driven here by a point
mass integrated in the test, so its results can be held against closed forms: the penalty force
along a known normal, the friction cone, a block on an incline (slides iff tan a > mu, with the
acceleration g (sin a - mu cos a)), the stopping distance v0^2 / (2 mu g) and the work balance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from breaker.errors import InvalidParameter
from breaker.plants.sim import ConvexRock, random_rock
from breaker.plants.sim.contact import SLIP_DISTANCE, SurfaceContact

G = 9.81


def box(a: float = 1.0, b: float = 0.6, c: float = 0.4, **kw: object) -> ConvexRock:
    """An axis-aligned box [0, a] x [0, b] x [0, c]."""
    pts = np.array([[x, y, z] for x in (0, a) for y in (0, b) for z in (0, c)], dtype=float)
    return ConvexRock.from_points(pts, **kw)


def wedge(slope: float, **kw: object) -> ConvexRock:
    """A wedge whose top face ``z = 0.05 + x tan(slope)`` rises along +x, 2 m long, 1 m wide."""
    length, width = 2.0, 1.0
    top = length * math.tan(slope)
    pts = [[0, 0, 0], [0, width, 0], [length, 0, 0], [length, width, 0], [length, 0, top], [length, width, top]]
    pts += [[0, 0, 0.05], [0, width, 0.05], [length, 0, top + 0.05], [length, width, top + 0.05]]
    return ConvexRock.from_points(np.array(pts, dtype=float), **kw)


def box_sdf(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Closed-form signed distance of a point to an axis-aligned box."""
    c, h = (lo + hi) / 2, (hi - lo) / 2
    q = np.abs(p - c) - h
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0))


# ------------------------------------------------------------------ geometry
def test_box_faces_normals_and_signed_distance_match_the_closed_form() -> None:
    rock = box()
    assert len(rock.faces) == 6 and all(len(f) == 4 for f in rock.faces)  # coplanar facets merged
    axes = {tuple(np.round(n).astype(int)) for n in rock.normals}
    assert axes == {(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)}
    lo, hi = np.zeros(3), np.array([1.0, 0.6, 0.4])
    pts = np.random.default_rng(0).uniform(-0.8, 1.8, (300, 3))
    ref = np.array([box_sdf(p, lo, hi) for p in pts])
    assert np.allclose(rock.signed_distance(pts), ref, atol=1e-12)
    assert rock.top_z == 0.4 and rock.base_z == 0.0


def test_ray_cast_matches_the_box_slabs() -> None:
    rock = box()
    o = np.array([[0.5, 0.3, 2.0], [0.5, 0.3, 0.2], [3.0, 0.3, 0.2], [3.0, 0.3, 0.2], [0.5, 3.0, 2.0]])
    d = np.array([[0, 0, -1], [0, 0, -1], [-1, 0, 0], [1, 0, 0], [0, 0, -1]], dtype=float)
    t = rock.ray_cast(o, d)
    assert t[0] == pytest.approx(1.6) and t[1] == 0.0 and t[2] == pytest.approx(2.0)
    assert math.isinf(t[3]) and math.isinf(t[4])
    # a diagonal ray's hit lies on the surface (signed distance 0) and its origin outside
    o2, d2 = np.array([-1.0, -1.0, 1.0]), np.array([1.0, 0.8, -0.5]) / np.linalg.norm([1.0, 0.8, -0.5])
    hit = o2 + rock.ray_cast(o2, d2) * d2
    assert abs(float(rock.signed_distance(hit))) < 1e-9


def test_random_rock_rests_on_its_base_at_its_height_and_repeats_with_the_seed() -> None:
    a = random_rock(np.random.default_rng(3), 1.0, 2.0, 0.1, 0.5, 0.3, plateau=0.3, tilt_rad=0.2, aspect=0.7)
    b = random_rock(np.random.default_rng(3), 1.0, 2.0, 0.1, 0.5, 0.3, plateau=0.3, tilt_rad=0.2, aspect=0.7)
    assert np.array_equal(a.vertices, b.vertices)
    assert a.base_z == pytest.approx(0.1) and a.top_z == pytest.approx(0.5)
    bottom = int(np.argmin(a.normals[:, 2]))
    assert np.allclose(a.normals[bottom], [0, 0, -1])  # it lies on a face, the lowest one
    # every vertex inside every face plane; a vertical ray through the centre finds the top side
    assert np.all(a.normals @ a.vertices.T - a.offsets[:, None] <= 1e-9)
    assert a.covers(a.x, a.y) and not a.covers(a.x + 1.0, a.y)
    slopes = [a.slope(i) for i in range(len(a.faces)) if a.normals[i, 2] > 0]
    assert min(slopes) < math.radians(25) and max(slopes) > math.radians(45)  # a top and flanks
    with pytest.raises(InvalidParameter, match="plateau"):
        random_rock(np.random.default_rng(0), 0, 0, 0, 0.3, 0.3, plateau=1.5)
    with pytest.raises(InvalidParameter, match="points"):
        ConvexRock.from_points(np.zeros((5, 3)))


def test_a_rock_of_a_given_plan_area_covers_that_area_of_vertical_descents() -> None:
    """The footprint rule: the rock a vertical descent meets over the disc's area pi r^2,
    counted by ray casts on a grid (independent of the hull's own area)."""
    assert box(1.0, 0.6).plan_area == pytest.approx(0.6, rel=1e-12)
    r = 0.35
    for seed, aspect in ((1, 0.6), (2, 1.0)):
        rock = random_rock(np.random.default_rng(seed), 0.5, -0.2, 0.0, 0.3, r, aspect=aspect, plan_area=math.pi * r**2)
        h = 0.01
        xs = np.arange(rock.x - 2 * r, rock.x + 2 * r, h) + h / 2
        ys = np.arange(rock.y - 2 * r, rock.y + 2 * r, h) + h / 2
        hits = sum(rock.covers(float(x), float(y)) for x in xs for y in ys)
        assert hits * h * h == pytest.approx(math.pi * r**2, rel=0.03)
    drawn = random_rock(np.random.default_rng(1), 0.5, -0.2, 0.0, 0.3, r, aspect=0.6)
    assert drawn.plan_area < 0.8 * math.pi * r**2  # without the rule the outline is smaller
    with pytest.raises(InvalidParameter, match="plan_area"):
        random_rock(np.random.default_rng(0), 0, 0, 0, 0.3, 0.3, plan_area=-1.0)


# ------------------------------------------------------------------ the contact law
@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_normal_force_is_stiffness_times_depth_along_the_face_normal(radius: float) -> None:
    slope = math.radians(30)
    rock = wedge(slope, stiffness=2.0e7, damping=0.0, friction=0.6)
    n = np.array([-math.sin(slope), 0.0, math.cos(slope)])  # the sloped face's outward normal
    surface_point = np.array([1.0, 0.5, 0.05 + 1.0 * math.tan(slope)])
    for depth in (1e-4, 1e-3, 5e-3):
        contact = SurfaceContact(rock, radius)
        p = surface_point + (radius - depth) * n
        f = contact.evaluate(p, np.zeros(3), 1e-3, 0.0)
        assert f is not None
        assert np.allclose(contact.normal, n, atol=1e-12)
        assert np.allclose(f, 2.0e7 * depth * n, rtol=1e-9, atol=1e-6)  # no friction at first touch
    assert SurfaceContact(rock, radius).evaluate(surface_point + (radius + 1e-4) * n, np.zeros(3), 1e-3, 0.0) is None


def test_friction_sticks_inside_the_cone_and_saturates_on_it() -> None:
    rock = box(stiffness=1.0e7, damping=0.0, friction=0.5, friction_stiffness=1.0e6, friction_damping=0.0)
    contact = SurfaceContact(rock)
    depth = 1e-3
    p0 = np.array([0.5, 0.3, 0.4 - depth])
    contact.evaluate(p0, np.zeros(3), 1e-3, 0.0)  # lays the anchor
    fn = 1.0e7 * depth
    # inside the cone: the stick spring, F_t = -k_t s exactly, and back to zero when returned
    s = 0.5 * 0.5 * fn / 1.0e6
    f = contact.evaluate(p0 + np.array([s, 0.0, 0.0]), np.zeros(3), 1e-3, 0.0)
    assert f is not None and f[0] == pytest.approx(-1.0e6 * s) and not contact.sliding
    f = contact.evaluate(p0, np.zeros(3), 1e-3, 0.0)
    assert f is not None and abs(f[0]) < 1e-9
    # beyond it: the force stays on the cone, and the anchor follows
    rng = np.random.default_rng(1)
    p = p0.copy()
    for _ in range(500):
        p[:2] += rng.normal(0.0, 2e-3, 2)
        p[:2] = np.clip(p[:2], 0.05, 0.55)
        f = contact.evaluate(p, rng.normal(0.0, 0.1, 3) * [1, 1, 0], 1e-3, 0.0)
        assert f is not None
        ft = math.hypot(f[0], f[1])
        assert ft <= 0.5 * f[2] * (1 + 1e-12)
    p2 = p + np.array([0.05, 0.0, 0.0])
    f = contact.evaluate(p2, np.zeros(3), 1e-3, 0.0)
    assert f is not None and contact.sliding and math.hypot(f[0], f[1]) == pytest.approx(0.5 * fn)


def _slide_on(rock: ConvexRock, p: np.ndarray, v: np.ndarray, mass: float, seconds: float, dt: float = 1e-4):
    """Integrate a point mass under gravity on the rock (symplectic Euler); the contact's work."""
    contact = SurfaceContact(rock)
    work = 0.0
    for k in range(round(seconds / dt)):
        f = contact.evaluate(p, v, dt, k * dt)
        f = np.zeros(3) if f is None else np.asarray(f)
        v_new = v + dt * (f / mass - [0.0, 0.0, G])
        work += float(f @ (0.5 * (v + v_new))) * dt
        v = v_new
        p = p + dt * v
    return p, v, work, contact


@pytest.mark.parametrize("slope_deg", [20.0, 35.0])
def test_a_block_on_a_slope_slides_iff_tan_a_exceeds_mu(slope_deg: float) -> None:
    mu, mass = 0.5, 100.0
    a = math.radians(slope_deg)
    # the stick spring critically damped: 2 sqrt(k_t m)
    rock = wedge(a, stiffness=1.0e7, damping=2.0e4, friction=mu, friction_stiffness=1.0e6, friction_damping=2.0e4)
    n = np.array([-math.sin(a), 0.0, math.cos(a)])
    down = np.array([-math.cos(a), 0.0, -math.sin(a)])  # down the slope
    start = np.array([1.5, 0.5, 0.05 + 1.5 * math.tan(a)]) - (mass * G * math.cos(a) / 1.0e7) * n
    seconds = 0.6
    p, _, _, contact = _slide_on(rock, start.copy(), np.zeros(3), mass, seconds)
    travel = float((p - start) @ down)
    if math.tan(a) > mu:
        expected = 0.5 * G * (math.sin(a) - mu * math.cos(a)) * seconds**2
        assert travel == pytest.approx(expected, rel=0.05)
        assert contact.slips == 1 and contact.slide_distance > SLIP_DISTANCE
    else:
        # stuck: it only loads the stick spring, m g sin a / k_t, and does not creep
        assert travel == pytest.approx(mass * G * math.sin(a) / 1.0e6, rel=0.05)
        assert contact.slips == 0 and not contact.sliding


def test_sliding_stops_after_v0_squared_over_2_mu_g_and_the_work_balances() -> None:
    mu, mass, v0 = 0.4, 50.0, 1.5
    rock = box(a=4.0, b=1.0, c=0.4, stiffness=1.0e7, damping=0.0, friction=mu, friction_stiffness=1.0e6,
               friction_damping=0.0)
    start = np.array([0.2, 0.5, 0.4 - mass * G / 1.0e7])
    p, v, work, contact = _slide_on(rock, start.copy(), np.array([v0, 0.0, 0.0]), mass, 0.8)
    assert np.linalg.norm(v) < 0.02
    assert p[0] - start[0] == pytest.approx(v0**2 / (2 * mu * G), rel=0.02)
    # the contact's work is the change of kinetic and potential energy ...
    d_energy = 0.5 * mass * float(v @ v) - 0.5 * mass * v0**2 + mass * G * float(p[2] - start[2])
    assert work == pytest.approx(d_energy, rel=0.01)
    # ... and, sliding, it is the friction's mu F_n times the distance slid
    assert -work == pytest.approx(mu * mass * G * contact.slide_distance, rel=0.02)


def test_without_damping_and_friction_a_drop_bounces_back_to_its_height() -> None:
    rock = box(stiffness=1.0e7, damping=0.0, friction=0.0)
    start = np.array([0.5, 0.3, 0.45])
    p, v, _, _ = _slide_on(rock, start.copy(), np.zeros(3), 20.0, 0.19, dt=1e-5)  # one bounce
    energy = 0.5 * 20.0 * float(v @ v) + 20.0 * G * float(p[2])
    assert energy == pytest.approx(20.0 * G * 0.45, rel=1e-3)


# ------------------------------------------------------------------ in the simulator
def test_the_boom_resting_on_a_sloped_face_carries_the_normal_and_friction_forces(reference_boom) -> None:
    from test_sim_rocks import damped, idle, run, threshold

    from breaker.plants.sim import SimConfig, Simulator

    boom = reference_boom
    x, y, z = boom.tool_position(boom.neutral())
    a = math.radians(12)
    # a wedge rising along +x whose sloped face passes 2 mm below the tool tip
    pts = np.array([[x - 1, y - 0.5, 0.0], [x - 1, y + 0.5, 0.0], [x + 1, y - 0.5, 0.0], [x + 1, y + 0.5, 0.0]])
    zf = lambda xx: z - 0.002 + (xx - x) * math.tan(a)  # noqa: E731
    pts = np.vstack([pts, [[x - 1, y - 0.5, zf(x - 1)], [x - 1, y + 0.5, zf(x - 1)], [x + 1, y - 0.5, zf(x + 1)],
                           [x + 1, y + 0.5, zf(x + 1)]]])
    rock = ConvexRock.from_points(pts, stiffness=3.0e7, damping=1.0e5, friction=0.6, break_time=1e9)
    n = np.array([-math.sin(a), 0.0, math.cos(a)])
    push = np.array([0.0, 0.0, -1.5 * threshold(boom)])
    sim = Simulator(boom, SimConfig(ideal_sensors=True), rocks=[rock], hydraulics=damped(boom))
    sim.set_tool_force(push)
    run(sim, 4.0, idle(boom, hammer=False))
    truth = sim.truth
    assert truth.contact == "rock 0" and truth.rocks[0].contact_normal == pytest.approx(tuple(n))
    f = truth.tool_force
    depth = -rock.plane_distance(truth.tool_position)[0]
    assert float(f @ n) == pytest.approx(3.0e7 * depth, rel=1e-3)  # stiffness x depth along the normal
    ft = f - float(f @ n) * n
    # inside the cone: stuck, the friction holding most of the normal force's sideways part
    assert 0.5 * math.sin(a) * float(f @ n) < np.linalg.norm(ft) <= 0.6 * float(f @ n)
    assert not truth.rocks[0].sliding and truth.slips == 0
    # the pressures carry gravity minus everything acting at the tool: J_c^T f + J^T F = G
    q = truth.q
    f_c = truth.p1 * boom.area_1 - truth.p2 * boom.area_2
    f_ref = boom.actuator_forces(q, boom.gravity(q) - boom.tool_jacobian(q).T @ (push + f))
    assert np.allclose(f_c, f_ref, rtol=1e-3, atol=20.0)
