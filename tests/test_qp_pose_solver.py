"""QpPoseSolver, the sequence's IK: large moves never freeze in a local minimum of the
differential IK (issue 16: a slew started on the wrong side sat at its limit), with the closed
form as the global seed and with the slew seed alone; the closed form is the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import breaker
from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.errors import InvalidParameter
from breaker.kinematics import ClosedFormIK
from breaker.model import Boom, default_site

BOOMS = ["x88_540r", "mc_compact"]
_BOOMS: dict[str, Boom] = {}


def boom(name: str) -> Boom:
    if name not in _BOOMS:
        _BOOMS[name] = breaker.load_boom(name)
    return _BOOMS[name]


def _pair(name: str, data: st.DataObject) -> tuple[Boom, np.ndarray, np.ndarray]:
    """A random start inside the joint limits and a target the closed form reaches: a site
    cell's radius and a height between the rock top and the travel height, at any azimuth."""
    b = boom(name)
    site = default_site(name)
    u = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=b.nq, max_size=b.nq)))
    q0 = b.q_lower + u * (b.q_upper - b.q_lower)
    cell = data.draw(st.sampled_from(site.cell_numbers()))
    x, y, _ = site.cell_target(cell)
    z = data.draw(st.floats(site.rock_top_z_m, site.travel_z_m))
    azimuth = data.draw(st.floats(-math.pi, math.pi))
    r = math.hypot(x, y)
    target = np.array([r * math.cos(azimuth), r * math.sin(azimuth), z])
    assume(ClosedFormIK(b).is_reachable(target))
    return b, q0, target


@pytest.mark.parametrize("name", BOOMS)
@pytest.mark.parametrize("seeded", [True, False])
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_large_moves_never_freeze(name: str, seeded: bool, data: st.DataObject) -> None:
    b, q0, target = _pair(name, data)
    seed = ClosedFormIK(b) if seeded else None
    ik = QpPoseSolver(b, q0, 0.01, seed=seed)
    q = ik.solve(target, -math.pi, float(q0[0]), True)  # raises UnreachableTarget on a freeze
    assert np.linalg.norm(b.tool_position(q) - target) < 1e-3
    assert math.acos(min(1.0, -float(b.tool_axis(q)[2]))) < math.radians(0.2)
    assert np.all(q >= b.q_lower) and np.all(q <= b.q_upper)


@pytest.mark.parametrize("name", BOOMS)
def test_slew_seed_turns_inside_the_range(name: str) -> None:
    """From the slew's lower limit toward a target just past its upper limit's mirror, the seed
    turns the long way round inside the range, never across the gap outside it."""
    b = boom(name)
    site = default_site(name)
    ik = QpPoseSolver(b, np.array(site.standby_q), 0.01)
    q = np.array(site.standby_q, float)
    q[0] = b.q_lower[0]
    for azimuth in np.linspace(-math.pi, math.pi, 13):
        x, y, z = site.cell_target(23)
        r = math.hypot(x, y)
        p = np.array([r * math.cos(azimuth), r * math.sin(azimuth), z])
        s = ik.slew_seed(p, q)
        assert b.q_lower[0] <= s[0] <= b.q_upper[0]
        np.testing.assert_array_equal(s[1:], q[1:])
        tool = b.tool_position(s)
        if b.q_lower[0] < s[0] < b.q_upper[0]:  # turned all the way: the azimuths agree
            assert abs(math.remainder(math.atan2(tool[1], tool[0]) - azimuth, 2 * math.pi)) < 1e-6


def test_pitch_must_be_vertical() -> None:
    b = boom("x88_540r")
    ik = QpPoseSolver(b, b.neutral(), 0.01)
    with pytest.raises(InvalidParameter):
        ik.solve(np.array([4.0, 0.0, 1.0]), -math.pi / 2)
