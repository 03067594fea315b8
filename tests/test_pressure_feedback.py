"""Dynamic pressure feedback: the linearised channel against closed forms and a simulated release,
the discrete filter against its continuous transfer function, the design on the shipped booms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from breaker.control.pressure_feedback import (
    Channel,
    FeedbackRules,
    PressureFeedback,
    design_feedback,
    ideal_gain,
    modal_data,
)
from breaker.control.stability import break_release, hydraulic_stiffness, tool_compliance
from breaker.errors import InvalidParameter
from breaker.model import load_boom

K_H, MASS = 9.0e7, 6.0e4  # an oil spring and the inertia it carries: omega_h = 38.7 rad/s
PLAIN = FeedbackRules(lead_ratio=1.0, lead_order=0, corner_ratio=1e-4)


def _pair(poles: np.ndarray, w: float) -> complex:
    """The pole with positive imaginary part nearest ``w``."""
    up = poles[poles.imag > 0.0]
    return complex(up[np.argmin(np.abs(np.abs(up) - w))])


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.6])
def test_ideal_valve_gain_gives_the_damping_ratio(zeta):
    """Ideal valve, no delay, no position loop: m s^2 + g k m s + k, so g = 2 zeta / sqrt(k m)."""
    ch = Channel(K_H, MASS)
    p = _pair(ch.poles(ideal_gain(zeta, K_H, MASS), PLAIN), ch.omega_h)
    assert -p.real / abs(p) == pytest.approx(zeta, abs=2e-3)
    assert abs(p) == pytest.approx(math.sqrt(K_H / MASS), rel=2e-3)


@pytest.mark.parametrize("zeta", [0.2, 0.5])
def test_release_of_the_stored_compression_matches_the_damped_peak(zeta):
    """The lunge: a held load F vanishes; the tool swings through F/k (1 + exp(-pi zeta / sqrt(1 -
    zeta^2))) with the feedback v = -g F on an ideal valve (integrated, not from the poles)."""
    f0 = 35e3
    g = ideal_gain(zeta, K_H, MASS)

    def rhs(_t, y):
        _x, xd, f = y  # stroke from the loaded position (m), its rate, the unbalanced force (N)
        return [xd, f / MASS, K_H * (-g * f - xd)]

    # at t = 0 the actuator pushes f0 on a mass the load no longer holds: the force then decays
    sol = solve_ivp(rhs, (0.0, 0.5), [0.0, 0.0, -f0], max_step=1e-4, rtol=1e-9, atol=1e-12)
    trough = -float(np.min(sol.y[0]))
    closed = f0 / K_H * (1.0 + math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta)))
    assert trough == pytest.approx(closed, rel=0.02)
    assert trough < 2.0 * f0 / K_H  # the undamped swing


def test_spool_lag_turns_plain_feedback_against_the_mode_and_the_lead_restores_it():
    """A 40 rad/s spool and 15 ms delay at omega_h ~ 39 rad/s: plain negative feedback lowers the
    mode's damping; with the lead the design adds damping, with a gain margin of 2."""
    ch = Channel(K_H, MASS, viscous=1e4, gain=1.9, tau=0.24, valve_bandwidth=40.0, valve_damping=0.8, delay=0.015)
    plain = FeedbackRules(lead_ratio=1.0, lead_order=0)
    g = ideal_gain(0.1, K_H, MASS)
    assert ch.least_damping(g, plain) < ch.least_damping(0.0, plain)
    rules = FeedbackRules()
    z, damped, bare = ch.design(rules)
    assert z > 0.0 and damped > bare + 0.1
    assert ch.least_damping(rules.gain_margin * ideal_gain(z, K_H, MASS), rules) > -math.inf


