"""A :class:`~breaker.control.sequence.PoseSolver` on the QP differential IK, for any boom.

:class:`~breaker.kinematics.QpIK` (hammer vertical; joint, stroke, velocity and floor limits
held) is the sequence's IK. Tracking calls (``check_limits=False``, once per control cycle)
take warm-started steps from the previous solution, each bounded by the velocity limits over
one control period. Planning calls (``check_limits=True``) iterate the QP to convergence, but
never from an arbitrary posture: a differential IK started on the wrong side of a long slew
runs into the slew limit and stays there (a local minimum). So a large move starts from a
global seed: the boom's closed form where it has one (the QP then only refines it under its
limits), else the start posture, then the joint mid-range, turned about the slew axis toward
the target's azimuth the way that stays inside the slew's range.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from breaker.errors import InvalidParameter
from breaker.kinematics import QpIK
from breaker.model import Boom

#: Largest pitch away from vertical accepted (rad): the QP IK holds the hammer vertical.
PITCH_TOLERANCE = math.radians(1.0)


class GlobalSeed(Protocol):
    """A global IK (e.g. :class:`~breaker.kinematics.ClosedFormIK`) seeding large moves."""

    def solve(
        self, position: np.ndarray, pitch: float = -math.pi, slew_hint: float = 0.0, check_limits: bool = True
    ) -> np.ndarray:
        """Joint positions (rad) reaching ``position`` (m) with ``pitch`` (rad)."""
        ...


class QpPoseSolver:
    """Tool position (hammer vertical) -> joint positions with the QP differential IK.

    Args:
        boom: The boom.
        q_start: Posture to start from (rad), e.g. the site's standby pose.
        dt: Control period (s): the tracking step's time.
        floor_z: Lowest tool tip height (m), None for no floor.
        steps: QP steps per tracking call.
        tolerance: Planning position tolerance (m).
        seed: Global IK seeding planning calls (the closed form); None for the slew seed.
        fused: The QP IK's compiled step (``QpIK.vertical(fused=...)``); False for the general
            code alone (the benchmarks' baseline).
    """

    def __init__(
        self,
        boom: Boom,
        q_start: np.ndarray,
        dt: float,
        floor_z: float | None = None,
        steps: int = 1,
        tolerance: float = 1e-4,
        seed: GlobalSeed | None = None,
        fused: bool = True,
    ):
        if not dt > 0.0:
            raise InvalidParameter("dt", dt, "positive (s)")
        if steps < 1:
            raise InvalidParameter("steps", steps, "at least 1")
        self.boom = boom
        self.qp = QpIK.vertical(boom, floor_z=floor_z, q_posture=np.asarray(q_start, float), fused=fused)
        self.dt = float(dt)
        self.steps = int(steps)
        self.tolerance = float(tolerance)
        self.q_start = np.array(q_start, float)
        self.seed = seed
        self.q: np.ndarray | None = None
        self._slew_lo, self._slew_hi = float(boom.q_lower[0]), float(boom.q_upper[0])

    def reset(self, q: np.ndarray | None = None) -> None:
        """Forget (or set) the tracking state."""
        self.q = None if q is None else np.array(q, float)

    def slew_seed(self, position: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``q`` with the slew (joint 0, about the vertical) turned so the tool's azimuth is the
        target's, by the turn that keeps the slew inside its limits (the shorter one if both do;
        as far as the limit allows if neither does).

        Args:
            position: Target tool tip (m).
            q: Posture to turn (rad).
        """
        q = np.array(q, float)
        tool = self.boom.tool_position(q)
        if math.hypot(position[0], position[1]) < 1e-9 or math.hypot(tool[0], tool[1]) < 1e-9:
            return q
        # the slew turns about +Z or -Z: its sign from the tool's motion under a small turn
        dq = np.zeros_like(q)
        dq[0] = 1e-3
        moved = self.boom.tool_position(q + dq)
        sign = 1.0 if tool[0] * moved[1] - tool[1] * moved[0] >= 0.0 else -1.0
        turn = math.remainder(math.atan2(position[1], position[0]) - math.atan2(tool[1], tool[0]), 2.0 * math.pi)
        options = sorted((sign * turn, sign * (turn - math.copysign(2.0 * math.pi, turn))), key=abs)
        for d in options:
            if self._slew_lo <= q[0] + d <= self._slew_hi:
                q[0] += d
                return q
        q[0] = min(max(q[0] + options[0], self._slew_lo), self._slew_hi)
        return q

    def plan(self, position: np.ndarray, pitch: float, slew_hint: float) -> list[np.ndarray]:
        """Starts of a converged solve, in order: the global seed's solution; without one, the
        start posture and then the joint mid-range, each with the slew seed.

        Raises:
            UnreachableTarget: The global seed has no solution within the joint limits.
        """
        if self.seed is not None:
            # a target the global IK cannot reach within the joint limits is out of reach: its
            # reason (which joint) is the one to report
            return [np.array(self.seed.solve(position, pitch, slew_hint, True), float)]
        starts = []
        for posture in (self.q_start, self.boom.neutral()):
            q0 = np.array(posture, float)
            q0[0] = min(max(slew_hint, self._slew_lo), self._slew_hi)
            starts.append(self.slew_seed(position, q0))
        return starts

    def converge(self, position: np.ndarray, pitch: float, slew_hint: float) -> np.ndarray:
        """Iterate the QP IK to convergence from the planned starts (the next one only if the
        previous stopped short).

        Raises:
            UnreachableTarget: From no start (the nearest pose of the last one).
        """
        starts = self.plan(position, pitch, slew_hint)
        for q0 in starts[:-1]:
            res = self.qp.solve(position, q0, tolerance=self.tolerance)
            if res.reached:
                return np.asarray(res.q)
        res = self.qp.solve(position, starts[-1], tolerance=self.tolerance, raise_unreachable=True)
        return np.asarray(res.q)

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
            UnreachableTarget: Planning did not converge (carries the nearest pose), or the
                global seed has no solution within the joint limits.
        """
        if abs(math.remainder(pitch + math.pi, 2.0 * math.pi)) > PITCH_TOLERANCE:
            raise InvalidParameter("pitch", pitch, "vertical (-pi) within 1 degree for the QP IK")
        target = np.asarray(position, float)
        if check_limits or self.q is None:
            q = self.converge(target, pitch, slew_hint)
            if not check_limits:
                self.q = q.copy()
            return q
        q = self.q
        for _ in range(self.steps):
            q = self.qp.step(q, self.dt, target).q_next
        self.q = q
        return np.asarray(q)
