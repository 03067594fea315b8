"""Target impedance: thesis 3.2.2 numbers, Tustin against the hand-derived bilinear transform."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from breaker.control.impedance import ImpedanceFilter, TargetImpedance
from breaker.errors import InvalidParameter

THESIS = TargetImpedance.design(stiffness=1e6, natural_frequency=2 * 2 * math.pi, damping_ratio=1.5)


def test_thesis_design_numbers():
    assert THESIS.mass == pytest.approx(6333, rel=1e-3)
    assert THESIS.damping == pytest.approx(2.387e5, rel=1e-3)
    assert THESIS.stiffness == 1e6


def test_thesis_tustin_at_20ms():
    d = THESIS.discretize(0.02)
    assert np.allclose(np.array(d.num) / 1.134e-8, [1.0, 2.0, 1.0], rtol=2e-3)
    assert np.allclose(d.den, [1.0, -1.413, 0.4587], atol=6e-4)


def test_settling_time_from_step_response():
    # reference-boom.md: the thesis' 0.85 s is the 2 % settling time of this filter
    assert THESIS.settling_time(0.02) == pytest.approx(0.85, abs=0.01)
    # and it is not 4.6 / (zeta w)
    assert THESIS.settling_time(0.01) > 4.6 / (1.5 * 4 * math.pi) + 0.2


@settings(max_examples=30, deadline=None)
@given(
    k=st.floats(1e4, 1e8),
    w=st.floats(0.5, 30.0),
    zeta=st.floats(0.3, 3.0),
    dt=st.floats(0.001, 0.05),
)
def test_tustin_matches_bilinear_substitution(k, w, zeta, dt):
    imp = TargetImpedance.design(k, w, zeta)
    assert imp.natural_frequency == pytest.approx(w, rel=1e-9)
    assert imp.damping_ratio == pytest.approx(zeta, rel=1e-9)
    d = imp.discretize(dt)
    # hand substitution s = (2/T)(z-1)/(z+1): m c^2 (z-1)^2 + b c (z^2-1) + k (z+1)^2, c = 2/T
    c = 2.0 / dt
    m, b = imp.mass, imp.damping
    den = np.array([m * c * c + b * c + k, -2 * m * c * c + 2 * k, m * c * c - b * c + k])
    num = np.array([1.0, 2.0, 1.0]) / den[0]
    assert np.allclose(d.num, num, rtol=1e-6)
    assert np.allclose(d.den, den / den[0], rtol=1e-6, atol=1e-12)


def test_filter_steady_state_and_step_matches_scipy():
    dt = 0.01
    f = ImpedanceFilter([None, None, THESIS], dt)
    d = THESIS.discretize(dt)
    u = np.full(300, 2e4)
    ref = signal.lfilter(d.num, d.den, u)
    out = np.array([f.step(np.array([1e5, 1e5, ui]))[2] for ui in u])
    assert np.allclose(out, ref, rtol=1e-9, atol=1e-15)
    assert out[-1] == pytest.approx(2e4 / 1e6, rel=1e-3)
    assert f.output[0] == 0.0 and f.output[1] == 0.0  # stiff axes never move


def test_reset_to_steady_output():
    f = ImpedanceFilter([None, None, THESIS], 0.01)
    f.reset(np.array([0.0, 0.0, 0.03]))
    for _ in range(50):
        y = f.step(np.array([0.0, 0.0, 0.03 * THESIS.stiffness]))
    assert y[2] == pytest.approx(0.03, rel=1e-7)


def test_bad_parameters_named():
    with pytest.raises(InvalidParameter, match="natural_frequency"):
        TargetImpedance.design(1e6, 0.0, 1.0)
    with pytest.raises(InvalidParameter, match="stiffness"):
        TargetImpedance(1.0, 1.0, -1.0)
    with pytest.raises(InvalidParameter, match="env_damping"):
        TargetImpedance.design(1e6, 10.0, 0.1, env_damping=1e9)
