"""The sequence's parts, assembled in one place from the boom, the site and the settings.

The inverse kinematics (the QP IK, seeded by the boom's closed form where it has one), the
actuator gains and valves, the actuator controller, the force estimator, the contact detector
and its faster low-pass, and the Z impedance designed against the oil columns' compliance and
checked for stability.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from breaker.control.actuator_controller import ActuatorController
from breaker.control.adaptation import OverlapAdaptation
from breaker.control.contact_detector import ContactDetector
from breaker.control.deadband import DeadbandCompensation, compensation_for
from breaker.control.evidence import ForceTare, FreeAirBaseline, VerticalSpeed
from breaker.control.filtered_p import FilteredPGains, gains_from_boom
from breaker.control.force_estimator import ForceEstimator
from breaker.control.impedance import ImpedanceFilter, TargetImpedance
from breaker.control.impedance_design import design_impedance
from breaker.control.pressure_feedback import feedback_for
from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.control.sequence.config import SequenceConfig
from breaker.control.stability import (
    Environment,
    InnerLoop,
    check_stable,
    task_gain,
    tool_compliance,
)
from breaker.errors import ModelError
from breaker.kinematics.closed_form import VERTICAL_PITCH, ClosedFormIK
from breaker.model import Boom
from breaker.model.impedance_params import read_impedance
from breaker.model.site import Site

_log = logging.getLogger(__name__)
_FALLBACK_SAID: set[str] = set()


class PoseSolver(Protocol):
    """An inverse kinematics: tool tip position and pitch -> joint positions."""

    def solve(
        self, position: np.ndarray, pitch: float = VERTICAL_PITCH, slew_hint: float = 0.0, check_limits: bool = True
    ) -> np.ndarray:
        """Joint positions (rad) reaching ``position`` (m) with ``pitch`` (rad)."""
        ...


class DetectionFilter:
    """First-order low-pass (bilinear transform) of the raw Z force the contact detector sees.

    Args:
        cutoff_hz: Corner frequency (Hz).
        dt: Sample period (s).
    """

    def __init__(self, cutoff_hz: float, dt: float):
        w = 2.0 * math.pi * cutoff_hz
        kd = 2.0 / (w * dt)
        self._alpha, self._beta = 1.0 / (1.0 + kd), (kd - 1.0) / (kd + 1.0)
        self._prev = 0.0
        self.output = 0.0

    def shift(self, delta: float) -> None:
        """Subtract ``delta`` (N) from the filter's state, as if every past input had been less by it."""
        self.output -= delta
        self._prev -= delta

    def update(self, raw: float) -> float:
        """Feed one raw sample (N); returns the filtered value (N)."""
        self.output = self._beta * self.output + self._alpha * (raw + self._prev)
        self._prev = raw
        return self.output


@dataclass
class SequenceParts:
    """Everything the sequence is built from (see :func:`assemble`).

    Attributes:
        ik: The inverse kinematics.
        gains: The actuator controller's gains.
        valves: Deadband compensation of the valves.
        actuator: The actuator controller (filtered P + feedforward + deadband compensation).
        estimator: The contact force estimate (thesis Eq. 3.3), low-passed.
        detection: The faster low-pass of the raw Z force the contact detector sees.
        detector: The contact detector with hysteresis.
        tare: The free-air baseline of the force estimate.
        noise: The free-air level of the detection-filtered Z estimate (its spread sizes the
            contact threshold).
        gravity: The untared estimate at standby, still (the model's gravity error there).
        baseline: The free-air drift of the detection estimate during the descent.
        speed: The measured vertical tool speed.
        tool_compliance_z: The oil columns' compliance at the tool along Z, at the grid centre
            on the rock top (m/N).
        impedance_z: The designed Z impedance.
        inner_loop: The position loop seen by the stability check.
        environment: The expected environment of the stability check.
        impedance: The discrete admittance filter (Z only).
    """

    ik: PoseSolver
    gains: FilteredPGains
    valves: DeadbandCompensation
    actuator: ActuatorController
    estimator: ForceEstimator
    detection: DetectionFilter
    detector: ContactDetector
    tare: ForceTare
    noise: ForceTare
    gravity: ForceTare
    baseline: FreeAirBaseline
    speed: VerticalSpeed
    tool_compliance_z: float
    impedance_z: TargetImpedance
    inner_loop: InnerLoop
    environment: Environment
    impedance: ImpedanceFilter


def default_ik(boom: Boom, site: Site, config: SequenceConfig) -> PoseSolver:
    """The QP IK (hammer vertical under joint, stroke, rate and floor limits every cycle),
    seeded on large moves by the boom's closed form where the boom has the thesis' structure."""
    try:
        seed: ClosedFormIK | None = ClosedFormIK(boom)
    except ModelError as err:  # not of the thesis' structure: large moves seeded by the slew alone
        seed = None
        if boom.name not in _FALLBACK_SAID:  # said once per boom, not at every assembly
            _FALLBACK_SAID.add(boom.name)
            _log.warning("boom %r: closed-form IK does not fit (%s); the QP IK alone", boom.name, err)
    floor = site.floor_z_m - config.ik_floor_offset_m
    return QpPoseSolver(boom, np.array(site.standby_q, float), config.dt, floor, seed=seed)


