"""Quintic trajectories: boundary conditions, derivatives against finite differences, limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.control.trajectory import Quintic, quintic_duration
from breaker.errors import InvalidParameter

vec = st.lists(st.floats(-5, 5), min_size=3, max_size=3).map(np.array)


@settings(max_examples=40, deadline=None)
@given(a=vec, b=vec, T=st.floats(0.5, 30.0), t0=st.floats(0.0, 10.0))
def test_boundary_conditions(a, b, T, t0):
    q = Quintic(a, b, T, t0)
    for t, p in ((t0, a), (t0 + T, b)):
        x, v, acc = q.sample(t)
        assert np.allclose(x, p, atol=1e-12)
        assert np.allclose(v, 0.0, atol=1e-12)
        assert np.allclose(acc, 0.0, atol=1e-9)
    assert np.allclose(q.sample(t0 - 1.0)[0], a) and np.allclose(q.sample(t0 + T + 1.0)[0], b)


@settings(max_examples=30, deadline=None)
@given(a=vec, b=vec, T=st.floats(0.5, 30.0), tau=st.floats(0.05, 0.95))
def test_derivatives_finite_differences(a, b, T, tau):
    q = Quintic(a, b, T)
    t, h = tau * T, 1e-5 * T
    _, v, acc = q.sample(t)
    assert np.allclose(v, (q.sample(t + h)[0] - q.sample(t - h)[0]) / (2 * h), atol=1e-6)
    assert np.allclose(acc, (q.sample(t + h)[1] - q.sample(t - h)[1]) / (2 * h), atol=1e-5)


@settings(max_examples=30, deadline=None)
@given(d=st.floats(0.01, 10.0), vmax=st.floats(0.01, 2.0), amax=st.floats(0.01, 2.0))
def test_duration_respects_limits(d, vmax, amax):
    T = quintic_duration(d, vmax, amax)
    q = Quintic(np.zeros(1), np.array([d]), T)
    ts = np.linspace(0.0, T, 2001)
    vs = np.array([q.sample(t)[1][0] for t in ts])
    accs = np.array([q.sample(t)[2][0] for t in ts])
    assert vs.max() <= vmax * (1 + 1e-9)
    assert np.abs(accs).max() <= amax * (1 + 1e-6)
    # and one of them is reached (the duration is the shortest)
    assert vs.max() >= vmax * 0.999 or np.abs(accs).max() >= amax * 0.999


def test_errors():
    with pytest.raises(InvalidParameter, match="duration"):
        Quintic(np.zeros(3), np.ones(3), 0.0)
    with pytest.raises(InvalidParameter, match="end"):
        Quintic(np.zeros(3), np.ones(2), 1.0)
    with pytest.raises(InvalidParameter, match="v_max"):
        quintic_duration(1.0, 0.0, 1.0)
