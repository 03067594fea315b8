"""The Pinocchio model against the thesis' closed forms and an independent engine (yourdfpy)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from hypothesis import given
from numpy import cos, sin

import breaker
from tests.conftest import (
    BOOMS,
    MAX_JOINTS,
    Xml,
    unit_cube,
    urdf_file,
    within_limits,
    yourdfpy_link_frames,
)

G0 = 9.81


def thesis_tool_position(q: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Thesis section 2.1: p_x, p_y, p_z of the tool tip."""
    t1, t2, t3, t4 = q
    phi = t2 + t3 + t4 + p.get("phi0", 0.0)
    reach = (
        -p["L1"]
        + p["L2"] * cos(t2)
        + p["L3"] * cos(t2 + t3)
        + p["L4"] * cos(phi)
        - p["L6"] * sin(phi)
    )
    return np.array(
        [
            cos(t1) * reach,
            sin(t1) * reach,
            p["d1"]
            + p["L2"] * sin(t2)
            + p["L3"] * sin(t2 + t3)
            + p["L4"] * sin(phi)
            + p["L6"] * cos(phi),
        ]
    )


@pytest.mark.parametrize("name", BOOMS)
def test_both_urdfs_load_unchanged_in_pinocchio_and_yourdfpy(name: str) -> None:
    model = pin.buildModelFromUrdf(str(urdf_file(name)))
    robot = yourdfpy.URDF.load(str(urdf_file(name)))
    boom = breaker.load_boom(name)
    assert model.nq == boom.nq == len(Xml(name).root.findall("joint[@type='revolute']"))
    assert list(robot.actuated_joint_names) == list(boom.joint_names)[: boom.nq]
    assert list(robot.actuated_joint_names)[:4] == ["slew", "lift", "tilt", "breaker"]
    assert list(model.names[1:]) == list(boom.joint_names)


def test_reference_boom_matches_the_parameter_sheet() -> None:
    """urdf/x88_540r.urdf carries the numbers of shared/reference-boom.md."""
    xml = Xml("x88_540r")
    assert xml.dh() == pytest.approx(
        {"L1": 0.40, "d1": 1.20, "L2": 2.80, "L3": 2.20, "L4": 0.30, "L6": 2.45, "phi0": 0.0}
    )
    masses = [xml.link_mass(xml.child(j)) for j in ("slew", "lift", "tilt", "breaker")]
    assert masses == [800, 900, 550, 2500]
    assert [xml.link_com(xml.child(j))[0] for j in ("lift", "tilt", "breaker")] == [1.3, 0.9, 0.9]


@given(u=unit_cube(MAX_JOINTS))
def test_forward_kinematics_matches_thesis_closed_form(boom: breaker.Boom, u: np.ndarray) -> None:
    if boom.nq != 4:
        pytest.skip("the thesis' closed form has four joints (yourdfpy is the reference for more)")
    q = within_limits(boom, u)
    expected = thesis_tool_position(q, Xml(boom.name).dh())
    np.testing.assert_allclose(boom.tool_position(q), expected, atol=1e-12)


