"""Coupled stability: against the Routh-Hurwitz criterion and the thesis' characteristic equation."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.control.impedance import TargetImpedance
from breaker.control.stability import (
    Environment,
    InnerLoop,
    check_stable,
    coupled_poles,
    realised_admittance,
    worst_environment,
)
from breaker.errors import InvalidParameter, UnstableImpedance
from breaker.model import boom_names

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


@settings(max_examples=40, deadline=None)
@given(
    w=st.floats(0.5, 10.0),
    zeta=st.floats(0.5, 2.0),
    K=st.floats(0.3, 4.0),
    kh=st.floats(5e5, 1e7),
)
def test_rigid_contact_limit_matches_routh_hurwitz(w, zeta, K, kh):
    """Against a very stiff rock the coupled poles tend to the admittance's zeros:
    c_h s (tau s + 1)(m s^2 + b s + k) + K = 0, whose stability Routh-Hurwitz decides."""
    tau, c = 0.2228, 1.0 / kh
    imp = TargetImpedance.design(1e6, w, zeta, env_stiffness=kh)
    m, b, k = imp.mass, imp.damping, imp.stiffness
    rh = _routh_hurwitz_quartic(c * tau * m, c * (tau * b + m), c * (tau * k + b), c * k, K)
    poles = coupled_poles(imp, Environment(stiffness=1e13), InnerLoop(K, tau, compliance=c))
    margin = float(np.max(np.real(poles)))
    if abs(margin) > 1e-3:
        assert (margin < 0) == rh


def test_sequence_refuses_an_unstable_contact_loop():
    from breaker.control.filtered_p import FilteredPGains
    from breaker.control.sequence import BreakingSequence, SequenceConfig
    from breaker.model import load_boom
    from breaker.model.site import default_site

    boom, site = load_boom("x88_540r"), default_site("x88_540r")
    BreakingSequence(boom, site)  # the defaults are stable
    with pytest.raises(UnstableImpedance, match="right half-plane"):
        # four times thesis Table 4.1's gains (the URDF's designed gains take precedence over gain_scale)
        stiff = FilteredPGains((2.0, 2.8, 2.8, 2.4), (0.2228,) * 4)
        BreakingSequence(boom, site, config=SequenceConfig(gains=stiff, impedance_frequency=2.0))


def test_tool_compliance_against_the_simulator():
    """Static deflection of the boom with closed valves under a tool force (simulator, an
    independent engine) against the oil-column compliance J_x J_c^-1 diag(1/k_h) J_c^-T J_x^T."""
    from breaker.control.stability import tool_compliance
    from breaker.model import load_boom
    from breaker.model.site import default_site
    from breaker.plants.sim import SimConfig, Simulator
    from breaker.signals import Command

    for name in boom_names():
        boom, site = load_boom(name), default_site(name)
        q = np.array(site.standby_q)
        # both chambers pre-loaded, so that neither reaches tank pressure (the anti-cavitation
        # valves would feed it) and the oil columns act as linear springs
        cfg = SimConfig(friction=False, leakage=False, ideal_sensors=True, hold_low_pressure=60e5)
        with Simulator(boom, cfg, q0=q) as sim:
            force = np.array([0.0, 0.0, 2e4])
            sim.set_tool_force(force)
            hold = Command(np.zeros(len(boom.actuators)))
            z0 = sim.truth.tool_position.copy()
            track = []
            for _ in range(300):
                sim.write(hold)
                sim.advance()
                track.append(sim.truth.tool_position.copy())
        # undamped oscillation about the new equilibrium: its mean is the static deflection
        mean = np.mean(track[100:], axis=0) - z0
        c = tool_compliance(boom, q)
        assert mean[2] == pytest.approx(c[2, 2] * force[2], rel=0.05)


def test_break_release_swing_against_the_simulator():
    """The undamped tool swing of :func:`break_release`, all three axes (the modal sum), against
    the simulator (an independent engine: its own chambers, valves closed, no friction) when the
    same vertical force steps onto the tool: a step on and a release are mirror images."""
    import math

    from breaker.control.stability import break_release, tool_compliance
    from breaker.model import load_boom
    from breaker.model.site import default_site
    from breaker.plants.sim import SimConfig, Simulator
    from breaker.signals import Command

    for name in boom_names():
        boom, site = load_boom(name), default_site(name)
        q = np.array(site.standby_q)
        force = 2e4
        release = break_release(boom, q, force)
        # beyond the static deflection's length (the columns overshoot it), which may point sideways
        static = tool_compliance(boom, q)[:3, 2] * force
        assert release.swing_m > float(np.linalg.norm(static)) > 0.0
        cfg = SimConfig(friction=False, leakage=False, ideal_sensors=True, hold_low_pressure=60e5)
        dt = 0.0025
        with Simulator(boom, cfg, q0=q, control_period=dt) as sim:
            sim.set_tool_force(np.array([0.0, 0.0, force]))
            hold = Command(np.zeros(len(boom.actuators)))
            x0 = sim.truth.tool_position.copy()
            far = 0.0
            for _ in range(round(3.0 * math.pi / min(release.omega) / dt)):
                sim.write(hold)
                sim.advance()
                far = max(far, float(np.linalg.norm(sim.truth.tool_position - x0)))
        assert far == pytest.approx(release.swing_m, rel=0.1), (name, far, release.swing_m)


def _state_space_poles(imp, inner, ke):
    """Eigenvalues of the contact loop built from its differential equations, not from the
    transfer functions: valve-integrated position ``x_v`` (``x_v' = u + D F``), the filtered P
    (``tau u' + u = K (x_m - x)``, the admittance output ``x_m`` its reference), the admittance
    (``m x_m'' + b x_m' + k x_m = F_f``), the force low-pass (``T_f F_f' + F_f = F``), the tool
    ``x = x_v + c_h F`` on a spring ``F = -k_e x``."""
    m, b, k = imp.mass, imp.damping, imp.stiffness
    K, tau, c, d, tf = inner.gain, inner.tau, inner.compliance, inner.flow_damping, inner.force_lag
    # x = x_v / (1 + c k_e), F = -k_e x: both linear in x_v
    gx = 1.0 / (1.0 + c * ke)
    gf = -ke * gx
    # state: x_v, u, x_m, x_m', F_f
    a = np.zeros((5, 5))
    a[0, 0], a[0, 1] = d * gf, 1.0
    a[1, 0], a[1, 1], a[1, 2] = -K * gx / tau, -1.0 / tau, K / tau
    a[2, 3] = 1.0
    a[3, 2], a[3, 3], a[3, 4] = -k / m, -b / m, 1.0 / m
    a[4, 0], a[4, 4] = gf / tf, -1.0 / tf
    return np.linalg.eigvals(a)


@settings(max_examples=60, deadline=None)
@given(
    w=st.floats(1.0, 15.0),
    zeta=st.floats(0.3, 2.0),
    K=st.floats(0.3, 4.0),
    tau=st.floats(0.05, 0.4),
    kh=st.floats(3e6, 1e8),
    ke=st.floats(1e6, 1e8),
    d=st.floats(0.0, 1e-6),
    tf=st.floats(0.01, 0.1),
)
def test_flow_damping_matches_the_linearised_equations(w, zeta, K, tau, kh, ke, d, tf):
    """With the valves' flow-pressure damping the coupled poles are the eigenvalues of the
    contact loop's linearised equations (an independent derivation)."""
    imp = TargetImpedance.design(1e6, w, zeta, env_stiffness=1.0 / (1.0 / ke + 1.0 / kh))
    inner = InnerLoop(K, tau, compliance=1.0 / kh, force_lag=tf, flow_damping=d)
    poles = np.sort_complex(coupled_poles(imp, Environment(stiffness=ke), inner))
    ref = np.sort_complex(_state_space_poles(imp, inner, ke))
    assert poles.shape == ref.shape
    scale = max(1.0, float(np.max(np.abs(ref))))
    assert np.max(np.abs(poles - ref)) < 1e-6 * scale


def test_flow_damping_damps_the_contact_loop():
    """A loop on the edge of stability (the Z gain with the force filter's lag, no damping)
    gains damping from the valves' yield, monotonically over a range (energy drained by a
    damper in series with the oil columns), and the undamped model is the old one."""
    from breaker.control.stability import damping_ratio

    kh, ke = 1.0 / 3.3e-8, 3e7
    imp = TargetImpedance.design(1e6, 4.0, 1.0, env_stiffness=1.0 / (1.0 / ke + 1.0 / kh))
    base = InnerLoop(2.0, 0.2228, compliance=1.0 / kh, force_lag=1.0 / (2 * math.pi * 5.0))
    env = Environment(stiffness=ke)
    old = InnerLoop(base.gain, base.tau, base.compliance, base.force_lag)
    assert np.allclose(np.sort_complex(coupled_poles(imp, env, base)), np.sort_complex(coupled_poles(imp, env, old)))
    ratios = [damping_ratio(coupled_poles(imp, env, InnerLoop(2.0, 0.2228, 1.0 / kh, base.force_lag, d)))
              for d in (0.0, 1e-8, 3e-8, 1e-7)]
    assert all(b > a for a, b in itertools.pairwise(ratios))


def test_flow_damping_must_be_non_negative():
    with pytest.raises(InvalidParameter, match="flow_damping"):
        InnerLoop(1.0, 0.2, flow_damping=-1e-9)