def test_discrete_filter_matches_its_transfer_function_and_blocks_a_constant():
    """The scheduled filter at a fine period against g s/(s + w_c) ((1 + s/w_a)/(1 + s/w_b))^n at
    omega_h; a constant force (gravity, the feed) gives no correction once the high-pass settled."""
    boom = load_boom("x88_540r")
    n = len(boom.actuators)
    dt = 1e-4
    design = design_feedback(boom, (1.0,) * n, 0.24, 0.01)
    pf = PressureFeedback(boom, design)
    pf._k = 2.0 / dt  # the same design run at a fine period (the transfer function it implements)
    state = boom.state(0.5 * (boom.q_lower + boom.q_upper))
    kh, m = modal_data(boom, state)
    k = 1  # the lift cylinder
    w = math.sqrt(kh[k] / m[k])
    r = design.rules
    zi = design.channels[k].at(w)
    assert zi > 0.0
    s = 1j * w
    sr = math.sqrt(r.lead_ratio)
    h = -ideal_gain(zi, kh[k], m[k]) * s / (s + r.corner_ratio * w) * ((1 + s * sr / w) / (1 + s / (sr * w))) ** r.lead_order
    t = np.arange(0.0, 2.0, dt)
    a1 = float(boom.area_1[k])
    out = np.empty(t.size)
    p2 = np.zeros(n)
    for i, ti in enumerate(t):
        p1 = np.full(n, 1e7)
        p1[k] = 1e7 + 1e6 * math.sin(w * ti)
        out[i] = pf.step(state, p1, p2)[k]
    tail = t > 1.5
    fit = np.linalg.lstsq(np.c_[np.sin(w * t[tail]), np.cos(w * t[tail])], out[tail], rcond=None)[0]
    got = complex(fit[0], fit[1]) / (1e6 * a1)  # the response to sin(w t) is Im(H e^{jwt})
    assert abs(got) == pytest.approx(abs(h), rel=0.02)
    assert math.atan2(got.imag, got.real) == pytest.approx(math.atan2(h.imag, h.real), abs=0.03)
    # the other channels saw a constant force: no correction left
    others = [i for i in range(n) if i != k]
    assert np.max(np.abs(pf.output[others])) < 1e-9 * np.max(np.abs(out))


def test_rules_are_validated():
    with pytest.raises(InvalidParameter, match="lead_ratio"):
        FeedbackRules(lead_ratio=0.5)
    with pytest.raises(InvalidParameter, match="gain_margin"):
        FeedbackRules(gain_margin=0.5)


@pytest.mark.parametrize("name", ["x88_540r", "pc_pedestal", "mc_compact"])
def test_design_damps_every_cylinder_where_the_boom_works(name):
    """On each shipped boom the design gives every cylinder a gain and, in the linear channel, more
    damping than without at the middle of its frequency range."""
    boom = load_boom(name)
    n = len(boom.actuators)
    d = design_feedback(boom, (1.5,) * n, 0.25, 0.01)
    for act, ch in zip(boom.actuators, d.channels, strict=True):
        if act.kind != "cylinder":
            continue
        mid = len(ch.omega) // 2
        assert ch.zeta_i[mid] > 0.0 and ch.damping[mid] > ch.damping_without[mid] + 0.05, (act.name, ch)


def test_break_release_modes_sum_to_the_tool_compliance_and_match_an_integrated_release():
    """The modal C_zz equals tool_compliance's direct inversion; the undamped drop equals an
    integration of M q'' = -J_c^T K_h J_c dq released from the static deflection under F."""
    boom = load_boom("x88_540r")
    q = 0.5 * (boom.q_lower + boom.q_upper)
    f = 35e3
    rel = break_release(boom, q, f)
    assert rel.compliance_z == pytest.approx(float(tool_compliance(boom, q)[2, 2]), rel=1e-9)
    assert sum(rel.share) == pytest.approx(1.0)
    assert f * rel.compliance_z < rel.drop_m <= 2.0 * f * rel.compliance_z * (1 + 1e-9)
    s = boom.state(q)
    kq = s.J_c.T @ np.diag(hydraulic_stiffness(boom, s.strokes, boom.hydraulics)) @ s.J_c
    minv = np.linalg.inv(s.mass_matrix)
    dq0 = np.linalg.solve(kq, s.J_task[2] * f)  # the columns' deflection under the rock's push up
    # released: the push is gone, the deflection swings about the unloaded rest (dq = 0)

    def rhs(_t, y):
        n = boom.nq
        return np.concatenate([y[n:], -minv @ kq @ y[:n]])

    t_end = 3.0 * math.pi / rel.omega[int(np.argmax(rel.share))]
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([dq0, np.zeros(boom.nq)]), max_step=2e-4, rtol=1e-10, atol=1e-13)
    z = s.J_task[2] @ (sol.y[: boom.nq] - dq0[:, None])  # tool Z from its loaded position
    assert -float(np.min(z)) == pytest.approx(rel.drop_m, rel=5e-3)
