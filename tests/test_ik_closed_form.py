"""Closed-form IK (thesis 2.1.1): geometry from the model, thesis FK, round trips, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import ModelError, UnreachableTarget
from breaker.kinematics import ClosedFormIK
from breaker.kinematics.closed_form import ArmGeometry
from breaker.model import Boom, boom_names, urdf_path
from tests.conftest import Xml

BOOMS = list(boom_names())
_BOOMS: dict[str, Boom] = {}


def boom(name: str) -> Boom:
    if name not in _BOOMS:
        _BOOMS[name] = breaker.load_boom(name)
    return _BOOMS[name]


def _thesis_fk(g: ArmGeometry, q: np.ndarray, phi0: float = 0.0) -> np.ndarray:
    """Thesis' tool position equation (Table 2.1 DH, elements (1..3, 4)) in DH angles."""
    t1, t2, t3, t4 = q  # the shipped booms' joint zeros are the DH zeros (pitch: + phi0)
    phi = t2 + t3 + t4 + phi0
    reach = (
        -g.L1
        + g.L2 * math.cos(t2)
        + g.L3 * math.cos(t2 + t3)
        + g.L4 * math.cos(phi)
        - g.L6 * math.sin(phi)
    )
    z = (
        g.d1
        + g.L2 * math.sin(t2)
        + g.L3 * math.sin(t2 + t3)
        + g.L4 * math.sin(phi)
        + g.L6 * math.cos(phi)
    )
    return np.array([math.cos(t1) * reach, math.sin(t1) * reach, z])


@pytest.mark.parametrize("name", BOOMS)
def test_geometry_reproduces_pinocchio_through_thesis_equation(name: str) -> None:
    b = boom(name)
    if b.nq != 4:  # another structure: refused, naming why (the QP IK solves it)
        with pytest.raises(ModelError, match="closed-form IK needs exactly 4 joints"):
            ClosedFormIK(b)
        return
    g = ClosedFormIK(b).geometry
    dh = Xml(name).dh()  # the file's own numbers, read with the standard library
    assert g.offsets == pytest.approx((0.0, 0.0, dh["phi0"]), abs=1e-12)
    assert (g.d1, g.L1, g.L2, g.L3, g.L4, g.L6) == pytest.approx(
        (dh["d1"], dh["L1"], dh["L2"], dh["L3"], dh["L4"], dh["L6"]), abs=1e-12
    )
    assert g.signs == (1.0, 1.0, 1.0) and g.lateral == pytest.approx(0.0, abs=1e-12)
    assert min(g.L2, g.L3, g.L6, g.d1) > 0.0
    rng = np.random.default_rng(1)
    for q in rng.uniform(b.q_lower, b.q_upper, (200, 4)):
        p = b.tool_position(q)
        assert _thesis_fk(g, q, dh["phi0"]) == pytest.approx(p, abs=1e-12)
        assert g.forward(q) == pytest.approx(p, abs=1e-12)
        # pitch phi = theta2 + theta3 + theta4 (thesis Eq. 2.4), + phi0 in plain frames
        assert _wrap(b.state(q).pitch - (q[1] + q[2] + q[3] + dh["phi0"])) == pytest.approx(0.0, abs=1e-12)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def test_geometry_follows_the_urdf_not_constants() -> None:
    """A longer tool and a moved lift pivot in the URDF show up in the geometry; FK agrees."""
    text = urdf_path("x88_540r").read_text()
    changed = text.replace('<origin xyz="0.3 2.45 0"', '<origin xyz="0.3 2.7 0"')
    changed = changed.replace('<origin xyz="-0.4 0 1.2"', '<origin xyz="-0.5 0 1.35"')
    # the lift cylinder's base eye moves with the pivot (same triangle)
    changed = changed.replace('xyz="0.136231 0 0.750049"', 'xyz="0.036231 0 0.900049"')
    assert changed.count("2.7 0") == 1 and "-0.5 0 1.35" in changed
    b = Boom.from_xml(changed)
    g = ClosedFormIK(b).geometry
    assert (g.L6, g.L1, g.d1) == pytest.approx((2.7, 0.5, 1.35))
    q = b.neutral()
    assert g.forward(q) == pytest.approx(b.tool_position(q), abs=1e-12)


@pytest.mark.parametrize("name", BOOMS)
@settings(max_examples=150, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4))
def test_round_trip_any_pose(name: str, u: list[float]) -> None:
    b = boom(name)
    if b.nq != 4:  # another structure: refused (test_geometry_reproduces_pinocchio_...)
        return
    ik = ClosedFormIK(b)
    q = b.q_lower + np.array(u) * (b.q_upper - b.q_lower)
    s = b.state(q)
    q2 = ik.solve(s.tool_position, s.pitch)
    s2 = b.state(q2)
    assert s2.tool_position == pytest.approx(s.tool_position, abs=1e-9)
    assert _wrap(s2.pitch - s.pitch) == pytest.approx(0.0, abs=1e-9)
    b.check_joint_limits(q2, tol=1e-9)
    b.check_stroke_limits(b.strokes(q2), tol=1e-9)
    # unique when the tool is in front of the slew axis (the elbow-up branch is the only one)
    radial = s.tool_position[:2] @ np.array([math.cos(q[0]), math.sin(q[0])])
    if radial > 1e-6:
        assert q2 == pytest.approx(q, abs=1e-8)



def _closed_form(b: breaker.Boom) -> ClosedFormIK:
    """The boom's closed form; the test does not apply to a boom it does not fit (a five-joint
    boom: the refusal itself is tested on its own)."""
    if b.nq != 4:
        pytest.skip(f"{b.name}: the closed form serves four-joint booms only")
    return ClosedFormIK(b)

