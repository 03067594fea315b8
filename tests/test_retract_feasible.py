"""The retract's and the re-approach's goals kept inside the joint and stroke limits.

A slip at a far cell leaves the tool where the straight-up retract, or the shifted re-approach,
needs a joint past its limit (mc_compact campaign run 38: cell 63, the tilt joint 5 mrad past).
The clamp must return a goal whose whole straight path the boom reaches within its limits, and
no further from the wanted goal than the limits force. Checked against the model's own limits
(the IK's joint solution, then the boom's forward kinematics and strokes: an independent check
of the IK's limit test).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import breaker
from breaker.control.sequence import BreakingSequence
from breaker.control.sequence.retract import clamp_goal, feasible_shift
from breaker.errors import UnreachableTarget
from breaker.kinematics.closed_form import VERTICAL_PITCH


@pytest.fixture(scope="module")
def ctx():  # type: ignore[no-untyped-def]
    boom = breaker.load_boom("mc_compact")
    return BreakingSequence(boom, breaker.default_site("mc_compact"), record=False)._ctx


def within_limits(ctx, p: np.ndarray) -> bool:  # type: ignore[no-untyped-def]
    """The model's own check: a joint solution that puts the tool tip at ``p`` vertically (the
    boom's forward kinematics), ``retract_limit_margin_rad`` inside every joint limit, strokes
    inside theirs."""
    boom = ctx.boom
    try:
        q = ctx.parts.ik.solve(np.asarray(p[:3], float), VERTICAL_PITCH, float(ctx.refs.q_ref[0]), True)
    except UnreachableTarget:
        return False
    if not np.allclose(boom.tool_position(q), p[:3], rtol=0.0, atol=1e-5):
        return False
    m = ctx.config.retract_limit_margin_rad
    c = boom.strokes(q)
    lo = np.array([a.lower for a in boom.actuators])
    hi = np.array([a.upper for a in boom.actuators])
    return bool(np.all(q >= boom.q_lower + m) and np.all(q <= boom.q_upper - m)
                and np.all(c >= lo - 1e-9) and np.all(c <= hi + 1e-9))


def far_cell(ctx) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The travel point of the site's cell farthest from the slew axis that the sequence serves."""
    best, best_r = None, -1.0
    for cell in ctx.site.cell_numbers():
        try:
            x = ctx.parts.ik.solve(ctx.site.cell_target(cell), VERTICAL_PITCH, 0.0, True)
        except UnreachableTarget:
            continue
        p = ctx.site.cell_target(cell)
        r = float(np.hypot(p[0], p[1]))
        if r > best_r and x is not None:
            best, best_r = p, r
    assert best is not None
    return np.array([*best, VERTICAL_PITCH])


def test_a_reachable_goal_is_kept_and_one_past_the_limits_is_clamped_to_the_boundary(ctx) -> None:  # type: ignore[no-untyped-def]
    cell = far_cell(ctx)
    start = cell.copy()
    start[2] = ctx.site.rock_top_z_m
    assert within_limits(ctx, start)
    assert np.array_equal(clamp_goal(ctx, start, cell), cell)
    # straight up from a point pushed outwards until the travel height leaves the limits
    out = np.array([cell[0], cell[1], 0.0]) / np.hypot(cell[0], cell[1])
    for d in np.linspace(0.0, 1.5, 301):
        low = start.copy()
        low[:2] += d * out[:2]
        high = low.copy()
        high[2] = cell[2]
        if within_limits(ctx, low) and not within_limits(ctx, high):
            break
    else:
        pytest.skip("no such point on this boom")
    got = clamp_goal(ctx, low, high)
    assert within_limits(ctx, got) and got[2] < high[2] and got[2] >= low[2]
    assert np.allclose(got[:2], low[:2]) and got[3] == high[3]
    # the boundary: 1 mm further up is out of the limits
    beyond = got.copy()
    beyond[2] += 1e-3
    assert not within_limits(ctx, beyond)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(dx=st.floats(-1.5, 1.5), dy=st.floats(-1.5, 1.5), dz=st.floats(-0.3, 1.5))
def test_every_point_of_a_clamped_move_is_within_the_limits(ctx, dx: float, dy: float, dz: float) -> None:  # type: ignore[no-untyped-def]
    start = far_cell(ctx)
    start[2] = ctx.site.rock_top_z_m + 0.1
    goal = start + np.array([dx, dy, dz, 0.0])
    got = clamp_goal(ctx, start, goal)
    seg = goal[:3] - start[:3]
    if float(np.dot(seg, seg)) < 1e-12:  # no move: the start is feasible, kept
        assert np.allclose(got, goal)
        return
    # on the segment from the start towards the goal
    s = float(np.dot(got[:3] - start[:3], seg) / np.dot(seg, seg))
    assert -1e-9 <= s <= 1.0 + 1e-9
    assert np.allclose(got[:3], start[:3] + s * seg, atol=1e-9)
    for tau in np.linspace(0.0, 1.0, 41):
        assert within_limits(ctx, start + tau * (got - start))
    if within_limits(ctx, goal) and all(within_limits(ctx, start + tau * (goal - start)) for tau in np.linspace(0, 1, 41)):
        assert s > 0.99  # nothing clamped that the limits allow (up to the check's sampling)


def test_a_re_approach_shift_past_the_limits_is_scaled_back_and_a_feasible_one_kept(ctx) -> None:  # type: ignore[no-untyped-def]
    cell = far_cell(ctx)
    out = np.array([cell[0], cell[1]]) / np.hypot(cell[0], cell[1])
    inward = -0.05 * out  # towards the slew axis: within reach at every height of the vertical
    p = cell.copy()
    p[:2] += inward
    zs = (p[2], ctx.site.rock_top_z_m + ctx.config.precontact_margin_m, ctx.site.floor_z_m)
    assert all(within_limits(ctx, np.array([p[0], p[1], z])) for z in zs)
    assert np.array_equal(feasible_shift(ctx, cell, inward), inward)
    huge = 3.0 * out  # 3 m further out: beyond the arm
    got = feasible_shift(ctx, cell, huge)
    k = float(np.dot(got, out) / 3.0)
    assert 0.0 <= k < 1.0 and np.allclose(got, k * huge)
    p = cell.copy()
    p[:2] += got
    for z in (p[2], ctx.site.rock_top_z_m + ctx.config.precontact_margin_m, ctx.site.floor_z_m):
        assert within_limits(ctx, np.array([p[0], p[1], z]))
