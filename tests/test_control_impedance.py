"""Target impedance: thesis 3.2.2 numbers, Tustin against the hand-derived bilinear transform."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from breaker.control.impedance import (
    ImpedanceFilter,
    TargetImpedance,
    integral_admittance,
    integral_coupled_poles,
)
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


# ---------------------------------------------------------------- integral action on the force error
# The x88_540r sequence's design (k_d 1e6 N/m, 4 rad/s coupled with 2e6 N/m, zeta 1)
DESIGN = TargetImpedance.design(1e6, 4.0, 1.0, env_stiffness=2e6)


@settings(max_examples=25, deadline=None)
@given(ratio=st.floats(0.01, 0.95), dt=st.floats(0.001, 0.02), seed=st.integers(0, 2**31))
def test_integral_filter_is_the_tustin_of_its_transfer_function(ratio, dt, seed):
    """The integrator and the admittance in cascade are the bilinear transform of
    ``(1 + w_i / s) / (m s^2 + b s + k)``, by hand substitution ``s = (2/T)(z-1)/(z+1)`` into the
    whole third-order function (scipy's state-space route loses 1e-7 of the integrator's pole)."""
    wi = ratio * DESIGN.damping / DESIGN.mass
    f = ImpedanceFilter([None, None, DESIGN], dt, integral=[0.0, 0.0, wi])
    num, den = integral_admittance(DESIGN, wi)
    n = len(den) - 1
    c = 2.0 / dt

    def substitute(p: np.ndarray) -> np.ndarray:  # highest power first, padded to degree n
        p = np.concatenate((np.zeros(n + 1 - len(p)), p))[::-1]
        out = np.zeros(n + 1)
        for k, a in enumerate(p):
            out = np.polyadd(out, a * c**k * np.polymul(np.poly([1.0] * k), np.poly([-1.0] * (n - k))))
        return out

    numd, dend = substitute(num), substitute(den)
    # the same function as two well-conditioned sections, each substituted by hand: the
    # integrator (1 + w_i / s) -> ((1 + h) z + (h - 1)) / (z - 1), h = w_i T / 2, and the
    # admittance (as in test_tustin_matches_bilinear_substitution)
    h = wi * dt / 2.0
    m, b, k = DESIGN.mass, DESIGN.damping, DESIGN.stiffness
    a_den = np.array([m * c * c + b * c + k, -2 * m * c * c + 2 * k, m * c * c - b * c + k])
    i_num, i_den = np.array([1.0 + h, h - 1.0]) * c, np.array([1.0, -1.0]) * c
    a_num = np.array([1.0, 2.0, 1.0])
    assert np.allclose(np.polymul(i_num, a_num), numd, rtol=1e-9, atol=1e-12 * np.max(np.abs(numd)))
    assert np.allclose(np.polymul(i_den, a_den), dend, rtol=1e-9, atol=1e-12 * np.max(np.abs(dend)))
    u = np.random.default_rng(seed).normal(0.0, 1e4, 200)
    ref = signal.lfilter(a_num / a_den[0], a_den / a_den[0], signal.lfilter(i_num / i_den[0], i_den / i_den[0], u))
    out = np.array([f.step(np.array([0.0, 0.0, ui]), integrate=True)[2] for ui in u])
    # the filter's admittance section comes from scipy's cont2discrete, whose numerator is off the
    # exact (z + 1)^2 by up to 1e-5 relative at 2 ms; a wrong integrator would be off by O(1)
    assert np.max(np.abs(out - ref)) <= 5e-4 * np.max(np.abs(ref))


def _closed_loop(f: ImpedanceFilter, k_e: float, f_ref: float, e_pos: float, n: int, integrate: bool = True) -> np.ndarray:
    """A synthetic plant: an ideal position loop that leaves ``e_pos`` (m, the tool stays that far
    above its reference, as a spool held in the valve overlap does) against a spring rock ``k_e``
    (N/m) met at the nominal. The true force is known: ``F = k_e (-(x_mod + e_pos))``."""
    forces = np.empty(n)
    x_mod = 0.0
    for i in range(n):
        force = max(-k_e * (x_mod + e_pos), 0.0)
        forces[i] = force
        x_mod = float(f.step(np.array([0.0, 0.0, force - f_ref]), integrate)[2])
    return forces


@settings(max_examples=20, deadline=None)
@given(k_e=st.floats(2e5, 1e7), e_pos=st.floats(0.0, 0.01), ratio=st.floats(0.1, 0.5))
def test_integral_steady_state_is_the_reference_for_any_rock_and_position_error(k_e, e_pos, ratio):
    """Closed form of the plain admittance: ``F = k_e (F_ref / k_d - e_pos) / (1 + k_e / k_d)``
    (short of the reference); with the integral the steady state is ``F_ref`` exactly. ``k_e``
    spans the springs the tool meets: rock in series with the oil columns (under 1 / C_zz, 2e6
    N/m on x88_540r) and ten times more."""
    f_ref = 3.5e4
    dt = 0.01
    wi = ratio * DESIGN.damping / DESIGN.mass
    plain = ImpedanceFilter([None, None, DESIGN], dt)
    k = DESIGN.stiffness
    expected = max(k_e * (f_ref / k - e_pos) / (1.0 + k_e / k), 0.0)
    # the plain loop's slowest pole sets how long it takes
    slow = min(-np.real(np.roots([DESIGN.mass, DESIGN.damping, k + k_e])))
    n = int(12.0 / slow / dt) + 200
    assert _closed_loop(plain, k_e, f_ref, e_pos, n)[-1] == pytest.approx(expected, rel=1e-3, abs=1.0)
    pi = ImpedanceFilter([None, None, DESIGN], dt, integral=[0.0, 0.0, wi])
    poles = integral_coupled_poles(DESIGN, wi, k_e)
    n = max(int(25.0 / min(-np.real(poles)) / dt), 6000)  # the sampled loop settles slower on stiff rocks
    assert _closed_loop(pi, k_e, f_ref, e_pos, n)[-1] == pytest.approx(f_ref, rel=1e-3)


def test_integral_closed_loop_step_matches_the_continuous_transfer_function():
    """The force step of the loop closed around a spring against ``k_e A(s) / (1 + k_e A(s))``."""
    k_e, dt, f_ref = 2e6, 0.001, 1.0e4
    wi = 0.25 * DESIGN.damping / DESIGN.mass
    f = ImpedanceFilter([None, None, DESIGN], dt, integral=[0.0, 0.0, wi])
    x_mod, forces = 0.0, []
    for _ in range(6000):
        force = -k_e * x_mod  # no clipping: the linear loop
        forces.append(force)
        x_mod = float(f.step(np.array([0.0, 0.0, force - f_ref]), True)[2])
    num, den = integral_admittance(DESIGN, wi)
    # F = -k_e A (F - F_ref)  ->  F / F_ref = k_e A / (1 + k_e A)
    cl = signal.lti(k_e * num, np.polyadd(den, k_e * num))
    t = np.arange(6000) * dt
    _, y = signal.step(cl, T=t)
    # the discrete loop has one sample of delay (the force of this cycle moves the next x_mod)
    assert np.max(np.abs(np.asarray(forces)[1:] / f_ref - y[:-1])) < 0.02


@settings(max_examples=40, deadline=None)
@given(k_e=st.floats(1e3, 1e10), ratio=st.floats(0.01, 2.0))
def test_integral_stable_for_every_spring_exactly_below_b_over_m(k_e, ratio):
    """Routh on ``m s^3 + b s^2 + (k + k_e) s + k_e w_i``: stable iff ``b (k + k_e) > m k_e w_i``;
    for every spring exactly when ``w_i < b / m``."""
    wi = ratio * DESIGN.damping / DESIGN.mass
    stable = bool(np.all(np.real(integral_coupled_poles(DESIGN, wi, k_e)) < 0.0))
    m, b, k = DESIGN.mass, DESIGN.damping, DESIGN.stiffness
    if abs(b * (k + k_e) - m * k_e * wi) > 1e-6 * b * (k + k_e):
        assert stable == (b * (k + k_e) > m * k_e * wi)
    if ratio < 1.0:
        assert stable
    else:
        with pytest.raises(InvalidParameter, match="integral"):
            ImpedanceFilter([None, None, DESIGN], 0.01, integral=[0.0, 0.0, wi])


def test_integral_bounded_held_and_cleared():
    f = ImpedanceFilter([None, None, DESIGN], 0.01, integral=[0.0, 0.0, 2.0], integral_limit=500.0)
    for _ in range(200):
        f.step(np.array([0.0, 0.0, -1e4]), integrate=True)
    assert f.integral_state[2] == pytest.approx(-500.0)
    held = f.integral_state[2]
    for _ in range(50):
        f.step(np.array([0.0, 0.0, 3e4]), integrate=False)
    assert f.integral_state[2] == held
    f.reset()
    assert f.integral_state[2] == 0.0 and f.output[2] == 0.0
    with pytest.raises(InvalidParameter, match="integral"):
        ImpedanceFilter([None, None, DESIGN], 0.01, integral=[1.0, 0.0, 0.0])
    with pytest.raises(InvalidParameter, match="integral_limit"):
        ImpedanceFilter([None, None, DESIGN], 0.01, integral=[0.0, 0.0, 1.0], integral_limit=0.0)