@pytest.mark.parametrize("name", BOOMS)
def test_vertical_solution_is_vertical(name: str) -> None:
    b = boom(name)
    ik = _closed_form(b)
    target = np.array(b.tool_position(np.array(breaker.model.default_site(name).standby_q)))
    q = ik.solve(target + np.array([0.3, 0.2, -0.2]))
    axis = b.tool_axis(q)
    # the angle from -Z by atan2 (acos loses precision near 1: one ulp reads as 8.5e-7 deg)
    assert math.degrees(math.atan2(math.hypot(axis[0], axis[1]), -axis[2])) < 1e-7
    assert b.tool_position(q) == pytest.approx(target + np.array([0.3, 0.2, -0.2]), abs=1e-10)


@pytest.mark.parametrize("name", BOOMS)
def test_beyond_reach(name: str) -> None:
    b = boom(name)
    ik = _closed_form(b)
    g = ik.geometry
    target = np.array([30.0, 0.0, 0.5])
    with pytest.raises(UnreachableTarget, match="beyond the arm's reach") as info:
        ik.solve(target)
    err = info.value
    assert err.distance is not None and err.nearest is not None
    assert err.distance == pytest.approx(np.linalg.norm(np.array(err.nearest) - target), abs=1e-9)
    # the nearest point lies on the arm's reach boundary: solvable without limits, fully stretched
    q = ik.solve(np.array(err.nearest), check_limits=False)
    _, _, t3, _ = g.dh_angles(q)
    assert abs(math.sin(t3)) < 1e-6


@pytest.mark.parametrize("name", BOOMS)
def test_limits_make_targets_unreachable(name: str) -> None:
    b = boom(name)
    ik = _closed_form(b)
    # the boom lowered past its lift limit, hammer vertical: geometrically reachable but not
    # inside the limits
    q_out = 0.5 * (b.q_lower + b.q_upper)
    q_out[1] = b.q_lower[1] - 0.3
    q_out[3] += -math.pi - b.tool_pitch(q_out)
    target = b.tool_position(q_out)
    q = ik.solve(target, check_limits=False)
    assert b.tool_position(q) == pytest.approx(target, abs=1e-9)
    with pytest.raises(UnreachableTarget, match="outside") as info:
        ik.solve(target)
    assert "joint" in info.value.reason or "actuator" in info.value.reason
    assert not ik.is_reachable(target)


def test_not_thesis_structure_is_model_error() -> None:
    """A tilt axis not parallel to the lift axis has no planar-arm closed form."""
    text = urdf_path("x88_540r").read_text()
    bad = text.replace(
        '<origin xyz="2.2 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>',
        '<origin xyz="2.2 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0.2 0.98"/>',
    )
    assert bad != text
    try:
        b = Boom.from_xml(bad)
    except ModelError:
        pytest.skip("the model layer already rejects this boom")
    with pytest.raises(ModelError, match="parallel"):
        ClosedFormIK(b)


def _pedestal(text: str, height: float) -> str:
    """The boom with its slew bearing on a pedestal of ``height`` (m): the slew joint raised."""
    old = '<origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>'
    assert text.count(old) == 1
    return text.replace(old, f'<origin xyz="0 0 {height}" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>')


def test_pedestal_under_the_slew_bearing_is_part_of_the_height() -> None:
    """Issue 14: the pivot height was measured from the slew origin but solved in the base frame."""
    b = Boom.from_xml(_pedestal(urdf_path("x88_540r").read_text(), 1.0))
    ik = ClosedFormIK(b)
    rng = np.random.default_rng(7)
    for q in rng.uniform(b.q_lower, b.q_upper, (50, 4)):
        assert ik.geometry.forward(q) == pytest.approx(b.tool_position(q), abs=1e-9)
    q = b.neutral()
    p = b.tool_position(q)
    q_back = ik.solve(p, b.tool_pitch(q), check_limits=False)
    assert b.tool_position(q_back) == pytest.approx(p, abs=1e-9)


def test_load_check_names_a_closed_form_that_disagrees_with_the_model() -> None:
    import dataclasses

    from breaker.kinematics.closed_form import verify_against_model

    b = boom("x88_540r")
    wrong = dataclasses.replace(ClosedFormIK(b).geometry, d1=ClosedFormIK(b).geometry.d1 - 1.0)
    with pytest.raises(ModelError, match=r"differs from the model by 1 m"):
        verify_against_model(b, wrong)


def test_a_boom_the_closed_form_does_not_fit_falls_back_to_qp_said_once(caplog: pytest.LogCaptureFixture) -> None:
    from breaker.control.sequence.assembly import default_ik
    from breaker.control.sequence.config import SequenceConfig
    from breaker.model.site import default_site

    text = urdf_path("x88_540r").read_text().replace('<origin xyz="0.3 2.45 0"', '<origin xyz="0.3 2.45 0.2"')
    b = Boom.from_xml(text.replace('robot name="x88_540r"', 'robot name="x88_offset_tool"'))
    with pytest.raises(ModelError, match="tool tip in the boom plane"):
        ClosedFormIK(b)
    site, config = default_site("x88_540r"), SequenceConfig()
    with caplog.at_level("WARNING", logger="breaker.control.sequence.assembly"):
        first = default_ik(b, site, config)
        default_ik(b, site, config)
    assert getattr(first, "seed", "missing") is None  # the QP IK, not seeded by a closed form
    said = [r for r in caplog.records if "x88_offset_tool" in r.getMessage()]
    assert len(said) == 1 and "QP IK" in said[0].getMessage()
