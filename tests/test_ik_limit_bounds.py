"""The bounds the QP IK uses to skip exact end-point checks hold in every configuration.

``Limit.gradient_bound`` bounds |d margin / d q_i| and ``linearization_bound`` the second-order
remainder; the solver trusts them to skip work, so they are checked here against finite
differences of the exact strokes and tool height over random configurations (both booms).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given

import breaker
from breaker.kinematics.limits.floor_limit import FloorLimit, tool_reach
from breaker.kinematics.limits.stroke_limit import StrokeLimit
from breaker.model import Cylinder
from tests.conftest import MAX_JOINTS, unit_cube, within_limits


@given(u=unit_cube(MAX_JOINTS))
def test_stroke_gradient_bound_holds(boom: breaker.Boom, u: np.ndarray) -> None:
    limit = StrokeLimit(boom)
    bound = limit.gradient_bound()
    if any(isinstance(a, Cylinder) and a.linkage is not None for a in boom.actuators):
        assert bound is None  # no closed-form bound through a linkage: the solver checks exactly
        return
    assert bound is not None  # the other booms' cylinders span one joint
    q = within_limits(boom, u)
    jc = boom.actuator_jacobian(q)
    rows = [k for k, a in enumerate(boom.actuators) if isinstance(a, Cylinder)]
    assert np.abs(jc[rows]).max() <= bound


@given(u=unit_cube(MAX_JOINTS), w=unit_cube(MAX_JOINTS))
def test_stroke_linearization_bound_holds(boom: breaker.Boom, u: np.ndarray, w: np.ndarray) -> None:
    limit = StrokeLimit(boom)
    q = within_limits(boom, u)
    dq = 0.05 * (2 * w[: boom.nq] - 1)
    rows = [k for k, a in enumerate(boom.actuators) if isinstance(a, Cylinder)]
    exact = boom.strokes(q + dq)[rows]
    linear = (boom.strokes(q) + boom.actuator_jacobian(q) @ dq)[rows]
    bound = limit.linearization_bound(float(np.abs(dq).sum()))
    if any(isinstance(a, Cylinder) and a.linkage is not None for a in boom.actuators):
        assert bound is None  # no closed-form bound through a linkage: the solver checks exactly
        return
    assert bound is not None
    assert np.abs(exact - linear).max() <= bound + 1e-12


@given(u=unit_cube(MAX_JOINTS), w=unit_cube(MAX_JOINTS))
def test_floor_bounds_hold(boom: breaker.Boom, u: np.ndarray, w: np.ndarray) -> None:
    limit = FloorLimit(0.0, reach=tool_reach(boom))
    q = within_limits(boom, u)
    assert np.abs(boom.tool_jacobian(q)[2]).max() <= limit.gradient_bound()  # type: ignore[operator]
    dq = 0.05 * (2 * w[: boom.nq] - 1)
    exact = boom.tool_position(q + dq)[2]
    linear = boom.tool_position(q)[2] + boom.tool_jacobian(q)[2] @ dq
    bound = limit.linearization_bound(float(np.abs(dq).sum()))
    assert bound is not None
    assert abs(exact - linear) <= bound + 1e-12
