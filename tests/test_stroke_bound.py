"""The exact stroke range over the joint box (``breaker.model.stroke_bound``) against dense
sampling: never narrower than any sample (it is a bound), never wider than the samples plus
their resolution (it is exact), for four-bars drawn at random, the shipped booms and a cylinder
spanning two joints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import BreakerError
from breaker.model.linkage import FourBar
from breaker.model.stroke_bound import (
    TOLERANCE,
    four_bar_critical_angles,
    four_bar_range,
    stroke_bounds,
)
from tests.conftest import BOOMS
from tests.test_audit import _spanning

_len = st.floats(0.1, 1.0)
_pos = st.floats(-0.8, 0.8)


def _closing_interval(fb: FourBar, grid: np.ndarray) -> tuple[float, float] | None:
    """The longest run of ``grid`` where the four-bar closes away from its toggle."""
    ok = []
    for t in grid:
        try:
            fb.length_and_derivative(float(t))
            ok.append(True)
        except BreakerError:
            ok.append(False)
    best, start = (0, 0), None
    for i, flag in enumerate([*ok, False]):
        if flag and start is None:
            start = i
        if not flag and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    if best[1] - best[0] < 20:
        return None
    return float(grid[best[0] + 2]), float(grid[best[1] - 3])


@settings(max_examples=25, deadline=None, derandomize=True)
@given(ex=_pos, ey=_pos, bx=_pos, by=_pos, r=_len, delta=st.floats(-math.pi, math.pi), l1=_len, l2=_len,
       dz=st.floats(0.0, 0.2), branch=st.sampled_from([-1.0, 1.0]))
def test_four_bar_range_is_the_dense_samples_range(
    ex: float, ey: float, bx: float, by: float, r: float, delta: float, l1: float, l2: float, dz: float, branch: float
) -> None:
    probe = FourBar((ex, ey), (bx, by), r, delta, l1, l2, dz, branch, -math.pi, math.pi)
    span = _closing_interval(probe, np.linspace(-math.pi, math.pi, 721))
    assume(span is not None)
    assert span is not None
    fb = FourBar((ex, ey), (bx, by), r, delta, l1, l2, dz, branch, *span)
    dense = np.linspace(*span, 4001)
    try:
        c = np.array([fb.length(float(t)) for t in dense])
    except BreakerError:
        assume(False)
    lo, hi = four_bar_range(fb)
    step = (span[1] - span[0]) / 4000
    slope = float(np.max(np.abs(np.diff(c)))) / step
    assert lo <= c.min() + 1e-12 and hi >= c.max() - 1e-12
    assert lo >= c.min() - slope * step and hi <= c.max() + slope * step
    for t in four_bar_critical_angles(fb):
        assert span[0] < t < span[1]


@pytest.mark.parametrize("name", BOOMS)
def test_shipped_strokes_bound_the_dense_box_samples(name: str) -> None:
    boom = breaker.load_boom(name)
    rng = np.random.default_rng(3)
    qs = boom.q_lower + rng.random((3000, boom.nq)) * (boom.q_upper - boom.q_lower)
    c = np.array([boom.strokes(q) for q in qs])
    for k, b in enumerate(stroke_bounds(boom)):
        assert b.lowest <= c[:, k].min() + 1e-12
        assert b.highest >= c[:, k].max() - 1e-12
        # reached: the bound is a stroke at its own configuration
        assert boom.strokes(np.array(b.q_lowest))[k] == pytest.approx(b.lowest, abs=1e-12)
        assert boom.strokes(np.array(b.q_highest))[k] == pytest.approx(b.highest, abs=1e-12)


def test_a_spanning_cylinder_is_bounded_by_the_proof() -> None:
    boom = breaker.Boom.from_xml(_spanning(0.1, 20.0))
    k = boom.actuator_names.index("tilt_cylinder")
    b = stroke_bounds(boom)[k]
    assert b.cells > 1
    mid = 0.5 * (boom.q_lower + boom.q_upper)
    g1 = np.linspace(boom.q_lower[1], boom.q_upper[1], 201)
    g2 = np.linspace(boom.q_lower[2], boom.q_upper[2], 201)
    c = []
    for x in g1:
        for y in g2:
            q = mid.copy()
            q[1], q[2] = x, y
            c.append(boom.strokes(q)[k])
    assert b.lowest <= min(c) + TOLERANCE and b.highest >= max(c) - TOLERANCE
    assert b.lowest >= min(c) - 1e-4 and b.highest <= max(c) + 1e-4  # the grid's resolution
