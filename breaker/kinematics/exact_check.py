"""The exact check of a QP IK step: the box and rate rows held against the solver's tolerance,
and the step's end point checked on the exact (nonlinear) limits and cut back until they hold.

:class:`ExactCheck` is a base class of :class:`~breaker.kinematics.QpIK`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from breaker.kinematics.configuration import Configuration
from breaker.kinematics.limits import JointLimit, Limit
from breaker.kinematics.stroke_map import StrokeMap
from breaker.model import Boom

#: Rounding of an exact margin evaluation (m or rad): nonlinear limits (strokes, floor) hold to
#: this; joint limits hold exactly.
ROUNDING = 1e-12


def clip(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``minimum(maximum(x, lower), upper)``: two ufunc calls, cheaper than ``np.clip`` on a few
    numbers."""
    out: np.ndarray = np.minimum(np.maximum(x, lower), upper)
    return out


class ExactCheck:
    """Holding a step to the limits exactly (a base class of :class:`~breaker.kinematics.QpIK`,
    which sets the attributes declared here)."""

    boom: Boom
    stroke_map: StrokeMap
    _data: pin.Data
    _joint_limit: JointLimit | None

    @staticmethod
    def _hold_rates(
        G: np.ndarray,
        h: np.ndarray,
        n_rate: int,
        dq: np.ndarray,
        lb: np.ndarray | None,
        ub: np.ndarray | None,
    ) -> np.ndarray:
        """Hold the box exactly (clip) and the general rate rows (the first ``n_rate``; scale
        down) against an overshoot at solver tolerance."""
        if lb is not None and ub is not None:
            dq = clip(dq, lb, ub)
        if not n_rate:
            return dq
        g = G[:n_rate].dot(dq)
        over = g > h[:n_rate]
        if over.any():
            return dq * max(0.0, float((h[:n_rate][over] / g[over]).min()))
        return dq

    def _end_point(
        self, q0: np.ndarray, dq: np.ndarray, scale: float, recovering: bool
    ) -> np.ndarray:
        """``q0 + scale dq``; with a joint limit, its bounds held exactly (or, for a joint that
        starts outside, not worsened)."""
        q1 = q0 + dq if scale == 1.0 else q0 + scale * dq
        joint = self._joint_limit
        if joint is None or not joint.active:
            return q1
        lower, upper = joint.lower, joint.upper
        if recovering:
            lower = np.minimum(lower, q0)
            upper = np.maximum(upper, q0)
        out: np.ndarray = clip(q1, lower, upper)
        return out

    def _cut_back(
        self,
        q0: np.ndarray,
        dq: np.ndarray,
        nonlinear: list[Limit],
        m_start: np.ndarray,
        recovering: bool,
    ) -> tuple[float, np.ndarray | None]:
        """The largest fraction of ``dq`` whose end point keeps every limit exactly.

        ``m_start`` are the nonlinear rows' margins at ``q0``; each row must end with a margin
        >= 0, or, if it started violated, no smaller than it started (both up to
        ``ROUNDING``). Tries the whole step,
        then secant estimates of the violated rows' roots between 0 (where every row holds by
        construction) and the last trial, then halves. Returns the fraction and the end
        point, or ``(0, None)``.
        """
        scale = 1.0
        # each row must end >= 0, or no worse than it started, up to the margins' rounding;
        # the secant aims at the allowance, so a row starting on its limit can still move
        floor = np.minimum(m_start, 0.0) if recovering else np.zeros(m_start.size)
        accept = aim = floor - ROUNDING
        for attempt in range(40):
            q1 = self._end_point(q0, dq, scale, recovering)
            if not nonlinear:
                return scale, q1
            end = Configuration(self.boom, q1, self.stroke_map, self._data, jacobians=False)
            m = (
                nonlinear[0].margin(end)
                if len(nonlinear) == 1
                else np.concatenate([lim.margin(end) for lim in nonlinear])
            )
            bad = m < accept
            if not bad.any():
                return scale, q1
            if attempt < 4:
                m0 = (m_start - aim)[bad]  # >= 0 at scale 0
                m1 = (m - aim)[bad]  # < 0 at this scale
                root = scale * float((m0 / np.maximum(m0 - m1, 1e-300)).min())
                scale = root * (1.0 - 1e-9) if attempt < 2 else min(0.5 * scale, root)
            else:
                scale *= 0.5
            if scale < 1e-12:
                break
        return 0.0, None
