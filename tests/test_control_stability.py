"""Coupled stability: against the Routh-Hurwitz criterion and the thesis' characteristic equation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.control.errors import InvalidParameter, UnstableImpedance
from breaker.control.impedance import TargetImpedance
from breaker.control.stability import (
    Environment,
    InnerLoop,
    check_stable,
    coupled_poles,
    realised_admittance,
    worst_environment,
)

THESIS = TargetImpedance.design(1e6, 4 * math.pi, 1.5)


def _routh_hurwitz_quartic(a4, a3, a2, a1, a0):
    if min(a4, a3, a2, a1, a0) <= 0:
        return False
    return a3 * a2 > a4 * a1 and a3 * a2 * a1 > a4 * a1 * a1 + a3 * a3 * a0


@settings(max_examples=60, deadline=None)
@given(
    k=st.floats(1e4, 1e7),
    w=st.floats(0.5, 20.0),
    zeta=st.floats(0.5, 3.0),
    K=st.floats(0.2, 5.0),
    tau=st.floats(0.05, 0.5),
    ke=st.floats(0.0, 1e9),
)
def test_spring_coupling_matches_routh_hurwitz(k, w, zeta, K, tau, ke):
    imp = TargetImpedance.design(k, w, zeta)
    inner = InnerLoop(K, tau)
    poles = coupled_poles(imp, Environment(stiffness=ke), inner)
    m, b = imp.mass, imp.damping
    # (tau s^2 + s + K)(m s^2 + b s + k) + ke K, expanded by hand
    coeffs = (tau * m, tau * b + m, tau * k + b + K * m, k + K * b, K * k + ke * K)
    rh = _routh_hurwitz_quartic(*coeffs)
    margin = np.max(np.real(poles))
    if abs(margin) > 1e-6 * max(1.0, np.max(np.abs(poles))):
        assert (margin < 0) == rh


def test_ideal_coupling_is_the_thesis_polynomial():
    env = Environment(mass=0.0, damping=1e4, stiffness=5e7)
    poles = coupled_poles(THESIS, env)
    ref = np.roots([THESIS.mass, THESIS.damping + 1e4, THESIS.stiffness + 5e7])
    assert np.allclose(sorted(poles, key=lambda p: p.imag), sorted(ref, key=lambda p: p.imag))


def test_worst_environment_ideal_is_passive_and_inner_loop_limits_springs():
    assert worst_environment(THESIS).passive
    inner = InnerLoop(0.7, 0.2228)
    res = worst_environment(THESIS, inner)
    assert res.stable_masses and not res.stable_springs
    # the limit lies where Routh-Hurwitz flips
    m, b, k, K, tau = THESIS.mass, THESIS.damping, THESIS.stiffness, 0.7, 0.2228

    def rh(ke):
        return _routh_hurwitz_quartic(tau * m, tau * b + m, tau * k + b + K * m, k + K * b, K * k + ke * K)

    assert rh(res.max_stable_stiffness)
    assert not rh(res.max_stable_stiffness * 1.2)


def test_realised_admittance_ideal_and_dc():
    num, den = realised_admittance(THESIS)
    assert np.allclose(num, [1.0]) and np.allclose(den, [THESIS.mass, THESIS.damping, THESIS.stiffness])
    num, den = realised_admittance(THESIS, InnerLoop(1.0, 0.2, compliance=2e-7))
    # at DC, G_P = 1 and S_P = 0: the target admittance
    assert np.polyval(num, 0.0) / np.polyval(den, 0.0) == pytest.approx(1.0 / THESIS.stiffness)
    # at high frequency the plant's compliance is what remains
    s = 1e4j
    y = np.polyval(num, s) / np.polyval(den, s)
    assert abs(y) == pytest.approx(2e-7, rel=1e-2)


def test_refuses_unstable_configuration():
    inner = InnerLoop(0.7, 0.2228)
    with pytest.raises(UnstableImpedance, match="k_e=5e\\+07"):
        check_stable(THESIS, Environment(stiffness=5e7), inner)
    soft = TargetImpedance.design(1e6, 0.5, 1.5, env_stiffness=5e7)
    poles = check_stable(soft, Environment(stiffness=5e7), inner)
    assert np.all(poles.real < 0)


def test_environment_must_be_passive():
    with pytest.raises(InvalidParameter, match="stiffness"):
        Environment(stiffness=-1.0)
