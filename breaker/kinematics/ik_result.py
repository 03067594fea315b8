"""What the QP IK returns: :class:`IkStep` per control cycle, :class:`IkResult` at convergence."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: Axis error below which the hammer counts as vertical (rad): 0.1 degree.
VERTICAL_TOLERANCE = math.radians(0.1)


class IkStep(NamedTuple):
    """One control cycle of the differential IK.

    Attributes:
        q_next: Joint positions after the step (rad).
        dq: The step taken, ``q_next - q`` (rad).
        scale: Fraction of the QP's step kept after the exact limit check (1 if none cut).
        status: ``"ok"``, ``"cut back"``, ``"recovering"`` (started outside a limit),
            ``"held"`` (no safe step; stayed at q) or ``"solver failed"``.
    """

    q_next: np.ndarray
    dq: np.ndarray
    scale: float
    status: str


class IkResult(NamedTuple):
    """The result of iterating the IK to convergence.

    Attributes:
        q: Final joint positions (rad).
        reached: True if the position is within tolerance and the tool axis within
            :data:`VERTICAL_TOLERANCE` of the commanded axis.
        position_error: Distance from the tool tip to the target (m).
        axis_error: Angle of the tool axis from the commanded axis (rad).
        iterations: Steps taken.
        tool_position: Final tool tip (m): the nearest reachable pose when not reached.
    """

    q: np.ndarray
    reached: bool
    position_error: float
    axis_error: float
    iterations: int
    tool_position: np.ndarray
