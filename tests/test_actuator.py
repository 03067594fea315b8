"""The actuator (closed-chain) layer: thesis Eq. 2.3, J_c, the force maps and power balance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given

import breaker
from breaker.model import Cylinder, RotaryMotor
from tests.conftest import MAX_JOINTS, Xml, unit_cube, within_limits


def _eyes_in_joint_plane(boom: breaker.Boom, cyl: Cylinder) -> tuple[np.ndarray, np.ndarray]:
    """Base and rod eye in the driven joint's frame at theta = 0, from the URDF numbers only.

    All joints of the DH-layout booms rotate about their frame's z axis; the joint origin has
    rpy (pi/2, 0, 0) for the lift and none for tilt and breaker. In plain-frame files every
    joint turns about -Y of an unrotated frame; a side-tilt about +X of one (independent of our
    reader).
    """
    xml = Xml(boom.name)
    el = xml.actuator(cyl.name)
    eyes = {
        e.get("end"): np.array([float(x) for x in str(e.get("xyz")).split()])
        for e in el.findall(f"{xml.NS}eye")
    }
    origin = xml.joint_origin(cyl.joint)
    base, rod = eyes["base"] - origin, eyes["rod"]
    axis = xml.root.find(f"joint[@name='{cyl.joint}']/axis")
    if axis is not None and [float(x) for x in str(axis.get("xyz")).split()] == [1.0, 0.0, 0.0]:
        # a joint about +X of an unrotated origin (a side-tilt): the plane's (x, y, z) is (y, z, x)
        return np.array([base[1], base[2], base[0]]), np.array([rod[1], rod[2], rod[0]])
    if xml.plain():  # joints about -Y: the joint plane's (x, y, z) is the link's (x, z, -y)
        return np.array([base[0], base[2], -base[1]]), np.array([rod[0], rod[2], -rod[1]])
    if cyl.joint == "lift":  # Rx(pi/2)^T: (x, y, z) -> (x, z, -y)
        base = np.array([base[0], base[2], -base[1]])
    return base, rod


@given(u=unit_cube(MAX_JOINTS))
def test_strokes_follow_the_law_of_cosines(boom: breaker.Boom, u: np.ndarray) -> None:
    """c^2 = a^2 + b^2 - 2 a b cos(q_n) (thesis Eq. 2.3), dc/dtheta = a b sin(q_n) / c."""
    q = within_limits(boom, u)
    c = boom.strokes(q)
    jc = boom.actuator_jacobian(q)
    for k, act in enumerate(boom.actuators):
        if not isinstance(act, Cylinder) or act.linkage is not None:  # linkages: test_linkage.py
            continue
        base, rod = _eyes_in_joint_plane(boom, act)
        a, b = math.hypot(base[0], base[1]), math.hypot(rod[0], rod[1])
        dz = rod[2] - base[2]
        theta = q[act.index]
        # interior angle between the eye directions about the joint axis
        qn = theta + math.atan2(rod[1], rod[0]) - math.atan2(base[1], base[0])
        assert c[k] == pytest.approx(
            math.sqrt(a * a + b * b + dz * dz - 2 * a * b * math.cos(qn)), abs=1e-12
        )
        assert jc[k, act.index] == pytest.approx(a * b * math.sin(qn) / c[k], abs=1e-12)


def test_motor_stroke_is_the_geared_shaft_angle(boom: breaker.Boom) -> None:
    q = boom.neutral() + 0.1
    for k, act in enumerate(boom.actuators):
        if isinstance(act, RotaryMotor):
            assert boom.strokes(q)[k] == pytest.approx(act.gear_ratio * q[act.index])
            assert boom.actuator_jacobian(q)[k, act.index] == act.gear_ratio


@given(u=unit_cube(MAX_JOINTS))
def test_actuator_jacobian_matches_finite_differences(boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(boom, u)
    h = 1e-6
    fd = np.column_stack(
        [(boom.strokes(q + h * e) - boom.strokes(q - h * e)) / (2 * h) for e in np.eye(boom.nq)]
    )
    jc = boom.actuator_jacobian(q)
    np.testing.assert_allclose(jc, fd, atol=1e-8)
    # one entry per row, at the driven joint, for these booms (diagonal as the thesis notes, two
    # rows for a joint with twin cylinders), but computed without assuming it
    own = np.zeros_like(jc, dtype=bool)
    own[np.arange(len(boom.actuators)), [a.index for a in boom.actuators]] = True
    np.testing.assert_allclose(np.where(own, 0.0, jc), 0.0, atol=1e-12)


@given(u=unit_cube(MAX_JOINTS))
def test_state_strokes_equal_the_eye_distances(boom: breaker.Boom, u: np.ndarray) -> None:
    """The closed-form fast path of Boom.state agrees with the eye-frame kinematics."""
    q = within_limits(boom, u)
    s = boom.state(q)
    np.testing.assert_allclose(s.strokes, boom.strokes(q), atol=1e-12)
    np.testing.assert_allclose(s.J_c, boom.actuator_jacobian(q), atol=1e-12)


@given(u=unit_cube(MAX_JOINTS))
def test_stroke_joint_stroke_round_trip(boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(boom, u)
    c = boom.strokes(q)
    q_back = boom.joints_from_strokes(c)
    np.testing.assert_allclose(q_back, q, atol=1e-9)
    np.testing.assert_allclose(boom.strokes(q_back), c, atol=1e-12)


def test_strokes_stay_inside_limits_over_the_joint_range(boom: breaker.Boom) -> None:
    rng = np.random.default_rng(1)
    for u in rng.uniform(0, 1, (200, boom.nq)):
        boom.check_stroke_limits(boom.strokes(within_limits(boom, u)), tol=1e-9)


def test_joints_from_strokes_refuses_strokes_outside_limits(boom: breaker.Boom) -> None:
    c = boom.strokes(boom.neutral())
    c[1] = boom.c_upper[1] + 0.01
    with pytest.raises(breaker.errors.OutsideStrokeLimits) as err:
        boom.joints_from_strokes(c)
    assert err.value.actuator == boom.actuator_names[1]
    assert err.value.value == pytest.approx(c[1])
    assert (err.value.lower, err.value.upper) == (boom.c_lower[1], boom.c_upper[1])


def test_piston_areas_and_force(boom: breaker.Boom) -> None:
    xml = Xml(boom.name)
    for k, act in enumerate(boom.actuators):
        if not isinstance(act, Cylinder):
            continue
        el = xml.actuator(act.name)
        bore = float(el.find(f"{xml.NS}bore").get("diameter"))  # type: ignore[union-attr,arg-type]
        rod = float(el.find(f"{xml.NS}rod").get("diameter"))  # type: ignore[union-attr,arg-type]
        A1, A2 = math.pi * bore**2 / 4, math.pi * (bore**2 - rod**2) / 4
        m = len(boom.actuators)
        f = boom.piston_forces(np.full(m, 100e5), np.full(m, 30e5))[k]
        assert f == pytest.approx(100e5 * A1 - 30e5 * A2)


@given(u=unit_cube(MAX_JOINTS), w=unit_cube(3 * MAX_JOINTS))
def test_power_balance_across_actuator_joint_and_task_space(
    boom: breaker.Boom, u: np.ndarray, w: np.ndarray
) -> None:
    """f . c_dot = tau . q_dot = F . x_dot with tau = J_c^T f, F = J_x^-T tau (thesis 2.1.2)."""
    q = within_limits(boom, u)
    n, m = boom.nq, len(boom.actuators)
    v = 2 * w[:n] - 1
    f = 1e5 * (2 * w[n : n + m] - 1)
    s = boom.state(q)
    c_dot = s.J_c @ v
    tau = boom.joint_torques(q, f)
    x_dot = s.J_task @ v
    p = f @ c_dot
    assert tau @ v == pytest.approx(p, rel=1e-9, abs=1e-6)
    if n == 4:  # a square task Jacobian (more joints: tests/test_task_inverse.py)
        F = boom.tool_wrench(q, tau)
        assert F @ x_dot == pytest.approx(p, rel=1e-9, abs=1e-6)
    f_back = boom.actuator_forces(q, tau)
    np.testing.assert_allclose(s.J_c.T @ f_back, tau, rtol=1e-9, atol=1e-6)
    if m == boom.nq:  # one actuator per joint: the forces are unique
        np.testing.assert_allclose(f_back, f, rtol=1e-9, atol=1e-6)
    # the combined Jacobian J = J_x J_c^-1 maps c_dot to x_dot
    np.testing.assert_allclose(boom.combined_jacobian(q) @ c_dot, x_dot, atol=1e-9)


def test_non_spanning_geometry_uses_the_general_path() -> None:
    """A cylinder whose base eye sits two links up: J_c is no longer diagonal, the inverse
    uses Newton, and both still agree with finite differences."""
    xml = (Xml("x88_540r").root, None)[0]
    import xml.etree.ElementTree as ET

    root = ET.fromstring(ET.tostring(xml))
    ns = Xml.NS
    tilt = root.find(f"{ns}actuator[@name='tilt_cylinder']")
    assert tilt is not None
    base = next(e for e in tilt.findall(f"{ns}eye") if e.get("end") == "base")
    base.set("link", "slew_housing")
    base.set("xyz", "0.2 0 2.4")
    stroke = tilt.find(f"{ns}stroke")
    assert stroke is not None
    stroke.set("min", "0.5")
    stroke.set("max", "8.0")
    boom = breaker.Boom.from_xml(ET.tostring(root, encoding="unicode"))
    cyl = boom.actuators[2]
    assert isinstance(cyl, Cylinder) and cyl.triangle is None
    q = boom.neutral() + np.array([0.1, 0.05, -0.1, 0.1])
    jc = boom.actuator_jacobian(q)
    assert abs(jc[2, 1]) > 1e-3  # the tilt stroke now depends on the lift angle
    h = 1e-6
    fd = np.column_stack(
        [(boom.strokes(q + h * e) - boom.strokes(q - h * e)) / (2 * h) for e in np.eye(boom.nq)]
    )
    np.testing.assert_allclose(jc, fd, atol=1e-8)
    np.testing.assert_allclose(boom.state(q).J_c, jc, atol=1e-12)
    np.testing.assert_allclose(boom.joints_from_strokes(boom.strokes(q)), q, atol=1e-9)


@given(u=unit_cube(MAX_JOINTS))
def test_triangle_length_derivative_and_inverse(boom: breaker.Boom, u: np.ndarray) -> None:
    """The one stroke map: length against the eye distance, dc/dtheta against a central
    difference of it, and joint_angle inverting it."""
    q = within_limits(boom, u)
    c = boom.strokes(q)
    h = 1e-6
    for k, act in enumerate(boom.actuators):
        if not isinstance(act, Cylinder) or act.triangle is None:
            continue
        t, theta = act.triangle, float(q[act.index])
        length, slope = t.length_and_derivative(theta)
        assert length == pytest.approx(c[k], abs=1e-12) and t.length(theta) == length
        fd = (t.length(theta + h) - t.length(theta - h)) / (2 * h)
        assert slope == pytest.approx(fd, rel=1e-6) and t.derivative(theta) == slope
        assert t.joint_angle(length) == pytest.approx(theta, abs=1e-9)
        lo, hi = t.length_range
        assert lo <= length <= hi


def test_triangle_refuses_a_length_no_triangle_has(boom: breaker.Boom) -> None:
    t = next(a.triangle for a in boom.cylinders if a.triangle is not None)
    lo, hi = t.length_range
    assert (lo, hi) == pytest.approx((math.hypot(t.a - t.b, t.dz), math.hypot(t.a + t.b, t.dz)), abs=1e-12)
    with pytest.raises(breaker.errors.InvalidParameter) as err:
        t.joint_angle(hi + 0.1)
    assert err.value.name == "length" and err.value.value == hi + 0.1
    assert f"{hi:.6g}" in err.value.allowed


def test_piston_pressures_invert_the_piston_law(boom: breaker.Boom) -> None:
    f = np.linspace(-2e5, 2e5, len(boom.actuators))
    p1, p2 = boom.piston_pressures(f, 2e5)
    np.testing.assert_allclose(boom.piston_forces(p1, p2), f, rtol=1e-12, atol=1e-6)
    loaded_free = np.where(f >= 0.0, p2, p1)
    np.testing.assert_array_equal(loaded_free, 2e5)
    for k, act in enumerate(boom.actuators):
        assert act.force(float(p1[k]), float(p2[k])) == pytest.approx(f[k], abs=1e-6)


def test_fast_forms_of_the_law_of_cosines_agree(boom: breaker.Boom) -> None:
    from breaker.model.actuator import cosine_strokes, cosine_strokes_array

    cyls = [(k, a) for k, a in enumerate(boom.actuators) if isinstance(a, Cylinder) and a.triangle is not None]
    laws = [a.triangle.law(k, a.index) for k, a in cyls]  # type: ignore[union-attr]
    q = 0.3 * boom.q_lower + 0.7 * boom.q_upper
    c = [0.0] * len(boom.actuators)
    jc = np.zeros((len(boom.actuators), boom.nq))
    cosine_strokes(laws, q.tolist(), c, jc)
    arr_c, arr_dc = cosine_strokes_array(
        np.array([q[law.col] for law in laws]),
        np.array([law.k for law in laws]),
        np.array([law.ab for law in laws]),
        np.array([law.offset for law in laws]),
    )
    exact, exact_jc = boom.strokes(q), boom.actuator_jacobian(q)
    for i, law in enumerate(laws):
        assert c[law.row] == pytest.approx(exact[law.row], abs=1e-12) == arr_c[i]
        assert jc[law.row, law.col] == pytest.approx(exact_jc[law.row, law.col], abs=1e-10)
        assert arr_dc[i] == pytest.approx(jc[law.row, law.col], abs=1e-15)
