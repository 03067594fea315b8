"""The automatic rock-breaking sequence: a state machine closed around position-based impedance
control (thesis chapters 3 and 4).

Where things are:

* :mod:`.phase`: the :class:`Phase` enum; each member declares its traits (free motion, idle,
  neutral valves).
* :mod:`.phases`: one handler per phase (``enter`` and ``step``, which returns the next phase)
  and their table :data:`PHASES`; :mod:`.approach` the approach (descent to contact) and the
  reachability check of a target.
* :mod:`.context`: the :class:`~.context.SequenceContext` the handlers work on.
* :mod:`.config`: :class:`SequenceConfig`, every tuning number with its unit.
* :mod:`.assembly`: the IK, gains, actuator controller, estimator, detector and impedance.
* :mod:`.motion`: durations of planned moves.
* :mod:`.result`: :class:`TargetResult`, :class:`CycleLog`.
* :mod:`.operator`: the :class:`Operator` protocol (commands and state for front ends).
* :mod:`.breaking_sequence`: :class:`BreakingSequence`, the control cycle around the table.
"""

from breaker.control.sequence.assembly import PoseSolver
from breaker.control.sequence.breaking_sequence import BreakingSequence, serve_targets
from breaker.control.sequence.config import SequenceConfig
from breaker.control.sequence.operator import Operator
from breaker.control.sequence.phase import FREE_MOTION, Phase, PhaseTraits
from breaker.control.sequence.phases import PHASES, PhaseHandler
from breaker.control.sequence.result import CycleLog, TargetResult

__all__ = [
    "FREE_MOTION",
    "PHASES",
    "BreakingSequence",
    "CycleLog",
    "Operator",
    "Phase",
    "PhaseHandler",
    "PhaseTraits",
    "PoseSolver",
    "SequenceConfig",
    "TargetResult",
    "serve_targets",
]
