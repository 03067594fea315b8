"""Layer 3: force estimation, impedance, actuator control, trajectories, the sequence."""

from breaker.control.actuator_controller import ActuatorController
from breaker.control.contact_detector import ContactDetector
from breaker.control.controller import Controller
from breaker.control.deadband import DeadbandCompensation, ValveSpec, compensation_for
from breaker.control.filtered_p import FilteredP, FilteredPGains
from breaker.control.force_estimator import ForceEstimator
from breaker.control.impedance import DiscreteAdmittance, ImpedanceFilter, TargetImpedance
from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.control.sequence import (
    BreakingSequence,
    Phase,
    PoseSolver,
    SequenceConfig,
    TargetResult,
)
from breaker.control.stability import (
    Environment,
    InnerLoop,
    WorstEnvironment,
    check_stable,
    coupled_poles,
    realised_admittance,
    tool_compliance,
    worst_environment,
)
from breaker.control.trajectory import Quintic, quintic_duration
from breaker.errors import ControlError, InvalidParameter, UnstableImpedance

__all__ = [
    "ActuatorController",
    "BreakingSequence",
    "ContactDetector",
    "ControlError",
    "Controller",
    "DeadbandCompensation",
    "DiscreteAdmittance",
    "Environment",
    "FilteredP",
    "FilteredPGains",
    "ForceEstimator",
    "ImpedanceFilter",
    "InnerLoop",
    "InvalidParameter",
    "Phase",
    "PoseSolver",
    "QpPoseSolver",
    "Quintic",
    "SequenceConfig",
    "TargetImpedance",
    "TargetResult",
    "UnstableImpedance",
    "ValveSpec",
    "WorstEnvironment",
    "check_stable",
    "compensation_for",
    "coupled_poles",
    "quintic_duration",
    "realised_admittance",
    "tool_compliance",
    "worst_environment",
]
