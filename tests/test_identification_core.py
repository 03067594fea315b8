"""Identification maths: regressor, base parameters, consistency, signal processing, synthetic runs.

References are independent of the identification code: Pinocchio's RNEA, the URDF's own
inertials and friction (the synthetic data are made from them with a Stribeck friction model
and sensor noise), finite differences and the triangle inequality.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import IdentificationError
from breaker.identification import (
    ExperimentLog,
    identify,
    perturbed_urdf,
    prepare,
    urdf_with_inertials,
)
from breaker.identification.barrier import solve_consistent
from breaker.identification.base_parameters import base_parameters
from breaker.identification.excitation import (
    ExcitationLimits,
    constraint_values,
    design_excitation,
)
from breaker.identification.physical import (
    from_log_cholesky,
    is_realisable,
    log_cholesky_jacobian,
    to_log_cholesky,
)
from breaker.identification.regressor import (
    friction_regressor,
    full_regressor,
    inertial_parameters,
    rigid_body_regressor,
    torque_difference_matrix,
)
from breaker.identification.synthetic import synthetic_log, true_torques
from breaker.model import Boom, boom_names
from breaker.model.hydraulics import read_hydraulics

BOOMS = list(boom_names())


@functools.cache
def boom(name: str) -> Boom:
    return breaker.load_boom(name)


@functools.cache
def base(name: str):  # type: ignore[no-untyped-def]
    return base_parameters(boom(name))


def _random_state(b: Boom, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(b.q_lower, b.q_upper)
    v = rng.uniform(-1, 1, b.nq) * b.v_max
    a = rng.uniform(-1, 1, b.nq)
    return q, v, a


@pytest.mark.parametrize("name", BOOMS)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_rigid_body_regressor_reproduces_rnea(name: str, seed: int) -> None:
    b = boom(name)
    q, v, a = _random_state(b, seed)
    y = rigid_body_regressor(b, q, v, a)[0]
    assert np.allclose(y @ inertial_parameters(b), b.rnea(q, v, a), atol=1e-6 * (1 + np.abs(b.rnea(q, v, a)).max()))


@pytest.mark.parametrize("name", BOOMS)
@pytest.mark.parametrize("directional", [False, True])
def test_friction_regressor_is_jc_transpose_of_friction_forces(name: str, directional: bool) -> None:
    b = boom(name)
    rng = np.random.default_rng(3)
    m = len(b.actuators)
    fc_p, fc_n, fv_p, fv_n = (rng.uniform(100, 5000, m) for _ in range(4))
    for seed in range(10):
        q, v, _ = _random_state(b, seed)
        jc = b.actuator_jacobian(q)
        c_dot = jc @ v
        if directional:
            f = np.where(c_dot > 0, fc_p + fv_p * c_dot, -fc_n + fv_n * c_dot)
            phi = np.stack([fc_p, fv_p, fc_n, fv_n], axis=1).ravel()
        else:
            f = fc_p * np.sign(c_dot) + fv_p * c_dot
            phi = np.stack([fc_p, fv_p], axis=1).ravel()
        y = friction_regressor(jc[None], c_dot[None], directional)[0]
        assert np.allclose(y @ phi, jc.T @ f)


@pytest.mark.parametrize("name", BOOMS)
def test_base_parameters_reproduce_the_full_regressor(name: str) -> None:
    b, bp = boom(name), base(name)
    assert 0 < bp.rank < bp.layout.size
    rng = np.random.default_rng(11)
    phi = rng.normal(size=bp.layout.size)
    qs, vs, as_ = zip(*(_random_state(b, 100 + k) for k in range(30)), strict=True)
    w = full_regressor(b, np.array(qs), np.array(vs), np.array(as_)).reshape(-1, bp.layout.size)
    assert np.allclose(w @ phi, bp.reduce(w) @ bp.base(phi), atol=1e-7 * np.abs(w @ phi).max())
    # the base columns are independent on fresh data
    sv = np.linalg.svd(bp.reduce(w), compute_uv=False)
    assert sv[-1] > 1e-9 * sv[0]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_log_cholesky_round_trip_jacobian_and_realisability(seed: int) -> None:
    rng = np.random.default_rng(seed)
    theta = rng.normal(size=10)
    phi = from_log_cholesky(theta)
    assert is_realisable(phi)
    assert np.allclose(to_log_cholesky(phi), theta, atol=1e-7)
    jac = log_cholesky_jacobian(theta)
    eps = 1e-6
    num = np.stack(
        [(from_log_cholesky(theta + eps * e) - from_log_cholesky(theta - eps * e)) / (2 * eps) for e in np.eye(10)],
        axis=1,
    )
    assert np.allclose(jac, num, atol=1e-5 * (1 + np.abs(num).max()))
    # realisable bodies satisfy the triangle inequality of their principal moments
    moments = np.linalg.eigvalsh(pin.Inertia.FromDynamicParameters(phi).inertia)
    assert moments[0] + moments[1] >= moments[2] - 1e-9 * moments[2]


def test_realisability_rejects_a_body_breaking_the_triangle_inequality() -> None:
    bad = pin.Inertia(10.0, np.zeros(3), np.diag([1.0, 1.0, 3.0]))
    assert not is_realisable(bad.toDynamicParameters())
    assert is_realisable(pin.Inertia(10.0, np.zeros(3), np.diag([1.0, 2.0, 2.5])).toDynamicParameters())


def test_barrier_solver_matches_least_squares_when_feasible_and_stays_feasible_otherwise() -> None:
    b = boom("mc_compact")
    phi = inertial_parameters(b)
    rng = np.random.default_rng(5)
    a = rng.normal(size=(60, 40)) * (1.0 / np.maximum(np.abs(phi), 1.0))
    x_true = np.concatenate([phi, [10.0]])
    a = np.hstack([a, rng.normal(size=(60, 1))])
    y = a @ x_true
    start = np.concatenate([phi * 1.3, [1.0]])
    scale = np.concatenate([np.maximum(np.abs(phi), 1.0), [10.0]])
    sol = solve_consistent(a, y, 40, start, 0.0 * phi, scale)
    assert np.allclose(sol, x_true, rtol=1e-4, atol=1e-4 * np.abs(x_true).max())
    # push the data towards an infeasible body: negative mass for the first body
    x_bad = x_true.copy()
    x_bad[0] = -50.0
    sol = solve_consistent(a, a @ x_bad, 40, start, 1e-3 * phi, scale)
    for k in range(4):
        assert is_realisable(sol[10 * k : 10 * k + 10])
    assert sol[40] > 0


def test_torque_difference_matrix_and_sparsity() -> None:
    b = boom("x88_540r")
    d = torque_difference_matrix(b)
    assert np.allclose(np.diag(d), 1.0) and np.allclose(np.tril(d, -1), 0.0)
    # the planar lift/tilt/breaker chain is differenced, the vertical slew is not
    assert d[0, 1] == 0.0 and d[1, 2] == -1.0 and d[2, 3] == -1.0
    qs, _, as_ = zip(*(_random_state(b, 200 + k) for k in range(20)), strict=True)
    w = rigid_body_regressor(b, np.array(qs), np.zeros((20, 4)), np.array(as_))
    wd = np.einsum("ij,tjp->tip", d, w)
    assert np.sum(np.abs(wd) < 1e-9) > np.sum(np.abs(w) < 1e-9)  # thesis: more zero elements


# ---------------------------------------------------------------- excitation
@functools.cache
def excitation(name: str):  # type: ignore[no-untyped-def]
    return design_excitation(boom(name), period=10.0, harmonics=5, points=40, maxiter=2, base=base(name))


@pytest.mark.parametrize("name", BOOMS)
def test_excitation_stays_inside_every_limit_and_starts_at_rest(name: str) -> None:
    b = boom(name)
    design = excitation(name)
    traj = design.trajectory
    limits = ExcitationLimits()
    t = np.linspace(0.0, traj.period, 2001)
    assert np.min(constraint_values(b, traj, limits, t)) >= -1e-6
    q = traj.position(t)
    assert np.all(q >= b.q_lower) and np.all(q <= b.q_upper)
    strokes = np.array([b.strokes(qk) for qk in q[::20]])
    assert np.all(strokes >= b.c_lower) and np.all(strokes <= b.c_upper)
    assert np.all(np.abs(traj.velocity(t)) <= b.v_max)
    assert min(b.tool_position(qk)[2] for qk in q[::20]) >= limits.clearance - 1e-9
    assert np.allclose(traj.velocity(np.array([0.0])), 0.0, atol=1e-9)
    assert np.allclose(traj.acceleration(np.array([0.0])), 0.0, atol=1e-9)
    # velocities and accelerations are the derivatives of the positions
    h = 1e-5
    assert np.allclose((traj.position(t + h) - traj.position(t - h)) / (2 * h), traj.velocity(t), atol=1e-6)
    assert np.allclose((traj.velocity(t + h) - traj.velocity(t - h)) / (2 * h), traj.acceleration(t), atol=1e-6)
    assert np.isfinite(design.condition_number) and design.violation == 0.0
    assert design.condition_number <= design.initial_condition_number * (1 + 1e-9)


def test_optimising_the_excitation_lowers_the_condition_number() -> None:
    b = boom("mc_compact")
    design = design_excitation(b, period=10.0, harmonics=5, points=30, maxiter=8, base=base("mc_compact"), seed=3)
    assert design.condition_number < 0.8 * design.initial_condition_number
    t = np.linspace(0.0, design.trajectory.period, 1500)
    assert np.min(constraint_values(b, design.trajectory, ExcitationLimits(), t)) >= -1e-6


# ---------------------------------------------------------------- synthetic identification
def _log(name: str, duration: float, seed: int = 0) -> ExperimentLog:
    traj = excitation(name).trajectory
    return synthetic_log(
        boom(name),
        lambda t: (traj.position(t), traj.velocity(t), traj.acceleration(t)),
        duration,
        pressure_noise=0.3e5,
        encoder_resolution=2 * np.pi / 2**16,
        seed=seed,
    )


# rs_sidetilt was a strict xfail (side-tilt gravity 9.7 % off) while the excitation's centre left
# the roll at +0.09 of +-0.30 rad; centred (excitation._center), its gravity is 0.7 % off
@pytest.mark.parametrize("name", BOOMS)
def test_identification_from_a_prior_off_by_20_percent(name: str) -> None:
    true = boom(name)
    prior, data = _data(name)
    result = identify(prior, data)
    # the written URDF loads and carries the identified gravity
    identified = Boom.from_xml(urdf_with_inertials(prior, result.bodies, result.friction))
    rng = np.random.default_rng(7)
    err = np.zeros(true.nq)
    err_prior = np.zeros(true.nq)
    peak = np.zeros(true.nq)
    for q in rng.uniform(true.q_lower, true.q_upper, (200, true.nq)):
        g = true.gravity(q)
        peak = np.maximum(peak, np.abs(g))
        err = np.maximum(err, np.abs(identified.gravity(q) - g))
        err_prior = np.maximum(err_prior, np.abs(prior.gravity(q) - g))
    moving = peak > 1.0  # the slew axis is vertical: no gravity torque
    assert np.all(err[moving] <= 0.02 * peak[moving]), err / np.maximum(peak, 1)
    assert np.any(err_prior[moving] > 0.1 * peak[moving])  # the prior really was wrong
    hyd = read_hydraulics(true.description)
    for est, act in zip(result.friction, hyd.actuators, strict=True):
        assert est.coulomb == pytest.approx(act.friction.coulomb, rel=0.10), est
        assert est.viscous == pytest.approx(act.friction.viscous, rel=0.10), est
    assert all(is_realisable(result.phi[10 * k : 10 * k + 10]) for k in range(true.nq))
    assert np.all(np.isfinite(result.beta_std)) and result.condition_number > 1.0
    assert "condition number" in result.summary()


@functools.cache
def _data(name: str):  # type: ignore[no-untyped-def]
    prior = Boom.from_xml(perturbed_urdf(boom(name), 1.2, 1.2))
    return prior, prepare(prior, _log(name, 240.0))


def test_torque_difference_form_identifies_the_same_model() -> None:
    name = "x88_540r"
    true = boom(name)
    prior, data = _data(name)
    plain = identify(prior, data)
    diff = identify(prior, data, torque_difference=True)
    assert diff.torque_difference and "torque-difference" in diff.summary()
    rng = np.random.default_rng(4)
    for q in rng.uniform(true.q_lower, true.q_upper, (50, true.nq)):
        g = true.gravity(q)
        scale = np.abs(g).max()
        assert np.abs(diff.gravity(prior, q) - g).max() <= 0.02 * scale
        assert np.abs(diff.gravity(prior, q) - plain.gravity(prior, q)).max() <= 0.01 * scale
    for a, b in zip(plain.friction, diff.friction, strict=True):
        assert b.coulomb == pytest.approx(a.coulomb, rel=0.05)


def test_identified_torques_match_the_true_ones_on_fresh_data() -> None:
    name = "mc_compact"
    true = boom(name)
    prior = Boom.from_xml(perturbed_urdf(true, 0.8, 1.2))
    result = identify(prior, prepare(prior, _log(name, 120.0, seed=1)))
    rng = np.random.default_rng(9)
    q = rng.uniform(true.q_lower, true.q_upper, (50, true.nq))
    v = rng.uniform(0.3, 1.0, (50, true.nq)) * true.v_max * rng.choice([-1, 1], (50, true.nq))
    a = rng.uniform(-0.2, 0.2, (50, true.nq))
    tau_true, _ = true_torques(true, q, v, a)
    tau_id = result.torques(prior, q, v, a)
    scale = np.abs(tau_true).max(axis=0)
    assert np.all(np.abs(tau_id - tau_true).max(axis=0) <= 0.05 * scale)


def test_gaps_and_faults_are_skipped_with_a_reason_and_a_bad_log_is_refused() -> None:
    name = "x88_540r"
    b = boom(name)
    log = _log(name, 60.0)
    keep = np.ones(len(log), bool)
    keep[2000:2030] = False  # a 0.3 s hole in the recording
    fault = log.fault.astype(object)
    fault[4000:4100] = "encoder 0x22 stale for 40 ms"
    cut = ExperimentLog(
        log.time[keep], log.q[keep], log.p1[keep], log.p2[keep], fault[keep], log.hammer_on[keep], log.boom
    )
    data = prepare(b, cut)
    text = " | ".join(data.skipped)
    assert "gap in the log" in text and "encoder 0x22 stale" in text
    assert len(data.segments) == 3
    t_fault = log.time[4000:4100]
    assert not np.any((data.time >= t_fault[0]) & (data.time <= t_fault[-1]))
    all_bad = ExperimentLog(log.time, log.q, log.p1, log.p2, np.full(len(log), "relief valve"), log.hammer_on)
    with pytest.raises(IdentificationError, match="relief valve"):
        prepare(b, all_bad)
    with pytest.raises(IdentificationError, match="pressure pairs"):
        prepare(boom("mc_compact"), ExperimentLog(log.time, log.q[:, :3], log.p1, log.p2, log.fault, log.hammer_on))


def test_log_save_and_load_round_trip(tmp_path) -> None:  # type: ignore[no-untyped-def]
    log = _log("mc_compact", 5.0)
    path = tmp_path / "run.npz"
    log.save(path)
    back = ExperimentLog.load(path)
    assert np.array_equal(back.q, log.q) and np.array_equal(back.p1, log.p1) and back.boom == "mc_compact"
    with pytest.raises(IdentificationError, match="cannot be read"):
        ExperimentLog.load(tmp_path / "missing.npz")
