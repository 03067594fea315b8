"""QP differential IK: terms against finite differences, convergence to the closed form, limits
never violated (property tests over random starts and targets), recovery, backends."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import TaskError, UnknownName, UnreachableTarget
from breaker.kinematics import (
    VERTICAL_TOLERANCE,
    AxisTask,
    ClosedFormIK,
    Configuration,
    FloorLimit,
    JointLimit,
    PositionTask,
    PostureTask,
    QpIK,
    StrokeLimit,
    StrokeRateLimit,
    VelocityLimit,
    available_backends,
    default_backend_name,
    make_backend,
)
from breaker.kinematics.limits.floor_limit import tool_reach
from breaker.kinematics.stroke_map import StrokeMap
from breaker.model import Boom, boom_names, default_site

BOOMS = list(boom_names())
THESIS_CELLS = [11, 35, 15, 31, 23]
_BOOMS: dict[str, Boom] = {}


def boom(name: str) -> Boom:
    if name not in _BOOMS:
        _BOOMS[name] = breaker.load_boom(name)
    return _BOOMS[name]


def axis_angle(b: Boom, q: np.ndarray) -> float:
    """Angle of the tool axis from straight down (rad), from the model (not the IK)."""
    return math.acos(min(1.0, -float(b.tool_axis(q)[2])))


def assert_inside(b: Boom, q: np.ndarray, floor_z: float | None = None) -> None:
    """Joint limits exactly; strokes (independent eye-frame path) and floor to rounding."""
    assert np.all(q >= b.q_lower) and np.all(q <= b.q_upper), q
    c = b.strokes(q)
    assert np.all(c >= b.c_lower - 1e-12) and np.all(c <= b.c_upper + 1e-12), c
    if floor_z is not None:
        assert b.tool_position(q)[2] >= floor_z - 1e-12


# ---------------------------------------------------------------------------------- terms
@pytest.mark.parametrize("name", BOOMS)
def test_stroke_map_matches_model_and_finite_differences(name: str) -> None:
    b = boom(name)
    smap = StrokeMap(b)
    rng = np.random.default_rng(2)
    for q in rng.uniform(b.q_lower, b.q_upper, (20, b.nq)):
        c, jc = smap.strokes_and_jacobian(q)
        assert c == pytest.approx(b.strokes(q), abs=1e-12)
        assert smap.strokes(q) == pytest.approx(c, abs=1e-15)
        assert jc == pytest.approx(b.actuator_jacobian(q), abs=1e-10)
        eps = 1e-6
        fd = np.column_stack(
            [(b.strokes(q + eps * e) - b.strokes(q - eps * e)) / (2 * eps) for e in np.eye(b.nq)]
        )
        assert jc == pytest.approx(fd, abs=1e-6)


@pytest.mark.parametrize("name", BOOMS)
def test_configuration_jacobians_finite_differences(name: str) -> None:
    b = boom(name)
    rng = np.random.default_rng(3)
    eps = 1e-6
    for q in rng.uniform(b.q_lower, b.q_upper, (10, b.nq)):
        cfg = Configuration(b, q)
        assert cfg.tool_position == pytest.approx(b.tool_position(q), abs=1e-12)
        fd = np.column_stack(
            [
                (b.tool_position(q + eps * e) - b.tool_position(q - eps * e)) / (2 * eps)
                for e in np.eye(b.nq)
            ]
        )
        assert cfg.J_tool == pytest.approx(fd, abs=1e-6)
        # the axis task's linear model: a(q + dq) ~ a + A dq
        task = AxisTask()
        dq = 1e-5 * rng.normal(size=b.nq)
        obj = task.objective(cfg)
        a1 = b.tool_axis(q + dq)
        # H = w A^T A, c = w A^T (a - a*): the gradient of the cost at dq equals w A^T (A dq + a - a*)
        # check through the cost: 0.5 w |a(q+dq) - a*|^2 ~ const + c.dq + 0.5 dq H dq
        cost = 0.5 * task.weight * float(np.sum((a1 - task.axis) ** 2))
        cost0 = 0.5 * task.weight * float(np.sum((cfg.tool_axis - task.axis) ** 2))
        assert cost - cost0 == pytest.approx(
            float(obj.c @ dq + 0.5 * dq @ obj.H @ dq), rel=1e-3, abs=1e-9
        )


def test_position_task_cost_is_the_linearised_error() -> None:
    b = boom("x88_540r")
    q = b.neutral()
    cfg = Configuration(b, q)
    target = cfg.tool_position + np.array([0.1, -0.2, 0.05])
    task = PositionTask(target, weight=2.0, gain=0.5)
    H, c = task.objective(cfg)
    dq = np.array([0.01, -0.02, 0.03, 0.01])
    r = cfg.J_tool @ dq - 0.5 * (target - cfg.tool_position)
    const = 2.0 * float(np.sum((0.5 * (target - cfg.tool_position)) ** 2))
    assert 0.5 * dq @ H @ dq + c @ dq + 0.5 * const == pytest.approx(
        float(2.0 * 0.5 * r @ r * 1.0), rel=1e-12
    )
    assert task.error(cfg) == pytest.approx(np.linalg.norm(target - cfg.tool_position))


def test_bad_parameters() -> None:
    b = boom("x88_540r")
    with pytest.raises(TaskError, match="weight"):
        PositionTask(weight=-1.0)
    with pytest.raises(TaskError, match="gain"):
        AxisTask(gain=0.0)
    with pytest.raises(TaskError, match="axis"):
        AxisTask(axis=(0.0, 0.0, 0.0))
    with pytest.raises(TaskError, match="target"):
        PositionTask(np.array([1.0, 2.0]))
    with pytest.raises(TaskError, match="z_min"):
        FloorLimit(float("nan"))
    with pytest.raises(TaskError, match="flow_m3_s"):
        StrokeRateLimit(b, 0.0)
    with pytest.raises(TaskError, match="scale"):
        VelocityLimit(b, 1.5)
    ik = QpIK.vertical(b)
    with pytest.raises(TaskError, match="dt"):
        ik.step(b.neutral(), 0.0)
    with pytest.raises(UnknownName, match="nosuch"):
        QpIK.vertical(b, solver="nosuch")


# ---------------------------------------------------------------------------------- convergence
@pytest.mark.parametrize("name", BOOMS)
def test_converges_to_closed_form_on_thesis_cells(name: str) -> None:
    b = boom(name)
    site = default_site(name)
    cf = ClosedFormIK(b) if b.nq == 4 else None  # more joints: the FK and limits are the reference
    ik = QpIK.vertical(b, floor_z=site.floor_z_m)
    for cell in THESIS_CELLS:
        for z in (site.rock_top_z_m, site.travel_z_m):
            target = site.cell_target(cell, z)
            res = ik.solve(target, np.array(site.standby_q), tolerance=1e-6)
            assert res.reached, (cell, res)
            if cf is not None:
                assert res.q == pytest.approx(cf.solve(target), abs=1e-5)
            assert b.tool_position(res.q) == pytest.approx(target, abs=1e-6)
            assert axis_angle(b, res.q) < VERTICAL_TOLERANCE
            assert_inside(b, res.q, site.floor_z_m)


@pytest.mark.parametrize("name", BOOMS)
def test_unreachable_target_reports_nearest_vertical_pose(name: str) -> None:
    b = boom(name)
    site = default_site(name)
    ik = QpIK.vertical(b, floor_z=site.floor_z_m)
    target = np.array([8.0, 1.0, 0.5])
    res = ik.solve(target, np.array(site.standby_q))
    assert not res.reached
    assert res.position_error == pytest.approx(
        np.linalg.norm(b.tool_position(res.q) - target), abs=1e-9
    )
    assert res.tool_position == pytest.approx(b.tool_position(res.q), abs=1e-12)
    assert axis_angle(b, res.q) < VERTICAL_TOLERANCE  # the closest *vertical* pose
    assert_inside(b, res.q, site.floor_z_m)
    # it is at least as close as the closed form's boundary says is possible
    if b.nq == 4:
        with pytest.raises(UnreachableTarget) as info:
            ClosedFormIK(b).solve(target)
        assert res.position_error >= (info.value.distance or 0.0) - 1e-6
    else:  # no closed form: no closer than the triangle inequality allows
        reach = tool_reach(b) + float(np.linalg.norm(b.model.jointPlacements[1].translation))
        assert res.position_error >= np.linalg.norm(target) - reach - 1e-6
    with pytest.raises(UnreachableTarget) as info2:
        ik.solve(target, np.array(site.standby_q), raise_unreachable=True)
    assert info2.value.nearest is not None and info2.value.distance == pytest.approx(
        res.position_error
    )


# ---------------------------------------------------------------------------------- limits
def _random_case(name: str, data: st.DataObject) -> tuple[Boom, np.ndarray, np.ndarray]:
    b = boom(name)
    u = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=b.nq, max_size=b.nq)))
    q0 = b.q_lower + u * (b.q_upper - b.q_lower)
    tgt = np.array(data.draw(st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-2, 4))))
    return b, q0, tgt


@pytest.mark.parametrize("name", BOOMS)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_no_step_ever_breaks_a_limit(name: str, data: st.DataObject) -> None:
    b, q0, target = _random_case(name, data)
    floor = float(b.tool_position(q0)[2]) - 0.3  # a floor the start is above
    dt = data.draw(st.sampled_from([0.01, 0.1, 0.5]))
    ik = QpIK.vertical(b, floor_z=floor, pump_flow_m3_s=2e-3)
    q = q0
    for _ in range(40):
        res = ik.step(q, dt, target)
        # "recovering" only when a start on a limit is outside it by rounding
        assert res.status in ("ok", "cut back", "recovering"), res.status
        assert_inside(b, res.q_next, floor)
        assert np.all(np.abs(res.dq) <= b.v_max * dt * (1 + 1e-12))
        c_dot = b.actuator_jacobian(q) @ res.dq  # linear rate rows, exactly as posed
        cyl = [k for k, a in enumerate(b.actuators) if a.kind == "cylinder"]
        ext = np.array([2e-3 / b.area_1[k] for k in cyl]) * dt
        ret = np.array([2e-3 / b.area_2[k] for k in cyl]) * dt
        assert np.all(c_dot[cyl] <= ext * (1 + 1e-9)) and np.all(-c_dot[cyl] <= ret * (1 + 1e-9))
        q = res.q_next


@pytest.mark.parametrize("name", BOOMS)
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_stays_vertical_toward_reachable_targets(name: str, data: st.DataObject) -> None:
    b = boom(name)
    if b.nq != 4:
        pytest.skip(f"{name}: the start poses come from the closed form, which serves four-joint booms only")
    site = default_site(name)
    cf = ClosedFormIK(b)
    cells = site.cell_numbers()
    start_cell = data.draw(st.sampled_from(cells))
    goal_cell = data.draw(st.sampled_from(cells))
    z0 = data.draw(st.floats(site.rock_top_z_m, site.travel_z_m))
    z1 = data.draw(st.floats(site.rock_top_z_m, site.travel_z_m))
    start, goal = site.cell_target(start_cell, z0), site.cell_target(goal_cell, z1)
    if not (cf.is_reachable(start) and cf.is_reachable(goal)):
        return
    ik = QpIK.vertical(b, floor_z=site.floor_z_m)
    q = cf.solve(start)
    for _ in range(150):
        res = ik.step(q, 0.1, goal)
        q = res.q_next
        assert axis_angle(b, q) < VERTICAL_TOLERANCE
        assert_inside(b, q, site.floor_z_m)
    # either it arrives, or it says so: never a silent wrong answer
    final = ik.solve(goal, q)
    assert final.reached == (final.position_error < 1e-4 and final.axis_error < VERTICAL_TOLERANCE)
    assert final.position_error == pytest.approx(
        np.linalg.norm(b.tool_position(final.q) - goal), abs=1e-9
    )


@pytest.mark.parametrize("name", BOOMS)
def test_floor_holds_and_can_be_switched_off(name: str) -> None:
    b = boom(name)
    site = default_site(name)
    ik = QpIK.vertical(b, floor_z=site.floor_z_m)
    below = site.cell_target(33, site.grid_top_z_m - 0.3)
    res = ik.solve(below, np.array(site.standby_q))
    assert not res.reached
    assert b.tool_position(res.q)[2] == pytest.approx(site.floor_z_m, abs=1e-6)
    assert b.tool_position(res.q)[2] >= site.floor_z_m - 1e-12  # the rounding allowance
    assert ik.floor is not None
    ik.floor.active = False  # contact approach
    res2 = ik.solve(below, res.q)
    assert res2.reached


@pytest.mark.parametrize("name", BOOMS)
def test_recovers_from_a_start_outside_the_limits(name: str) -> None:
    b = boom(name)
    site = default_site(name)
    ik = QpIK.vertical(b, floor_z=site.floor_z_m)
    # beyond the lift's upper limit (and so its stroke limit), below the floor
    q = np.array(site.standby_q)
    q[1] = b.q_upper[1] + 0.05
    q_floor = site.floor_z_m
    ik.floor.z_min = float(b.tool_position(q)[2]) + 0.05  # type: ignore[union-attr]
    target = site.cell_target(35)
    over_joint = [q[1] - b.q_upper[1]]
    c_idx = b.actuator_names.index(next(a.name for a in b.actuators if a.joint == "lift"))
    c = b.strokes(q)[c_idx]
    over_stroke = [max(c - b.c_upper[c_idx], b.c_lower[c_idx] - c)]
    for _ in range(60):
        res = ik.step(q, 0.05, target)
        assert res.status in ("ok", "cut back", "recovering")
        q = res.q_next
        over_joint.append(q[1] - b.q_upper[1])
        c = b.strokes(q)[c_idx]
        over_stroke.append(max(c - b.c_upper[c_idx], b.c_lower[c_idx] - c))
    assert np.all(np.diff([max(v, 0.0) for v in over_joint]) <= 1e-15)  # never worse
    assert over_joint[-1] <= 0.0 and over_stroke[-1] <= 1e-12  # back inside
    ik.floor.z_min = q_floor  # type: ignore[union-attr]
    assert_inside(b, q)


def test_cut_back_keeps_strokes_exact_with_a_huge_step() -> None:
    """dt = 5 s lets the linearised step overshoot the nonlinear stroke limits: it is cut back."""
    b = boom("x88_540r")
    ik = QpIK(b, [PositionTask(np.array([1.0, 0.0, 3.0]), weight=1.0), PostureTask(b.neutral())],
              [JointLimit(b), StrokeLimit(b), VelocityLimit(b)])  # fmt: skip
    q = b.neutral()
    statuses = set()
    for _ in range(30):
        res = ik.step(q, 5.0)
        statuses.add(res.status)
        assert_inside(b, res.q_next)
        q = res.q_next
    assert statuses <= {"ok", "cut back"}


# ---------------------------------------------------------------------------------- backends
def test_backends_agree_and_hold_limits() -> None:
    b = boom("x88_540r")
    site = default_site("x88_540r")
    assert default_backend_name() in available_backends()
    q0 = np.array(site.standby_q)
    target = site.cell_target(11, site.rock_top_z_m)
    steps = {}
    for name in ("daqp", "quadprog", "proxqp", "osqp", "qpsolvers:quadprog"):
        if name not in available_backends():
            continue
        ik = QpIK.vertical(b, floor_z=site.floor_z_m, solver=name)
        res = ik.step(q0, 0.01, target)
        assert_inside(b, res.q_next, site.floor_z_m)
        steps[name] = res.dq
    ref = steps["daqp"] if "daqp" in steps else next(iter(steps.values()))
    for dq in steps.values():
        assert dq == pytest.approx(ref, abs=1e-5)


def test_daqp_warm_start_gives_the_cold_answer() -> None:
    if "daqp" not in available_backends():
        pytest.skip("daqp not installed")
    b = boom("x88_540r")
    site = default_site("x88_540r")
    warm = QpIK.vertical(b, solver="daqp")
    q = np.array(site.standby_q)
    target = site.cell_target(61, site.rock_top_z_m)
    for _ in range(50):
        res = warm.step(q, 0.01, target)
        cold = QpIK.vertical(b, solver="daqp").step(q, 0.01, target)
        assert res.dq == pytest.approx(cold.dq, abs=1e-10)
        q = res.q_next


def test_make_backend_unknown() -> None:
    with pytest.raises(UnknownName, match="QP solver"):
        make_backend("gurobi-please")


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "proxqp", "osqp"])
def test_joint_and_velocity_limits_alone_on_every_backend(solver: str) -> None:
    """Issue 16: only simple bounds (no linear rows) used to break daqp's update on step two.
    Every step stays in the joint and rate box and agrees with quadprog (an independent solver)."""
    if solver not in available_backends():
        pytest.skip(f"{solver} not installed")
    b = boom("x88_540r")
    site = default_site("x88_540r")
    target = site.cell_target(11, site.rock_top_z_m)
    tasks = [PositionTask(target), PostureTask(b.neutral(), weight=1e-3)]
    ik = QpIK(b, tasks, [JointLimit(b), VelocityLimit(b)], solver=solver)
    has_ref = "quadprog" in available_backends()
    ref = QpIK(b, tasks, [JointLimit(b), VelocityLimit(b)], solver="quadprog") if has_ref else None
    q = np.array(site.standby_q)
    dt = 0.01
    for _ in range(5):
        res = ik.step(q, dt)
        assert np.all(np.abs(res.dq) <= b.v_max * dt + 1e-9)
        assert_inside(b, res.q_next)
        if ref is not None:
            assert res.dq == pytest.approx(ref.step(q, dt).dq, abs=1e-5)
        q = res.q_next