@given(u=unit_cube(MAX_JOINTS))
def test_forward_kinematics_matches_yourdfpy(boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(boom, u)
    robot = _yourdfpy(boom.name)
    robot.update_cfg(q)
    T = robot.get_transform(frame_to="tool_tip", frame_from="base")
    s = boom.state(q)
    np.testing.assert_allclose(s.tool_position, T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(s.tool_rotation, T[:3, :3], atol=1e-12)


@given(u=unit_cube(MAX_JOINTS))
def test_pitch_is_sum_of_planar_angles_and_axis_follows(boom: breaker.Boom, u: np.ndarray) -> None:
    if boom.nq != 4:
        pytest.skip("the thesis' pitch formula has four joints (finite differences test more)")
    q = within_limits(boom, u)
    s = boom.state(q)
    phi = q[1] + q[2] + q[3] + Xml(boom.name).dh()["phi0"]
    assert s.pitch == pytest.approx(phi, abs=1e-12)
    # tool axis is y4 = (-sin phi) radial + (cos phi) z, thesis Table 2.1 row 5
    radial = np.array([cos(q[0]), sin(q[0]), 0.0])
    np.testing.assert_allclose(
        s.tool_axis, -sin(phi) * radial + cos(phi) * np.array([0, 0, 1.0]), atol=1e-12
    )


@given(u=unit_cube(MAX_JOINTS))
def test_task_jacobian_matches_finite_differences(boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(boom, u)
    h = 1e-6
    fd = np.empty((4, boom.nq))
    for i in range(boom.nq):
        dq = np.zeros(boom.nq)
        dq[i] = h
        sp, sm = boom.state(q + dq), boom.state(q - dq)
        fd[:3, i] = (sp.tool_position - sm.tool_position) / (2 * h)
        fd[3, i] = (sp.pitch - sm.pitch) / (2 * h)
    s = boom.state(q)
    np.testing.assert_allclose(s.J_task, fd, atol=1e-7)
    np.testing.assert_allclose(boom.tool_jacobian(q), s.J_tool, atol=1e-12)


def _reference_params() -> dict[str, float]:
    xml = Xml("x88_540r")
    p = xml.dh()
    for i, joint in zip((2, 3, 4), ("lift", "tilt", "breaker"), strict=True):
        link = xml.child(joint)
        p[f"m{i}"] = xml.link_mass(link)
        p[f"r{i}"] = float(xml.link_com(link)[0])
        p[f"I{i}"] = xml.link_izz(link)
    return p


def thesis_gravity(q: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Thesis Eq. 2.12 results: tau_gravity,2..4 (positive g, holding torques)."""
    _, t2, t3, t4 = q
    g4 = p["m4"] * G0 * p["r4"] * cos(t2 + t3 + t4)
    g3 = g4 + p["m4"] * G0 * p["L3"] * cos(t2 + t3) + p["m3"] * G0 * p["r3"] * cos(t2 + t3)
    g2 = g3 + (p["m4"] + p["m3"]) * G0 * p["L2"] * cos(t2) + p["m2"] * G0 * p["r2"] * cos(t2)
    return np.array([g2, g3, g4])


def thesis_inertia(q: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Thesis M22 ... M44."""
    _, _, t3, t4 = q
    m2, m3, m4, r2, r3, r4 = p["m2"], p["m3"], p["m4"], p["r2"], p["r3"], p["r4"]
    L2, L3, I2, I3, I4 = p["L2"], p["L3"], p["I2"], p["I3"], p["I4"]
    a4 = I4 + m4 * r4**2
    a3 = I3 + m3 * r3**2 + m4 * L3**2
    a2 = I2 + m2 * r2**2 + m3 * L2**2 + m4 * L2**2
    M22 = (
        a4
        + a3
        + a2
        + 2 * m4 * L2 * r4 * cos(t3 + t4)
        + 2 * m4 * L2 * L3 * cos(t3)
        + 2 * m3 * L2 * r3 * cos(t3)
        + 2 * m4 * L3 * r4 * cos(t4)
    )
    M23 = (
        a4
        + a3
        + m4 * L2 * L3 * cos(t3)
        + 2 * m4 * L3 * r4 * cos(t4)
        + m3 * L2 * r3 * cos(t3)
        + m4 * L2 * r4 * cos(t3 + t4)
    )
    M24 = a4 + m4 * L2 * r4 * cos(t3 + t4) + m4 * L3 * r4 * cos(t4)
    M33 = a4 + a3 + 2 * m4 * L3 * r4 * cos(t4)
    M34 = a4 + m4 * L3 * r4 * cos(t4)
    M44 = a4
    return np.array([[M22, M23, M24], [M23, M33, M34], [M24, M34, M44]])


def appendix_a(
    q: np.ndarray, v: np.ndarray, a: np.ndarray, p: dict[str, float], corrected: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thesis Appendix A (Matlab invdyn), transcribed term by term, g = -9.81 as printed.

    With ``corrected``: the two slips found by checking it against RNEA are mended: in tau2i
    the term ``2*L2*m4*r4*theta2dotdot*cos(theta3+theta4)`` must read
    ``L2*m4*r4*(theta2dotdot+theta3dotdot)*cos(theta3+theta4)``, and tau3c, tau4c lack the
    -dK/dtheta parts of Lagrange's equation (tau2c needs none: theta2 is cyclic in K).
    """
    m2, m3, m4, r2, r3, r4 = p["m2"], p["m3"], p["m4"], p["r2"], p["r3"], p["r4"]
    L2, L3, I2, I3, I4 = p["L2"], p["L3"], p["I2"], p["I3"], p["I4"]
    theta2, theta3, theta4 = q[1:]
    theta2dot, theta3dot, theta4dot = v[1:]
    theta2dotdot, theta3dotdot, theta4dotdot = a[1:]
    tau4i = (
        (I4 + m4 * r4**2) * theta2dotdot
        + (I4 + m4 * r4**2) * theta3dotdot
        + (I4 + m4 * r4**2) * theta4dotdot
        + m4 * r4 * L2 * theta2dotdot * cos(theta3 + theta4)
        + m4 * r4 * L3 * theta2dotdot * cos(theta4)
        + m4 * r4 * L3 * theta3dotdot * cos(theta4)
    )
    tau3i = (
        tau4i
        + (I3 + m3 * r3**2) * theta2dotdot
        + (I3 + m3 * r3**2) * theta3dotdot
        + m4 * r4 * L3 * theta2dotdot * cos(theta4)
        + m4 * r4 * L3 * theta3dotdot * cos(theta4)
        + L3**2 * m4 * theta2dotdot
        + L3**2 * m4 * theta3dotdot
        + L2 * L3 * m4 * theta2dotdot * cos(theta3)
        + L2 * m3 * r3 * theta2dotdot * cos(theta3)
        + m4 * r4 * L3 * theta4dotdot * cos(theta4)
    )
    slip = (theta2dotdot + theta3dotdot) if corrected else 2 * theta2dotdot
    tau2i = (
        tau3i
        + (I2 + m2 * r2**2) * theta2dotdot
        + L2**2 * m3 * theta2dotdot
        + L2**2 * m4 * theta2dotdot
        + L2 * L3 * m4 * theta2dotdot * cos(theta3)
        + L2 * m3 * r3 * theta2dotdot * cos(theta3)
        + L2 * m4 * r4 * slip * cos(theta3 + theta4)
        + m4 * r4 * L2 * theta4dotdot * cos(theta3 + theta4)
        + L2 * L3 * m4 * theta3dotdot * cos(theta3)
        + L2 * m3 * r3 * theta3dotdot * cos(theta3)
    )
    tau4c = (
        -m4 * r4 * L2 * theta2dot * sin(theta3 + theta4) * (theta3dot + theta4dot)
        - m4 * r4 * L3 * theta2dot * theta4dot * sin(theta4)
        - m4 * r4 * L3 * theta3dot * theta4dot * sin(theta4)
    )
    tau3c = (
        -L3 * m4 * r4 * theta4dot**2 * sin(theta4)
        - L2 * m4 * r4 * theta2dot * sin(theta3 + theta4) * (theta3dot + theta4dot)
        - L2 * L3 * m4 * theta2dot * theta3dot * sin(theta3)
        - L2 * m3 * r3 * theta2dot * theta3dot * sin(theta3)
        - 2 * L3 * m4 * r4 * theta2dot * theta4dot * sin(theta4)
        - 2 * L3 * m4 * r4 * theta3dot * theta4dot * sin(theta4)
    )
    tau2c = (
        -L2 * L3 * m4 * theta3dot**2 * sin(theta3)
        - L2 * m3 * r3 * theta3dot**2 * sin(theta3)
        - L3 * m4 * r4 * theta4dot**2 * sin(theta4)
        - 2 * L2 * m4 * r4 * theta2dot * sin(theta3 + theta4) * (theta3dot + theta4dot)
        - L2 * m4 * r4 * theta3dot * sin(theta3 + theta4) * (theta3dot + theta4dot)
        - L2 * m4 * r4 * theta4dot * sin(theta3 + theta4) * (theta3dot + theta4dot)
        - 2 * L2 * L3 * m4 * theta2dot * theta3dot * sin(theta3)
        - 2 * L2 * m3 * r3 * theta2dot * theta3dot * sin(theta3)
        - 2 * L3 * m4 * r4 * theta2dot * theta4dot * sin(theta4)
        - 2 * L3 * m4 * r4 * theta3dot * theta4dot * sin(theta4)
    )
    if corrected:
        h = m4 * L2 * r4 * sin(theta3 + theta4)
        s3 = (m4 * L2 * L3 + m3 * L2 * r3) * sin(theta3)
        s4 = m4 * L3 * r4 * sin(theta4)
        d2, d3, d4 = theta2dot, theta3dot, theta4dot
        dK3 = -(h + s3) * d2**2 - (s3 + h) * d2 * d3 - h * d2 * d4
        dK4 = (
            -(h + s4) * d2**2
            - (2 * s4 + h) * d2 * d3
            - (h + s4) * d2 * d4
            - s4 * d3**2
            - s4 * d3 * d4
        )
        tau3c -= dK3
        tau4c -= dK4
    g = -9.81
    tau4g = m4 * g * r4 * cos(theta2 + theta3 + theta4)
    tau3g = tau4g + m4 * g * L3 * cos(theta2 + theta3) + m3 * g * r3 * cos(theta2 + theta3)
    tau2g = tau3g + (m3 + m4) * g * L2 * cos(theta2) + m2 * g * r2 * cos(theta2)
    return (
        np.array([tau2i, tau3i, tau4i]),
        np.array([tau2c, tau3c, tau4c]),
        np.array([tau2g, tau3g, tau4g]),
    )


@given(u=unit_cube(4))
def test_gravity_matches_thesis(reference_boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(reference_boom, u)
    G = reference_boom.gravity(q)
    np.testing.assert_allclose(G[1:], thesis_gravity(q, _reference_params()), rtol=1e-9)
    assert abs(G[0]) < 1e-9


@given(u=unit_cube(4))
def test_inertia_matrix_matches_thesis(reference_boom: breaker.Boom, u: np.ndarray) -> None:
    q = within_limits(reference_boom, u)
    M = reference_boom.mass_matrix(q)
    np.testing.assert_allclose(M[1:, 1:], thesis_inertia(q, _reference_params()), rtol=1e-9)
    np.testing.assert_allclose(M, M.T, rtol=1e-12)


@given(u=unit_cube(4), w=unit_cube(6))
def test_appendix_a_inverse_dynamics_matches_rnea(
    reference_boom: breaker.Boom, u: np.ndarray, w: np.ndarray
) -> None:
    """Planar joints, slew at rest: corrected Appendix A == RNEA to 1e-9 relative."""
    q = within_limits(reference_boom, u)
    v = np.r_[0.0, 2 * w[:3] - 1]  # rad/s
    a = np.r_[0.0, 4 * w[3:] - 2]  # rad/s^2
    p = _reference_params()
    ti, tc, tg = appendix_a(q, v, a, p, corrected=True)
    tau = reference_boom.rnea(q, v, a)[1:]
    # Appendix A's g = -9.81 makes its gravity term the torque *of* gravity: the driving torque
    # subtracts it.
    expected = ti + tc - tg
    np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    # as printed: gravity and tau2c are right, the slips change tau2i and tau3c, tau4c
    _ti0, tc0, tg0 = appendix_a(q, v, a, p, corrected=False)
    np.testing.assert_allclose(-tg0, reference_boom.gravity(q)[1:], rtol=1e-9)
    zero = np.zeros(4)
    cor = reference_boom.rnea(q, v, zero)[1:] - reference_boom.gravity(q)[1:]
    assert tc0[0] == pytest.approx(cor[0], rel=1e-9, abs=1e-6)


def _yourdfpy(name: str) -> yourdfpy.URDF:
    cache = _yourdfpy.__dict__.setdefault("cache", {})
    if name not in cache:
        cache[name] = yourdfpy.URDF.load(str(urdf_file(name)))
    return cache[name]


def _energies(
    robot: yourdfpy.URDF, q: np.ndarray, v: np.ndarray, h: float = 1e-5
) -> tuple[float, float]:
    """Potential and kinetic energy from yourdfpy link poses (velocities by central differences).

    Central differences with h = 1e-5 (error ~ h^2).
    """

    def poses(qq: np.ndarray) -> dict[str, np.ndarray]:
        world = yourdfpy_link_frames(robot, qq)
        return {
            name: world[name] @ link.inertial.origin
            for name, link in robot.link_map.items()
            if link.inertial is not None
        }

    now, plus, minus = poses(q), poses(q + h * v), poses(q - h * v)
    potential = kinetic = 0.0
    for name, T in now.items():
        inertial = robot.link_map[name].inertial
        m = float(inertial.mass)
        potential += m * G0 * T[2, 3]
        vel = (plus[name][:3, 3] - minus[name][:3, 3]) / (2 * h)
        dR = (plus[name][:3, :3] - minus[name][:3, :3]) / (2 * h)
        W = dR @ T[:3, :3].T  # skew(omega) in base frame
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        I_world = T[:3, :3] @ np.asarray(inertial.inertia) @ T[:3, :3].T
        kinetic += 0.5 * m * vel @ vel + 0.5 * omega @ I_world @ omega
    return potential, kinetic


@given(u=unit_cube(MAX_JOINTS), w=unit_cube(MAX_JOINTS))
def test_gravity_and_inertia_match_energies_from_yourdfpy(
    boom: breaker.Boom, u: np.ndarray, w: np.ndarray
) -> None:
    """G = dP/dq and 1/2 v^T M v = K, energies from an independent URDF engine (every boom)."""
    q = within_limits(boom, 0.05 + 0.9 * u)
    v = 2 * w[: boom.nq] - 1
    robot = _yourdfpy(boom.name)
    h = 1e-5
    G_fd = np.empty(boom.nq)
    for i in range(boom.nq):
        dq = np.zeros(boom.nq)
        dq[i] = h
        G_fd[i] = (_energies(robot, q + dq, v)[0] - _energies(robot, q - dq, v)[0]) / (2 * h)
    scale = np.abs(boom.gravity(q)).max()
    np.testing.assert_allclose(boom.gravity(q), G_fd, atol=1e-6 * scale)
    kinetic = _energies(robot, q, v)[1]
    assert 0.5 * v @ boom.mass_matrix(q) @ v == pytest.approx(kinetic, rel=1e-6)


@given(u=unit_cube(MAX_JOINTS), w=unit_cube(2 * MAX_JOINTS))
def test_dynamics_algorithms_are_consistent(
    boom: breaker.Boom, u: np.ndarray, w: np.ndarray
) -> None:
    q = within_limits(boom, u)
    n = boom.nq
    v, a = 2 * w[:n] - 1, 2 * w[MAX_JOINTS : MAX_JOINTS + n] - 1
    tau = boom.rnea(q, v, a)
    np.testing.assert_allclose(boom.mass_matrix(q) @ a + boom.nle(q, v), tau, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(
        boom.coriolis_matrix(q, v) @ v + boom.gravity(q), boom.nle(q, v), rtol=1e-9, atol=1e-6
    )
    np.testing.assert_allclose(boom.aba(q, v, tau), a, atol=1e-9)


def test_state_values_are_snapshots(boom: breaker.Boom) -> None:
    """A BoomState does not change when the model is evaluated elsewhere."""
    q = boom.neutral()
    s = boom.state(q)
    kept = [np.array(x, copy=True) for x in s]
    boom.state(q + 0.05)
    for before, now in zip(kept, s, strict=True):
        np.testing.assert_array_equal(before, now)


def test_limits_are_read_only(boom: breaker.Boom) -> None:
    with pytest.raises(ValueError):
        boom.q_lower[0] = 0.0
    with pytest.raises(ValueError):
        boom.c_upper[1] = 9.0


def test_check_joint_limits_names_the_joint(boom: breaker.Boom) -> None:
    q = boom.neutral()
    q[2] = boom.q_upper[2] + 0.1
    with pytest.raises(breaker.errors.OutsideJointLimits) as err:
        boom.check_joint_limits(q)
    assert err.value.joint == "tilt"
    assert err.value.upper == boom.q_upper[2]
    assert "tilt" in str(err.value)
