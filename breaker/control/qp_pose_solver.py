"""A :class:`~breaker.control.sequence.PoseSolver` on the QP differential IK, for any boom.

The closed-form IK needs the thesis' boom structure; this adapter serves the sequence on any
boom with :class:`~breaker.kinematics.QpIK` (hammer vertical, joint, stroke, velocity and floor
limits held). Planning calls (``check_limits=True``) iterate the QP to convergence from the
posture given; tracking calls (``check_limits=False``, once per control cycle) take warm-started
steps from the previous solution, each bounded by the velocity limits over one control period.
"""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import InvalidParameter
from breaker.kinematics import QpIK
from breaker.model import Boom

#: Largest pitch away from vertical accepted (rad): the QP IK holds the hammer vertical.
PITCH_TOLERANCE = math.radians(1.0)


class QpPoseSolver:
    """Tool position (hammer vertical) -> joint positions with the QP differential IK.

    Args:
        boom: The boom.
        q_start: Posture to start from (rad), e.g. the site's standby pose.
        dt: Control period (s): the tracking step's time.
        floor_z: Lowest tool tip height (m), None for no floor.
        steps: QP steps per tracking call.
        tolerance: Planning position tolerance (m).
    """

    def __init__(
        self,
        boom: Boom,
        q_start: np.ndarray,
        dt: float,
        floor_z: float | None = None,
        steps: int = 1,
        tolerance: float = 1e-4,
    ):
        if not dt > 0.0:
            raise InvalidParameter("dt", dt, "positive (s)")
        if steps < 1:
            raise InvalidParameter("steps", steps, "at least 1")
        self.boom = boom
        self.qp = QpIK.vertical(boom, floor_z=floor_z, q_posture=np.asarray(q_start, float))
        self.dt = float(dt)
        self.steps = int(steps)
        self.tolerance = float(tolerance)
        self.q_start = np.array(q_start, float)
        self.q: np.ndarray | None = None

    def reset(self, q: np.ndarray | None = None) -> None:
        """Forget (or set) the tracking state."""
        self.q = None if q is None else np.array(q, float)

    def solve(
        self,
        position: np.ndarray,
        pitch: float = -math.pi,
        slew_hint: float = 0.0,
        check_limits: bool = True,
    ) -> np.ndarray:
        """Joint positions (rad) reaching ``position`` (m) with the hammer vertical.

        Raises:
            InvalidParameter: ``pitch`` is not vertical.
            UnreachableTarget: Planning did not converge (carries the nearest pose).
        """
        if abs(math.remainder(pitch + math.pi, 2.0 * math.pi)) > PITCH_TOLERANCE:
            raise InvalidParameter("pitch", pitch, "vertical (-pi) within 1 degree for the QP IK")
        target = np.asarray(position, float)
        if check_limits or self.q is None:
            q0 = self.q_start.copy() if self.q is None or check_limits else self.q
            q0[0] = slew_hint if check_limits else q0[0]
            res = self.qp.solve(target, q0, tolerance=self.tolerance, raise_unreachable=True)
            if not check_limits:
                self.q = res.q.copy()
            return np.asarray(res.q)
        q = self.q
        for _ in range(self.steps):
            q = self.qp.step(q, self.dt, target).q_next
        self.q = q
        return np.asarray(q)
