"""Layer 3: the rock-breaking sequence and the control parts a user builds a controller from.

The sequence (:class:`BreakingSequence`, its :class:`SequenceConfig`, :class:`Phase` and the
:class:`Operator` protocol front ends drive it through), the controller interface, and the
parts: actuator controller, force estimator, contact detector, impedance filter, QP pose
solver, trajectories. Analysis tools (stability of the contact loop, deadband compensation
details) stay in their modules, e.g. :mod:`breaker.control.stability`.
"""

from breaker.control.actuator_controller import ActuatorController
from breaker.control.contact_detector import ContactDetector
from breaker.control.controller import Controller
from breaker.control.deadband import DeadbandCompensation
from breaker.control.filtered_p import FilteredP, FilteredPGains
from breaker.control.force_estimator import ForceEstimator
from breaker.control.impedance import ImpedanceFilter, TargetImpedance
from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.control.sequence import (
    BreakingSequence,
    Operator,
    Phase,
    PoseSolver,
    SequenceConfig,
    TargetResult,
)
from breaker.control.trajectory import Quintic

__all__ = [
    "ActuatorController",
    "BreakingSequence",
    "ContactDetector",
    "Controller",
    "DeadbandCompensation",
    "FilteredP",
    "FilteredPGains",
    "ForceEstimator",
    "ImpedanceFilter",
    "Operator",
    "Phase",
    "PoseSolver",
    "QpPoseSolver",
    "Quintic",
    "SequenceConfig",
    "TargetImpedance",
    "TargetResult",
]
