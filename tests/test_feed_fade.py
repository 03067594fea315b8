"""The feed force's hold under load: the overlap compensation faded on the relieving side.

References: the valve's inverse law as :class:`~breaker.control.deadband.ValveSpec` states it
(opening beyond the overlap), finite differences of the forward kinematics and stroke map.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.control.deadband import DeadbandCompensation, ValveSpec
from breaker.control.sequence.hammer import relief_sides
from breaker.errors import InvalidParameter
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model import load_boom
from breaker.model.site import default_site


def _valve(ov_pos: float, ov_neg: float) -> DeadbandCompensation:
    return DeadbandCompensation([ValveSpec(1e-3, 1e6, ov_pos, ov_neg, 1e-2, 1e-2)], supply_pa=2e7, pressure_scaling=False)


@settings(max_examples=80, deadline=None)
@given(ov=st.floats(0.0, 0.4), fade=st.floats(0.01, 0.5), x=st.floats(-1.0, 1.0))
def test_fade_gives_the_overlap_in_proportion_on_its_side_only(ov, fade, x):
    comp = _valve(ov, ov)
    comp.set_fade([fade], [0.0])
    v = np.array([x * 1e-3 / 1e-2])  # the velocity whose opening is x (unit flow gain, no pressure scaling)
    opening = float(comp.opening(v)[0])
    assert opening == pytest.approx(x, abs=1e-12)
    u = float(comp.spool(v)[0])
    mag = abs(opening)
    if opening > 0.0 and mag < fade:
        part = ov * mag / fade  # faded side: the overlap in proportion, inside it near 0
        expect = part + (1.0 - part) * mag
    else:
        expect = np.sign(opening) * (ov + (1.0 - ov) * mag)
    assert u == pytest.approx(expect, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(ov=st.floats(0.01, 0.4), fade=st.floats(0.01, 0.5))
def test_faded_side_is_continuous_and_monotonic(ov, fade):
    comp = _valve(ov, ov)
    comp.set_fade([fade], [fade])
    x = np.linspace(-1.0, 1.0, 4001)
    u = np.array([float(comp.spool(np.array([xi * 0.1]))[0]) for xi in x])
    assert np.all(np.diff(u) > 0.0)  # strictly increasing: no jump across the overlap
    assert np.max(np.abs(np.diff(u))) < 3.0 * (1.0 / fade) * (x[1] - x[0])  # no step at the fade's end
    comp.set_fade([0.0], [0.0])
    whole = np.array([float(comp.spool(np.array([xi * 0.1]))[0]) for xi in x[x > 0]])
    assert np.all(whole >= ov)  # unfaded: the whole overlap from any demand


def test_fade_refuses_bad_values():
    comp = _valve(0.2, 0.2)
    with pytest.raises(InvalidParameter, match="fade_pos"):
        comp.set_fade([1.0], [0.0])
    with pytest.raises(InvalidParameter, match="fade_neg"):
        comp.set_fade([0.0], [0.0, 0.0])


@pytest.mark.parametrize("name", ["x88_540r", "mc_compact", "rs_sidetilt"])
def test_relief_sides_lift_the_tool_by_finite_differences(name):
    """Each relieving stroke direction, on its own, lifts the tool: the stroke map and the
    forward kinematics differentiated numerically along the pressing joint motion."""
    boom, site = load_boom(name), default_site(name)
    from breaker.control.sequence import BreakingSequence

    seq = BreakingSequence(boom, site, record=False)
    q = seq._ctx.parts.ik.solve(np.array([*site.grid_center_m, site.rock_top_z_m]), VERTICAL_PITCH, float(site.standby_q[0]), True)
    state = boom.state(q)
    w = np.linalg.pinv(state.J_task)
    pos, neg = relief_sides(state, w)
    assert (pos | neg).any() and not (pos & neg).any()
    h = 1e-6
    dq = w @ np.array([0.0, 0.0, -1.0, 0.0]) * h  # the joints' motion that presses the tool down
    dz = boom.tool_position(q + dq)[2] - boom.tool_position(q - dq)[2]
    assert dz < 0.0
    dc = boom.state(q + dq).strokes - boom.state(q - dq).strokes
    for k in range(len(boom.actuators)):
        if pos[k]:
            assert dc[k] < 0.0  # pressing retracts it: extending relieves
        if neg[k]:
            assert dc[k] > 0.0


def test_the_fade_ends_with_the_phase():
    from breaker.control.sequence import BreakingSequence, Phase

    boom, site = load_boom("x88_540r"), default_site("x88_540r")
    seq = BreakingSequence(boom, site, record=False)
    ctx = seq._ctx
    n = len(boom.actuators)
    valves = ctx.parts.valves
    ctx.set_phase(0.0, Phase.HAMMER)
    valves.set_fade([0.1] * n, [0.1] * n)
    v = np.full(n, 1e-4)
    faded = valves.spool(v)
    ctx.set_phase(1.0, Phase.STOP)
    whole = valves.spool(v)
    assert np.all(np.abs(whole) > np.abs(faded))