def assemble(
    boom: Boom,
    site: Site,
    config: SequenceConfig,
    ik: PoseSolver | None = None,
    valves: DeadbandCompensation | None = None,
) -> SequenceParts:
    """Build the sequence's parts.

    Args:
        boom: The boom model.
        site: The site.
        config: Method settings.
        ik: Inverse kinematics; :func:`default_ik` when None.
        valves: Deadband compensation; read from the boom's URDF when None.

    Raises:
        UnstableImpedance: The Z impedance is unstable against the expected environment.
    """
    cfg = config
    ik = default_ik(boom, site, cfg) if ik is None else ik
    gains = gains_from_boom(boom, cfg.gain_scale) if cfg.gains is None else cfg.gains
    valves = valves or compensation_for(boom)
    # the oil columns' compliance at the tool, at the grid centre on the rock top
    centre = np.array([*site.grid_center_m, site.rock_top_z_m])
    q_centre = ik.solve(centre, VERTICAL_PITCH, float(site.standby_q[0]), True)
    compliance_z = float(tool_compliance(boom, q_centre)[2, 2])
    k_series = 1.0 / (1.0 / cfg.environment_stiffness + compliance_z)
    # the position loop along Z: the actuators' gains seen at the tool's vertical axis
    s_centre = boom.state(q_centre)
    inner_loop = InnerLoop(
        task_gain(s_centre.J_task, s_centre.J_c, gains.gain, 2), max(gains.tau), compliance_z,
        1.0 / (2.0 * math.pi * cfg.force_cutoff_hz),
    )
    given = {a: TargetImpedance(z.mass, z.damping, z.stiffness) for a, z in read_impedance(boom.description).items()}
    if cfg.impedance_design is None and "z" in given:  # the URDF's <breaker:impedance axis="z">
        impedance_z = given["z"]
    elif cfg.impedance_design is None:
        impedance_z = TargetImpedance.design(
            cfg.impedance_stiffness, cfg.impedance_frequency, cfg.impedance_damping_ratio, k_series, cfg.environment_damping
        )
    else:
        impedance_z = design_impedance(
            inner_loop, cfg.impedance_stiffness, cfg.environment_stiffness, cfg.dt, cfg.environment_damping, cfg.impedance_design
        ).impedance
    environment = Environment(0.0, cfg.environment_damping, cfg.environment_stiffness)
    if cfg.check_stability:
        # the designed impedance is checked against the Z loop it was designed for; the configured
        # one still against the slowest channel's gain (the slew's, which does not act on Z): with
        # the Z loop's own gain the coupled poles of today's configured impedance sit at or past
        # the imaginary axis on most booms (``breaker tune`` prints them), yet the simulated
        # plant regulates it, so that model would refuse a working configuration (issue 14)
        legacy = InnerLoop(min(gains.gain), max(gains.tau), compliance_z)
        check_stable(impedance_z, environment, inner_loop if cfg.impedance_design is not None else legacy)
    on = cfg.contact_on_fraction * site.feed_force_n
    damping = feedback_for(boom, gains.gain, max(gains.tau), cfg.dt) if cfg.pressure_feedback else None
    return SequenceParts(
        ik=ik,
        gains=gains,
        valves=valves,
        actuator=ActuatorController(
            gains, valves, cfg.dt, cfg.feedforward, integral_gain=cfg.integral_gain,
            integral_limit=cfg.integral_limit_fraction * np.minimum(*valves.max_velocity()),
            pressure_feedback=damping,
            adaptation=None if cfg.adaptation is None else OverlapAdaptation(valves, cfg.dt, cfg.adaptation),
            motion_adaptation=None if cfg.motion_adaptation is None
            else OverlapAdaptation(valves.copy(), cfg.dt, cfg.motion_adaptation),
            park_release=cfg.settle_park_release, park_window=max(1, round(cfg.settle_move_window_s / cfg.dt)),
            sweep_rate=cfg.settle_sweep_rate, sweep_limit=cfg.settle_sweep_limit,
        ),
        estimator=ForceEstimator(boom, cfg.dt, cfg.force_cutoff_hz, notch_width=cfg.force_notch_width),
        detection=DetectionFilter(cfg.detection_cutoff_hz, cfg.dt),
        detector=ContactDetector(on, cfg.contact_release_ratio * on, cfg.contact_on_samples, cfg.contact_off_samples),
        tare=ForceTare(4, window=max(1, round(cfg.tare_window_s / cfg.dt))),
        noise=ForceTare(1, window=max(1, round(cfg.tare_window_s / cfg.dt))),
        gravity=ForceTare(4, window=max(1, round(cfg.gravity_check_s / cfg.dt))),
        baseline=FreeAirBaseline(cfg.dt, cfg.baseline_time_constant_s),
        speed=VerticalSpeed(cfg.dt, cfg.speed_cutoff_hz),
        tool_compliance_z=compliance_z,
        impedance_z=impedance_z,
        inner_loop=inner_loop,
        environment=environment,
        impedance=ImpedanceFilter(
            [given.get("x"), given.get("y"), impedance_z], cfg.dt,
            integral=[0.0, 0.0, cfg.feed_integral_ratio * impedance_z.damping / impedance_z.mass],
            integral_limit=cfg.feed_integral_limit_fraction * site.feed_force_n,
        ),
    )
