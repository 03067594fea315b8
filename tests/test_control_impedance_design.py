"""The Z impedance designed against the position loop and the rock's stiffness range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from breaker.cli.run import boom_and_site
from breaker.control.filtered_p import gains_from_boom
from breaker.control.impedance import TargetImpedance
from breaker.control.impedance_design import ImpedanceRules, coupled_damping, design_impedance
from breaker.control.sequence.assembly import assemble
from breaker.control.sequence.config import SequenceConfig
from breaker.control.stability import (
    Environment,
    InnerLoop,
    coupled_poles,
    damping_ratio,
    task_gain,
)
from breaker.errors import InvalidParameter
from breaker.model import boom_names, load_boom

INNER = InnerLoop(1.8, 0.27, 7.0e-7, 0.032)
ROCK = 3.0e7


def _state_matrix(z: TargetImpedance, inner: InnerLoop, k_e: float) -> tuple[np.ndarray, np.ndarray]:
    """The coupled system from its physics, state (x_r, x_r', y, v, F_f), input the force
    reference F_d: admittance ``m x_r'' + b x_r' + k_d x_r = F_f + F_d``, filter
    ``T_f F_f' = F - F_f``, loop ``y' = v``, ``tau v' + v = K (x_r - x)``, tool ``x = y + c_h F``,
    rock ``F = -k_e x`` (so ``x = y / (1 + c_h k_e)``)."""
    m, b, k = z.mass, z.damping, z.stiffness
    gain, tau, c, tf = inner.gain, inner.tau, inner.compliance, inner.force_lag
    sx = 1.0 / (1.0 + c * k_e)  # x = sx y
    a = np.zeros((5, 5))
    a[0, 1] = 1.0
    a[1] = [-k / m, -b / m, 0.0, 0.0, 1.0 / m]
    a[2, 3] = 1.0
    a[3] = [gain / tau, 0.0, -gain * sx / tau, -1.0 / tau, 0.0]
    a[4] = [0.0, 0.0, -k_e * sx / tf, 0.0, -1.0 / tf]
    return a, np.array([0.0, 1.0 / m, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("k_e", [1.0e7, 3.0e7, 6.0e7])
def test_coupled_poles_match_the_expanded_polynomial_and_the_state_space(k_e: float) -> None:
    z = TargetImpedance(4.0e4, 3.0e5, 1.0e6)
    poles = np.sort_complex(coupled_poles(z, Environment(0.0, 0.0, k_e), INNER))
    # the module docstring's polynomial, expanded here with numpy's own products (highest first)
    g = np.poly1d([INNER.tau, 1.0, INNER.gain])
    s_p = np.poly1d([INNER.tau, 1.0, 0.0])
    zt = np.poly1d([z.mass, z.damping, z.stiffness])
    lag = np.poly1d([INNER.force_lag, 1.0])
    char = g * zt * lag + k_e * (INNER.gain + INNER.compliance * s_p * zt * lag)
    np.testing.assert_allclose(poles, np.sort_complex(np.roots(char.coeffs)), rtol=1e-6)
    # the state space has one pole more (y itself, at the origin only without the rock)
    a, _ = _state_matrix(z, INNER, k_e)
    np.testing.assert_allclose(poles, np.sort_complex(np.linalg.eigvals(a)), rtol=1e-6)


def test_designed_step_settles_at_the_static_force_and_decays_as_the_poles_say() -> None:
    d = design_impedance(INNER, 1.0e6, ROCK, 0.01)
    for k_e in (d.rock[0], d.rock[-1]):
        a, bvec = _state_matrix(d.impedance, INNER, k_e)
        dt, n = 1e-3, 20000
        x = np.zeros(5)
        sx = 1.0 / (1.0 + INNER.compliance * k_e)
        force = np.empty(n)
        f_d = 1.0e4
        u = bvec * f_d

        def f(state: np.ndarray, a: np.ndarray = a, u: np.ndarray = u) -> np.ndarray:
            return a @ state + u

        for i in range(n):  # RK4 of the step in the force reference
            k1 = f(x)
            k2 = f(x + 0.5 * dt * k1)
            k3 = f(x + 0.5 * dt * k2)
            k4 = f(x + dt * k3)
            x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            force[i] = -k_e * sx * x[2]
        # static: x_r = x, k_d x = F + F_d, F = -k_e x  ->  F = -F_d k_e / (k_d + k_e)
        final = -f_d * k_e / (d.impedance.stiffness + k_e)
        assert force[-1] == pytest.approx(final, rel=1e-3)
        err = np.abs(force - final)
        # the error's envelope decays at least at the slowest pole's rate (a margin for the residues)
        t = dt * np.arange(1, n + 1)
        late = t > 3.0 / d.slowest_decay
        assert np.all(err[late] <= 3.0 * abs(final) * np.exp(-0.9 * d.slowest_decay * t[late]) + 1e-6 * abs(final))
        # a well-damped step: overshoot below the second-order bound at the designed damping, doubled
        over = max(0.0, float(np.max(-force)) / abs(final) - 1.0)
        assert over <= 2.0 * math.exp(-math.pi * d.damping_ratio / math.sqrt(1.0 - min(d.damping_ratio, 0.99) ** 2)) + 0.02


def test_the_design_is_bounded_by_the_stiff_rock_force_loop() -> None:
    d = design_impedance(INNER, 1.0e6, ROCK, 0.01)
    assert d.damping_ratio <= d.bound + 0.02
    raised = design_impedance(INNER, 1.0e6, ROCK, 0.01, rules=ImpedanceRules(raise_stiffness=True, damping_ratio=0.6))
    assert raised.damping_ratio >= 0.6
    assert raised.impedance.stiffness > 1.0e6
    # the closed form's bound grows as sqrt(k_d): the stiffer target is needed for it
    assert raised.bound == pytest.approx(d.bound * math.sqrt(raised.impedance.stiffness / 1.0e6))


def test_damping_ratio_of_known_poles() -> None:
    zeta = 0.3
    p = np.array([complex(-zeta, math.sqrt(1 - zeta**2)), complex(-zeta, -math.sqrt(1 - zeta**2)), -5.0])
    assert damping_ratio(p) == pytest.approx(zeta)
    assert damping_ratio(np.array([0.1, -1.0])) < 0.0


def test_rules_are_validated() -> None:
    for kw in ({"damping_ratio": 0.0}, {"stiffness_range": (2.0, 3.0)}, {"max_frequency_dt": 2.0}, {"samples": 1}):
        with pytest.raises(InvalidParameter):
            ImpedanceRules(**kw)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameter):
        design_impedance(INNER, -1.0, ROCK, 0.01)
    with pytest.raises(InvalidParameter):
        InnerLoop(1.0, 0.2, 0.0, -0.1)


@pytest.mark.parametrize("name", boom_names())
def test_every_boom_z_gain_and_designed_impedance(name: str) -> None:
    boom = load_boom(name)
    gains = gains_from_boom(boom)
    q = 0.5 * (boom.q_lower + boom.q_upper)
    s = boom.state(q)
    # equal gains give that gain on every axis
    for axis in range(3):
        assert task_gain(s.J_task, s.J_c, [1.7] * len(boom.actuators), axis) == pytest.approx(1.7, rel=1e-9)
    # the slew does not move Z: its gain does not change the Z loop
    k = np.array(gains.gain, float)
    slew = [i for i, a in enumerate(boom.actuators) if "slew" in a.name]
    if slew:
        k2 = k.copy()
        k2[slew] *= 3.0
        assert task_gain(s.J_task, s.J_c, k2, 2) == pytest.approx(task_gain(s.J_task, s.J_c, k, 2), rel=1e-6, abs=1e-9)
    cfg = SequenceConfig(impedance_design=ImpedanceRules())
    b, st = boom_and_site(name, None)
    parts = assemble(b, st, cfg)
    rock = cfg.environment_stiffness * np.geomspace(*ImpedanceRules().stiffness_range, 9)
    ref = TargetImpedance.design(
        cfg.impedance_stiffness, cfg.impedance_frequency, cfg.impedance_damping_ratio,
        1.0 / (1.0 / cfg.environment_stiffness + parts.tool_compliance_z),
    )
    designed, _ = coupled_damping(parts.impedance_z, parts.inner_loop, rock)
    before, _ = coupled_damping(ref, parts.inner_loop, rock)
    assert designed >= before - 1e-9
    assert designed > 0.0


def test_tune_prints_the_z_loop_and_both_impedances(capsys: pytest.CaptureFixture[str]) -> None:
    from breaker.cli import main

    main(["tune", "pc_pedestal"])
    out = capsys.readouterr().out
    lines = {ln.split(":")[0].strip(): ln for ln in out.splitlines() if "damping ratio >=" in ln}
    assert {"configured", "designed", "designed, k_d raised"} <= set(lines)

    def zeta(line: str) -> float:
        return float(line.split("damping ratio >=")[1].split()[0].rstrip(","))

    assert zeta(lines["designed"]) >= zeta(lines["configured"])
    assert zeta(lines["designed, k_d raised"]) >= zeta(lines["designed"])
