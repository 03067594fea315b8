"""The task right inverse of booms with more joints than the task (x, y, z, pitch).

References are independent of our model: the side-tilt ``s = asin(n . a)`` (tool axis ``a`` out
of the boom plane, normal ``n`` the pitch joint's axis) from yourdfpy's own joint transforms,
differentiated by central differences.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yourdfpy
from hypothesis import given

import breaker
from breaker.model.task_inverse import side_tilt_row, task_joint_rates, task_right_inverse
from tests.conftest import MAX_JOINTS, unit_cube, urdf_file, within_limits, yourdfpy_link_frames

_ROBOTS: dict[str, yourdfpy.URDF] = {}


def _robot(name: str) -> yourdfpy.URDF:
    if name not in _ROBOTS:
        _ROBOTS[name] = yourdfpy.URDF.load(str(urdf_file(name)), load_meshes=False)
    return _ROBOTS[name]


def _side_tilt(boom: breaker.Boom, q: np.ndarray) -> float:
    """asin(n . a) by composing yourdfpy's joint transforms along the tree (no cache)."""
    robot = _robot(boom.name)
    world = yourdfpy_link_frames(robot, q)
    pitch_joint = robot.joint_map[boom.joint_names[boom._pitch_col]]
    n = world[pitch_joint.child][:3, :3] @ np.asarray(pitch_joint.axis, float)
    a = world[boom.description.tool_link][:3, :3] @ np.asarray(boom.description.tool_axis)
    return math.asin(float(np.clip(n @ a / np.linalg.norm(n), -1.0, 1.0)))


@given(u=unit_cube(MAX_JOINTS), w=unit_cube(4))
def test_the_right_inverse_meets_the_task_and_keeps_the_side_tilt(
    boom: breaker.Boom, u: np.ndarray, w: np.ndarray
) -> None:
    q = within_limits(boom, 0.05 + 0.9 * u)
    s = boom.state(q)
    W = task_right_inverse(boom, s)
    assert W.shape == (boom.nq, 4)
    np.testing.assert_allclose(s.J_task @ W, np.eye(4), atol=1e-9)
    xd = np.r_[0.3 * (2 * w[:3] - 1), 0.2 * (2 * w[3] - 1)]
    qd = task_joint_rates(boom, s, xd)
    np.testing.assert_allclose(s.J_task @ qd, xd, atol=1e-9)
    h = 1e-6
    rate = (_side_tilt(boom, q + h * qd) - _side_tilt(boom, q - h * qd)) / (2 * h)
    assert abs(rate) < 1e-6


@given(u=unit_cube(MAX_JOINTS))
def test_the_side_tilt_row_is_the_derivative_of_the_side_tilt(boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(boom, 0.05 + 0.9 * u)
    h = 1e-6
    fd = np.array([(_side_tilt(boom, q + h * e) - _side_tilt(boom, q - h * e)) / (2 * h) for e in np.eye(boom.nq)])
    np.testing.assert_allclose(side_tilt_row(boom, boom.state(q)) / math.cos(_side_tilt(boom, q)), fd, atol=1e-6)


def test_a_least_norm_inverse_would_lean_the_side_tilt_boom() -> None:
    """Why the closure: on the five-joint boom the least-norm joint rates of a sideways tool
    velocity roll the hammer; the right inverse's do not."""
    boom = breaker.load_boom("rs_sidetilt")
    q = 0.5 * (boom.q_lower + boom.q_upper)
    s = boom.state(q)
    xd = np.array([0.0, 0.3, 0.0, 0.0])  # sideways at slew 0
    h = 1e-6

    def rate(qd: np.ndarray) -> float:
        return (_side_tilt(boom, q + h * qd) - _side_tilt(boom, q - h * qd)) / (2 * h)

    assert abs(rate(np.linalg.pinv(s.J_task) @ xd)) > 1e-2
    assert abs(rate(task_joint_rates(boom, s, xd))) < 1e-6
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(s.J_task)  # not square: the sequence's J_x^-1 had no meaning here
