"""The excitation's centre posture: every joint gravity loads as near its middle as the tool's
clearance allows (a side-tilt drawn off-centre loses half its swing and the gravity it shows)."""

from __future__ import annotations

import numpy as np

import breaker
from breaker.identification.excitation import ExcitationLimits, _center


def test_the_centre_sits_each_loaded_joint_at_its_middle_or_at_the_clearance(boom: breaker.Boom) -> None:
    limits = ExcitationLimits()
    q = _center(boom, limits, np.random.default_rng(3))
    mid = 0.5 * (boom.q_lower + boom.q_upper)
    floor = limits.clearance + 0.5
    assert np.all(q >= boom.q_lower) and np.all(q <= boom.q_upper)
    assert boom.tool_position(q)[2] >= floor - 1e-9
    probe = np.random.default_rng(0).uniform(boom.q_lower, boom.q_upper, (8, boom.nq))
    loaded = np.max(np.abs([boom.gravity(p) for p in probe]), axis=0) > 1.0
    for j in np.flatnonzero(loaded):
        if abs(q[j] - mid[j]) < 1e-9:
            continue
        # not at its middle: a step of 1 % of the way further would break the clearance
        step = q.copy()
        step[j] += 0.01 * (mid[j] - q[j]) + 1e-3 * np.sign(mid[j] - q[j]) * (boom.q_upper[j] - boom.q_lower[j])
        assert boom.tool_position(step)[2] < floor, (boom.name, j, q[j], mid[j])


def test_an_unconstrained_side_tilt_is_centred() -> None:
    boom = breaker.load_boom("rs_sidetilt")
    q = _center(boom, ExcitationLimits(), np.random.default_rng(0))
    j = boom.joint_names.index("roll")
    assert abs(q[j] - 0.5 * (boom.q_lower[j] + boom.q_upper[j])) < 1e-9
