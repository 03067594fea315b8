"""Running an excitation on a plant, and reading logs of any origin (layer 4).

This module imports plants (``breaker.plants``) and control (``breaker.control``), so it is
layer 4 and is not imported by ``breaker.identification``'s ``__init__``. The excitation runs
closed loop through the control layer's :class:`~breaker.control.ActuatorController` (filtered
P + velocity feedforward + deadband compensation) on stroke references computed from the
joint trajectory; the run starts with a rest-to-rest quintic blend from wherever the boom
stands to the trajectory's start. The same code drives the simulator or, through
:class:`~breaker.plants.can.CanPlant`, the machine.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from breaker.control import ActuatorController, FilteredPGains
from breaker.control.deadband import compensation_for
from breaker.control.filtered_p import gains_from_boom
from breaker.errors import IdentificationError, PlantError
from breaker.identification.excitation import FourierTrajectory
from breaker.identification.log import ExperimentLog
from breaker.model import Boom
from breaker.plants.loop import NeutralController, StopReason, run_loop
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample


def tracking_gains(boom: Boom, gain_scale: float | None = None) -> FilteredPGains:
    """The filtered-P gains an identification run tracks and holds with, one per actuator.

    The boom's own gains (:func:`~breaker.control.filtered_p.gains_from_boom`: its URDF's,
    designed from its hydraulics where absent, so within the design rules' margins at its own
    lowest hydraulic frequency) times ``gain_scale`` (1 when None). Thesis Table 4.1 belongs to
    the thesis' boom and its experiment only (:mod:`breaker.runs.thesis_experiment`): on another
    boom, with a lower natural frequency, its gains (and twice them) lose the margins.

    Raises:
        IdentificationError: ``gain_scale`` is not finite and positive.
    """
    if gain_scale is not None and not (np.isfinite(gain_scale) and gain_scale > 0.0):
        raise IdentificationError("option 'gain_scale'", f"must be finite and positive, got {gain_scale!r}")
    return gains_from_boom(boom, 1.0 if gain_scale is None else float(gain_scale))


class ExcitationController:
    """Tracks a lead-in blend and then ``periods`` periods of an excitation trajectory.

    Args:
        boom: The boom.
        trajectory: The excitation.
        periods: Number of periods to run.
        lead_in: Duration of the blend from the first sample's posture to ``q(0)`` (s).
        dt: Control period (s).
        gain_scale: Factor on the boom's own tracking gains (:func:`tracking_gains`); None for 1.
    """

    def __init__(
        self,
        boom: Boom,
        trajectory: FourierTrajectory,
        periods: int = 3,
        lead_in: float = 6.0,
        dt: float = 0.01,
        gain_scale: float | None = None,
    ):
        if periods < 1:
            raise IdentificationError("option 'periods'", f"must be >= 1, got {periods!r}")
        if not lead_in > 0.0:
            raise IdentificationError("option 'lead_in'", f"must be positive (s), got {lead_in!r}")
        self.boom = boom
        self.trajectory = trajectory
        self.periods = int(periods)
        self.lead_in = float(lead_in)
        self.dt = float(dt)
        gains = tracking_gains(boom, gain_scale)
        self.actuator = ActuatorController(gains, compensation_for(boom), dt)
        self._t0: float | None = None
        self._q_start: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Lead-in plus the periods (s)."""
        return self.lead_in + self.periods * self.trajectory.period

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint position (rad) and velocity (rad/s) references ``t`` s after the start."""
        q_goal = self.trajectory.position(np.array([0.0]))[0]
        if t < self.lead_in:
            q_s = self._q_start if self._q_start is not None else q_goal
            s = t / self.lead_in
            blend = 10 * s**3 - 15 * s**4 + 6 * s**5
            rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.lead_in
            return q_s + blend * (q_goal - q_s), rate * (q_goal - q_s)
        te = min(t - self.lead_in, self.periods * self.trajectory.period)
        tt = np.array([te])
        v = self.trajectory.velocity(tt)[0] if te < self.periods * self.trajectory.period else np.zeros(self.boom.nq)
        return self.trajectory.position(tt)[0], v

    def step(self, sample: SensorSample) -> Command:
        """One control cycle: stroke references from the joint references, then the valves."""
        if self._t0 is None:
            self._t0 = sample.time
            self._q_start = np.array(sample.q, float)
        q_ref, v_ref = self.reference(sample.time - self._t0)
        state_ref = self.boom.state(q_ref)
        c = self.boom.state(np.asarray(sample.q, float)).strokes
        spool = self.actuator.step(state_ref.strokes - c, state_ref.J_c @ v_ref, sample.p1, sample.p2)
        return Command(np.asarray(spool, float), hammer_on=False, enable=True)


def run_excitation(
    plant: Plant,
    trajectory: FourierTrajectory,
    periods: int = 3,
    lead_in: float = 6.0,
    settle: float = 1.0,
    gain_scale: float | None = None,
) -> ExperimentLog:
    """Run the excitation on ``plant`` and return what its sensors saw.

    The run ends early on a plant fault (the fault is in the log; the identification skips
    it). The plant is left with its valves neutral.

    Args:
        plant: The simulator or the machine.
        trajectory: The excitation.
        periods: Number of periods.
        lead_in: Blend time to the start posture (s).
        settle: Time held at the end (s).
        gain_scale: Factor on the tracking gains (:func:`tracking_gains`).
    """
    ctrl = ExcitationController(plant.boom, trajectory, periods, lead_in, plant.control_period, gain_scale)
    cycles = round((ctrl.duration + settle) / plant.control_period)
    result = run_loop(plant, ctrl, cycles, stop=lambda sample: sample.fault is not None, safe_at_end=True)
    result.raise_error()
    samples = result.samples
    if result.stop is StopReason.PREDICATE and result.last_sample is not None:
        samples = [*samples, result.last_sample]  # the faulted sample: in the log, never acted on
    return ExperimentLog.from_samples(samples, plant.boom.name)


def log_from_can(boom: Boom, path: str | Path) -> ExperimentLog:
    """Decode a CAN traffic log (``.blf``, ``.asc``, ``.log`` ...) into an experiment log.

    The frames are replayed through :class:`~breaker.plants.can.LogReplayPlant`, i.e. the CAN
    driver's own decoding and watchdog, so a cycle the driver would have faulted carries that
    fault here too (and is skipped by the identification).

    Raises:
        IdentificationError: The file cannot be read as a CAN log of this boom.
    """
    from breaker.plants.can import LogReplayPlant

    try:
        replay = LogReplayPlant(boom, path)
        with replay:
            result = run_loop(replay, NeutralController(), stop=lambda sample: replay.finished)
            result.raise_error()
    except PlantError as err:
        raise IdentificationError(f"log {str(path)!r}", str(err)) from err
    samples = result.samples
    if result.stop is StopReason.PREDICATE and result.last_sample is not None:
        samples = [*samples, result.last_sample]  # the log's last cycle: read, never acted on
    return ExperimentLog.from_samples(samples, boom.name)


def load_log(boom: Boom, path: str | Path) -> ExperimentLog:
    """An experiment log from a ``.npz`` (:meth:`ExperimentLog.save`) or a CAN traffic log.

    Raises:
        IdentificationError: The file is missing or cannot be decoded.
    """
    p = Path(path)
    if not p.is_file():
        raise IdentificationError(f"log {str(path)!r}", "no such file")
    if p.suffix == ".npz":
        return ExperimentLog.load(p)
    return log_from_can(boom, p)
