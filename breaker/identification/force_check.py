"""Does the identified model estimate contact forces better? A check on the simulator (layer 4).

At each posture the boom is held by the control layer's actuator controller while the
simulator pushes on the tool tip with a known force; the control layer's
:class:`~breaker.control.ForceEstimator` (thesis Eq. 3.3) runs once per model from the same
sensor samples, and its estimate is compared with the force the simulator applied. Imports
plants and control: layer 4.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from breaker.control import ActuatorController, ForceEstimator
from breaker.control.deadband import compensation_for
from breaker.identification.estimate import FrictionEstimate
from breaker.identification.excitation import FourierTrajectory
from breaker.model import Boom
from breaker.plants.loop import run_loop
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command, SensorSample


@dataclass(frozen=True)
class ForceCheck:
    """Force estimation errors of several models on the same samples.

    Attributes:
        rms: RMS error of (Fx, Fy, Fz) per model (N), over all held samples.
        rms_norm: RMS of the error vector's norm per model (N).
        samples: Number of samples compared.
    """

    rms: Mapping[str, np.ndarray]
    rms_norm: Mapping[str, float]
    samples: int


def workspace_postures(boom: Boom, count: int, seed: int = 0, clearance: float = 1.0, margin: float = 0.15) -> np.ndarray:
    """Random postures inside the joint limits (``margin`` rad from them), tool ``clearance`` above the grid."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    while len(out) < count:
        q = rng.uniform(boom.q_lower + margin, boom.q_upper - margin)
        if boom.tool_position(q)[2] >= clearance:
            out.append(q)
    return np.array(out)


def check_force_estimates(
    plant_boom: Boom,
    models: Mapping[str, Boom],
    postures: Sequence[np.ndarray] | np.ndarray,
    forces: Sequence[np.ndarray] | np.ndarray,
    config: SimConfig | None = None,
    settle_s: float = 2.0,
    hold_s: float = 2.0,
    seed: int = 0,
    gain_scale: float | None = None,
) -> ForceCheck:
    """Hold each posture under each tool force; compare every model's estimate with the truth.

    Args:
        plant_boom: The true boom (the simulator runs it).
        models: Models for the estimator by label, e.g. ``{"prior": ..., "identified": ...}``.
        postures: Joint postures (rad).
        forces: Tool-tip forces the simulator applies (N, base frame), tried at every posture.
        config: Simulator settings (noisy sensors by default).
        settle_s: Time to settle after the force is applied (s).
        hold_s: Time compared (s).
        seed: Seed of the simulator's sensor noise.
        gain_scale: Factor on the holding gains (:func:`~breaker.identification.experiment.tracking_gains`:
            the boom's own, any number of actuators).
    """
    from breaker.identification.experiment import tracking_gains

    errors: dict[str, list[np.ndarray]] = {k: [] for k in models}
    dt = 0.01
    gains = tracking_gains(plant_boom, gain_scale)
    n_settle, n_hold = round(settle_s / dt), round(hold_s / dt)
    for i, q_hold in enumerate(np.asarray(postures, float)):
        c_ref = plant_boom.state(q_hold).strokes
        for j, force in enumerate(np.asarray(forces, float)):
            ctrl = _HoldStrokes(plant_boom, c_ref, ActuatorController(gains, compensation_for(plant_boom), dt))
            estimators = {k: ForceEstimator(m, dt) for k, m in models.items()}
            sim = Simulator(plant_boom, config, seed=seed + 97 * i + j, q0=q_hold, control_period=dt)
            with sim:
                sim.set_tool_force(force)
                hook = _compare(sim, models, estimators, errors, n_settle)
                run_loop(sim, ctrl, n_settle + n_hold, record=False, on_cycle=hook).raise_error()
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in errors.items()}
    rms_norm = {k: float(np.sqrt(np.mean(np.sum(np.square(v), axis=1)))) for k, v in errors.items()}
    return ForceCheck(rms, rms_norm, len(next(iter(errors.values()))) if errors else 0)


