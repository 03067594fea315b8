"""Identification on the simulator: excitation run closed loop with noisy sensors, checked
against the simulator's true parameters (the URDF it runs), and the control layer's force
estimate before and after. Also ``breaker identify`` on a log recorded by the CAN driver."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import breaker
from breaker.cli import main
from breaker.identification import (
    ExperimentLog,
    identify,
    perturbed_urdf,
    prepare,
    urdf_with_inertials,
)
from breaker.identification.excitation import ExcitationLimits, design_excitation
from breaker.identification.experiment import load_log, run_excitation
from breaker.identification.force_check import check_force_estimates_moving
from breaker.model import Boom, boom_names
from breaker.model.hydraulics import read_hydraulics
from breaker.plants.sim import Simulator

BOOMS = list(boom_names())
LIMITS = ExcitationLimits(velocity_fraction=0.6, joint_margin=0.1)


@functools.cache
def design(name: str):  # type: ignore[no-untyped-def]
    return design_excitation(breaker.load_boom(name), period=10.0, harmonics=5, points=40, maxiter=0, limits=LIMITS)


@functools.cache
def sim_log(name: str) -> ExperimentLog:
    b = breaker.load_boom(name)
    traj = design(name).trajectory
    sim = Simulator(b, seed=1, q0=traj.position(np.array([0.0]))[0])
    with sim:
        return run_excitation(sim, traj, periods=12, lead_in=2.0)


@pytest.mark.parametrize("name", BOOMS)
def test_the_excitation_run_stays_inside_the_limits_on_the_simulator(name: str) -> None:
    b = breaker.load_boom(name)
    log = sim_log(name)
    assert np.all(log.q >= b.q_lower) and np.all(log.q <= b.q_upper)
    strokes = np.array([b.strokes(q) for q in log.q[::10]])
    assert np.all(strokes >= b.c_lower) and np.all(strokes <= b.c_upper)
    assert min(b.tool_position(q)[2] for q in log.q[::10]) > LIMITS.clearance - 0.1
    assert np.all(log.fault == "")


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="issue 14, open: tilt viscous friction 35 % off (16188 against 12000 N s/m)"))
        if n == "pc_pedestal"
        else pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=(
            "side-tilt gravity 7.1 % off (38 % while the excitation's centre left the roll at +0.09 of"
            " +-0.30 rad; centred by excitation._center): its torques are near the pressure-noise torque"
        )))
        if n == "rs_sidetilt"
        else n
        for n in BOOMS
    ],
)
def test_identification_on_the_simulator_against_its_true_parameters(name: str) -> None:
    true = breaker.load_boom(name)
    prior = Boom.from_xml(perturbed_urdf(true, 1.2, 1.2))
    result = identify(prior, prepare(prior, sim_log(name)))
    identified = Boom.from_xml(urdf_with_inertials(prior, result.bodies, result.friction))
    rng = np.random.default_rng(2)
    peak = np.zeros(true.nq)
    err = np.zeros(true.nq)
    for q in rng.uniform(true.q_lower, true.q_upper, (200, true.nq)):
        g = true.gravity(q)
        peak = np.maximum(peak, np.abs(g))
        err = np.maximum(err, np.abs(identified.gravity(q) - g))
    moving = peak > 1.0
    assert np.all(err[moving] <= 0.02 * peak[moving]), err / np.maximum(peak, 1.0)
    for est, act in zip(result.friction, read_hydraulics(true.description).actuators, strict=True):
        assert est.coulomb == pytest.approx(act.friction.coulomb, rel=0.10), est
        # measured 4..10 % on both DH booms with this seed; 12 % leaves room for simulator changes
        assert est.viscous == pytest.approx(act.friction.viscous, rel=0.12), est


def test_identified_model_improves_the_force_estimate_on_the_simulator() -> None:
    name = "x88_540r"
    true = breaker.load_boom(name)
    prior = Boom.from_xml(perturbed_urdf(true, 1.2, 1.2))
    result = identify(prior, prepare(prior, sim_log(name)))
    identified = Boom.from_xml(urdf_with_inertials(prior, result.bodies, result.friction))
    other = design_excitation(true, period=10.0, harmonics=5, points=40, maxiter=0, limits=LIMITS, seed=5)
    check = check_force_estimates_moving(
        true,
        {"prior": prior, "identified": identified, "identified+friction": identified},
        other.trajectory,
        np.array([0.0, 0.0, 20e3]),
        friction={"identified+friction": result.friction},
        seed=11,
    )
    before, after, comp = (check.rms_norm[k] for k in ("prior", "identified", "identified+friction"))
    assert after < 0.6 * before, check
    assert comp < after, check


def test_breaker_identify_on_a_log_recorded_by_the_can_driver(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    log_path = tmp_path / "excitation.blf"
    out = tmp_path / "out"
    assert main(["identify", str(log_path), "--boom", "mc_compact", "--simulate", "--periods", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "condition number" in text and "wrote urdf" in text
    boom = Boom.from_urdf(out / "mc_compact_identified.urdf")  # loads with all its breaker: metadata
    assert boom.actuator_names == breaker.load_boom("mc_compact").actuator_names
    assert read_hydraulics(boom.description).actuators[1].friction.coulomb > 0
    assert (out / "mc_compact_friction.toml").read_text().count("[friction.") == 4
    # the CAN log decodes through the driver's own database and watchdog
    log = load_log(breaker.load_boom("mc_compact"), log_path)
    assert len(log) > 2000 and np.all(np.isfinite(log.p1))
    assert main(["identify", str(tmp_path / "missing.blf"), "--boom", "mc_compact"]) == 1
    assert "no such file" in capsys.readouterr().err


def test_a_can_log_with_lost_encoder_frames_is_cut_at_the_fault(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import can

    from breaker.cli.identify import simulate
    from breaker.plants.can import CanDatabase

    b = breaker.load_boom("mc_compact")
    full = tmp_path / "run.asc"
    simulate(b, full, periods=1, seed=2)
    cut = tmp_path / "cut.asc"
    db = CanDatabase.for_boom(b)
    sync = db.sync.frame_id
    encoders = {db.message(message).frame_id for message, _ in db.q_signals}
    assert len(encoders) == b.nq
    cycle = -1
    with can.Logger(str(cut)) as writer:
        for msg in can.LogReader(str(full)):
            if msg.arbitration_id == sync:
                cycle += 1
            if msg.arbitration_id in encoders and 700 <= cycle < 710:
                continue  # encoders lost for 10 cycles
            writer.on_message_received(msg)
    log = load_log(b, cut)
    assert np.any(log.fault != "")
    data = prepare(b, log)
    assert any("plant fault" in m and "missing for" in m for m in data.skipped), data.skipped
    assert data.time.max() < log.time[np.flatnonzero(log.fault != "")[0]]
