"""The compiled circuit kernels (plants/sim/circuit_kernels.py) against the Python reference
kernels of ``Circuit`` (plants/sim/circuit.py) on random states: the same arithmetic, so the
same numbers to rounding, on the diagonal (fast) and general layouts, with the thesis plant's
hoses, notches, backlash and counterbalance valves and the twin-cylinder boom."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import breaker
from breaker.model.resources import urdf_dir
from breaker.plants.sim import SimConfig, step_kernels
from breaker.plants.sim import circuit_kernels as kern
from breaker.plants.sim.circuit import Circuit

CASES = [("plants/thesis_boom", True), ("plants/thesis_boom", False), ("x88_540r", True), ("ql_twin", False)]


@pytest.fixture(scope="module", params=CASES, ids=[f"{n}-{'diag' if d else 'general'}" for n, d in CASES])
def pair(request: pytest.FixtureRequest) -> tuple[breaker.Boom, Circuit, Circuit, bool]:
    name, diagonal = request.param
    boom = breaker.Boom.from_urdf(urdf_dir() / f"{name}.urdf")
    cfg = SimConfig()
    return boom, Circuit(boom, boom.hydraulics, cfg, diagonal), Circuit(boom, boom.hydraulics, cfg, diagonal), diagonal


def _state(boom: breaker.Boom, circuit: Circuit, seed: int) -> dict[str, np.ndarray]:
    """A random state: spools and set-points over their travel, pressures from cavitation to
    beyond the relief setting, joints within limits, strokes at rest or moving fast, lash
    anywhere in (and at the ends of) the play, counterbalance openings in [0, 1]."""
    rng = np.random.default_rng(seed)
    m, n = circuit.m, boom.nq
    q = rng.uniform(boom.q_lower, boom.q_upper)
    qm = np.clip(q + rng.normal(0.0, 0.01, n), boom.q_lower, boom.q_upper)
    c0 = boom.strokes_closed_form(q)
    cm, jc = boom.strokes_and_jacobian(qm)
    v = rng.normal(0.0, 0.3, n) * rng.integers(0, 2, n)  # some joints at rest
    x = rng.uniform(-1.0, 1.0, m) * rng.integers(0, 2, m)  # some spools closed
    width = np.array(circuit.lash_width)
    lash = np.clip(rng.uniform(-1.5, 1.5, m) * width, -width, width)
    return {
        "q": q, "qm": qm, "v": v, "c0": c0, "cm": cm, "cd": jc @ v, "x": x,
        "p": rng.uniform(-0.05, 1.1, 2 * m) * circuit.pr, "u": rng.uniform(-1.0, 1.0, m) * rng.integers(0, 2, m),
        "xd": rng.normal(0.0, 20.0, m) * rng.integers(0, 2, m), "lash": lash,
        "cbv": rng.uniform(0.0, 1.0, m), "dv": rng.normal(0.0, 0.05, n), "dc": rng.normal(0.0, 1e-3, m),
        "dcd": rng.normal(0.0, 0.01, m),
        "ec": rng.normal(0.0, 1e-5, m),
    }


def _prime(circuit: Circuit, s: dict[str, np.ndarray]) -> None:
    circuit.W[:] = 0.0
    circuit.lash[:] = s["lash"]
    circuit.cbv_open[:] = s["cbv"]
    circuit.strokes[:] = s["c0"]
    circuit.tau[:] = 0.0
    circuit.armature[:] = 0.0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1))
def test_compiled_kernels_equal_the_python_reference(pair: tuple[breaker.Boom, Circuit, Circuit, bool], seed: int) -> None:
    boom, ref, com, diagonal = pair
    s = _state(boom, ref, seed)
    for circuit in (ref, com):
        _prime(circuit, s)
    pos, vel = (s["qm"], s["v"]) if diagonal else (s["cm"], s["cd"])
    ref.forces(s["x"].tolist(), s["p"].tolist(), pos.tolist(), vel.tolist(), s["c0"].tolist())
    kern.forces(com.K, com.R, com.W, s["x"].copy(), s["p"].copy(), pos.copy(), vel.copy(), s["c0"].copy(), com.tau, com.armature, diagonal)
    rows = kern.W_FREE + 1  # outputs and state (the rest is scratch the reference keeps locally)
    np.testing.assert_allclose(com.W[:rows], ref.W[:rows], rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(com.tau, ref.tau, rtol=1e-12, atol=1e-9 * (1.0 + np.abs(ref.tau).max()))
    np.testing.assert_allclose(com.armature, ref.armature, rtol=1e-12)
    np.testing.assert_allclose(com.pump, ref.pump, rtol=1e-12, atol=1e-300)  # the thermal model's pump figures
    # settle: the velocity change, the exact stroke change and the correction the pressures missed
    if diagonal:
        a, b, d = s["dv"], s["q"] + 0.0025 * (s["v"] + 0.5 * s["dv"]), s["v"]
    else:
        a, b, d = s["dcd"], s["dc"], s["ec"]
    pl, xl, xdl = s["p"].tolist(), s["x"].tolist(), s["xd"].tolist()
    ref.settle(pl, xl, xdl, s["u"].tolist(), a.tolist(), b.tolist(), d.tolist())
    p, x, xd = s["p"].copy(), s["x"].copy(), s["xd"].copy()
    kern.settle(com.K, com.R, com.W, p, x, xd, s["u"].copy(), a.copy(), b.copy(), d.copy(), diagonal)
    np.testing.assert_allclose(p, pl, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(x, xl, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(xd, xdl, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(com.strokes, ref.strokes, rtol=1e-14)


def test_the_fast_step_kernels_equal_the_python_verlet_step() -> None:
    """``fast_forces``/``fast_settle`` on the state buffer: the half-step position, the Verlet
    update and the circuit kernels in the order the fast integrator documents."""
    boom = breaker.Boom.from_urdf(urdf_dir() / "plants" / "thesis_boom.urdf")
    ref, com = (Circuit(boom, boom.hydraulics, SimConfig(), True) for _ in range(2))
    n, m, h = boom.nq, ref.m, ref.h
    for seed in range(20):
        s = _state(boom, ref, seed)
        for circuit in (ref, com):
            _prime(circuit, s)
        z = np.concatenate([s["q"], s["v"], s["p"], s["x"], s["xd"], s["u"]])
        qm, arm = np.zeros(n), np.zeros(n)
        step_kernels.fast_forces(com.K, com.R, com.W, z, qm, com.tau, arm)
        qm_ref = s["q"] + (0.5 * h) * s["v"]
        ref.forces(s["x"].tolist(), s["p"].tolist(), qm_ref.tolist(), s["v"].tolist(), s["v"].tolist())
        np.testing.assert_array_equal(qm, qm_ref)
        np.testing.assert_allclose(com.tau, ref.tau, rtol=1e-12, atol=1e-9 * (1.0 + np.abs(ref.tau).max()))
        np.testing.assert_allclose(arm, ref.armature, rtol=1e-12)
        acc = np.random.default_rng(seed).normal(0.0, 1.0, n)
        step_kernels.fast_settle(com.K, com.R, com.W, z, acc, np.zeros(2 * n))
        dv = h * acc
        q_new = s["q"] + h * (s["v"] + 0.5 * dv)
        pl, xl, xdl = s["p"].tolist(), s["x"].tolist(), s["xd"].tolist()
        ref.settle(pl, xl, xdl, s["u"].tolist(), dv.tolist(), q_new.tolist(), s["v"].tolist())
        np.testing.assert_allclose(z[:n], q_new, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(z[n : 2 * n], s["v"] + dv, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(z[2 * n : 2 * n + 2 * m], pl, rtol=1e-12, atol=1e-6)
        np.testing.assert_allclose(z[2 * n + 2 * m : 2 * n + 4 * m], xl + xdl, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["ql_twin", "x88_540r"])
def test_the_general_steps_inline_stroke_map_equals_the_models(name: str) -> None:
    """The general step with its compiled stroke map (law of cosines, gears, four-bars) against
    the same step on the model's own stroke map (``Boom.strokes_and_jacobian``): one moving run."""
    from breaker.plants.sim import Simulator
    from breaker.signals import Command

    boom = breaker.load_boom(name)
    sims = [Simulator(boom, SimConfig(fast_path=False), seed=3) for _ in range(2)]
    sims[1]._integrator._inline = False  # type: ignore[union-attr]
    assert sims[0]._integrator._inline  # type: ignore[union-attr]
    u = np.resize([0.5, -0.4, 0.3, -0.6, 0.2], len(boom.actuators))
    for sim in sims:
        for k in range(60):
            sim.write(Command(u * np.cos(0.1 * k), enable=True))
            sim.advance()
    a, b = (sim.truth for sim in sims)
    assert float(np.abs(a.q - boom.neutral()).max()) > 0.01  # it moved
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.p1, b.p1, rtol=1e-9, atol=1.0)
    np.testing.assert_allclose(a.p2, b.p2, rtol=1e-9, atol=1.0)