def check_force_estimates_moving(
    plant_boom: Boom,
    models: Mapping[str, Boom],
    trajectory: FourierTrajectory,
    force: np.ndarray,
    friction: Mapping[str, Sequence[FrictionEstimate]] | None = None,
    min_speed: np.ndarray | None = None,
    periods: int = 1,
    config: SimConfig | None = None,
    seed: int = 0,
    velocity_cutoff_hz: float = 5.0,
) -> ForceCheck:
    """Follow ``trajectory`` under a constant tool force; compare the models' estimates.

    For labels in ``friction``, the identified actuator friction at the measured stroke speed
    (a causal low-passed difference of the encoder angles) is subtracted from the piston
    forces before the estimator sees them, where the speed exceeds ``min_speed`` (below it the
    friction is stiction, which no model knows).

    Args:
        plant_boom: The true boom.
        models: Estimator models by label.
        trajectory: The motion (the excitation, or any other).
        force: Tool-tip force the simulator applies (N, base frame).
        friction: Identified friction by label, for the labels that compensate it.
        min_speed: Per-actuator speed below which no friction is compensated (m/s, rad/s).
        periods: Periods of the trajectory to run.
        config: Simulator settings.
        seed: Sensor noise seed.
        velocity_cutoff_hz: Corner of the stroke-speed low-pass (Hz).
    """
    from breaker.identification.experiment import ExcitationController
    from breaker.identification.processing import default_min_speed

    dt = 0.01
    friction = friction or {}
    speed_floor = default_min_speed(plant_boom) if min_speed is None else np.asarray(min_speed, float)
    ctrl = ExcitationController(plant_boom, trajectory, periods, lead_in=2.0, dt=dt)
    estimators = {k: ForceEstimator(m, dt) for k, m in models.items()}
    errors: dict[str, list[np.ndarray]] = {k: [] for k in models}
    alpha = 1.0 - float(np.exp(-2.0 * np.pi * velocity_cutoff_hz * dt))
    q0 = trajectory.position(np.array([0.0]))[0]
    v_f = np.zeros(plant_boom.nq)
    q_prev: np.ndarray | None = None
    sim = Simulator(plant_boom, config, seed=seed, q0=q0, control_period=dt)
    start = ctrl.lead_in + 1.0
    cycle = 0

    def compare(sample: SensorSample, _: Command) -> None:
        nonlocal v_f, q_prev, cycle
        q = np.asarray(sample.q, float)
        if q_prev is not None:
            v_f = v_f + alpha * ((q - q_prev) / dt - v_f)
        q_prev = q
        for label, est in estimators.items():
            model = models[label]
            state = model.state(q)
            p1 = np.asarray(sample.p1, float)
            if label in friction:
                c_dot = state.J_c @ v_f
                f_fr = np.array([fe.force(np.array(cd)).item() for fe, cd in zip(friction[label], c_dot, strict=True)])
                f_fr[np.abs(c_dot) < speed_floor] = 0.0
                p1 = p1 - f_fr / model.area_1  # the same force off the piston side
            f = est.update(state, p1, sample.p2)
            if cycle * dt >= start:
                errors[label].append(f[:3] - sim.truth.external_force)
        cycle += 1

    with sim:
        sim.set_tool_force(np.asarray(force, float))
        run_loop(sim, ctrl, round(ctrl.duration / dt), record=False, on_cycle=compare).raise_error()
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in errors.items()}
    rms_norm = {k: float(np.sqrt(np.mean(np.sum(np.square(v), axis=1)))) for k, v in errors.items()}
    return ForceCheck(rms, rms_norm, len(next(iter(errors.values()))) if errors else 0)


class _HoldStrokes:
    """Holds the strokes at ``c_ref`` (m, rad) with the actuator controller (no feedforward)."""

    def __init__(self, boom: Boom, c_ref: np.ndarray, actuator: ActuatorController):
        self.boom = boom
        self.c_ref = c_ref
        self.actuator = actuator

    def step(self, sample: SensorSample) -> Command:
        """This cycle's valve command."""
        c = self.boom.state(np.asarray(sample.q, float)).strokes
        spool = self.actuator.step(self.c_ref - c, np.zeros_like(c), sample.p1, sample.p2)
        return Command(np.asarray(spool, float))


def _compare(
    sim: Simulator,
    models: Mapping[str, Boom],
    estimators: Mapping[str, ForceEstimator],
    errors: dict[str, list[np.ndarray]],
    start: int,
) -> Callable[[SensorSample, Command], None]:
    """A loop hook: every model's estimate per cycle; from cycle ``start`` on, its error (N)."""
    cycle = 0

    def compare(sample: SensorSample, _: Command) -> None:
        nonlocal cycle
        for label, est in estimators.items():
            f = est.update(models[label].state(np.asarray(sample.q, float)), sample.p1, sample.p2)
            if cycle >= start:
                errors[label].append(f[:3] - sim.truth.external_force)
        cycle += 1

    return compare
