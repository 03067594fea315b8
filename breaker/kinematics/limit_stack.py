"""The limits of a QP IK sorted into the QP's parts: the box ``lower <= dq <= upper`` and the
stacked rows ``G dq <= h`` (rate rows, then linear state rows, then nonlinear state rows).

:class:`LimitStack` is a base class of :class:`~breaker.kinematics.QpIK`, which calls
:meth:`~LimitStack._init_limit_stack` and stacks the rows of each cycle into the layout it keeps.
"""

from __future__ import annotations

import itertools
import operator

import numpy as np

from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits import Limit

#: The ``active`` flag of a limit (the key of the cached limit groups).
_ACTIVE = operator.attrgetter("active")


class LimitStack:
    """The active limits grouped (cached while their ``active`` flags are unchanged), the box
    limits intersected and the fixed layout of the stacked rows."""

    limits: list[Limit]
    recovery_gain: float

    def _init_limit_stack(self, nq: int) -> None:
        """Empty caches for ``nq`` joints; the groups and the layout are made on first use."""
        self._groups_key: list[bool] | None = None
        self._groups_cache: tuple[list[Limit], list[Limit], list[Limit], list[Limit]] = (
            [],
            [],
            [],
            [],
        )
        self._rows: tuple[int, int] | None = None  # rows of the rate, then rate + linear limits
        self._box_kinds: tuple[list[Limit], list[Limit]] = ([], [])
        self._row_limits: list[Limit] = []  # the rate, linear and nonlinear rows, in this order
        self._no_rows = np.zeros((0, nq))
        self._row_slices: list[slice] = []
        self._G_rows = self._no_rows
        self._h_rows = np.zeros(0)
        self._no_h = np.zeros(0)

    def _groups(self) -> tuple[list[Limit], list[Limit], list[Limit], list[Limit]]:
        """Active limits: boxes, general rate rows, linear state rows, nonlinear state rows
        (cached while the ``active`` flags are unchanged)."""
        key = list(map(_ACTIVE, self.limits))
        if key != self._groups_key:
            on = [lim for lim in self.limits if lim.active]
            rows = [lim for lim in on if not lim.is_box]
            self._groups_cache = (
                [lim for lim in on if lim.is_box],
                [lim for lim in rows if lim.is_rate_limit],
                [lim for lim in rows if not lim.is_rate_limit and lim.is_linear],
                [lim for lim in rows if not lim.is_rate_limit and not lim.is_linear],
            )
            self._groups_key = key
            self._rows = None
            boxes, rate, linear, nonlinear = self._groups_cache
            self._box_kinds = (
                [lim for lim in boxes if not lim.is_rate_limit],
                [lim for lim in boxes if lim.is_rate_limit],
            )
            self._row_limits = rate + linear + nonlinear
        return self._groups_cache

    def _box(
        self, boxes: list[Limit], config: Configuration, dt: float
    ) -> tuple[np.ndarray | None, np.ndarray | None, bool]:
        """Intersect the box limits into ``lower <= dq <= upper``; True if a state box (joint
        limits) starts violated, in which case it is asked to recover part of the way, at
        most as fast as the rate boxes allow."""
        if not boxes:
            return None, None, False
        state_boxes, rate_boxes = self._box_kinds
        r_lo: np.ndarray | None = None
        r_hi: np.ndarray | None = None
        if rate_boxes:
            r_lo, r_hi = rate_boxes[0].bounds(config, dt)
            if len(rate_boxes) > 1:
                for lim in rate_boxes[1:]:
                    lo, hi = lim.bounds(config, dt)
                    r_lo, r_hi = np.maximum(r_lo, lo), np.minimum(r_hi, hi)
        if not state_boxes:
            return r_lo, r_hi, False
        s_lo, s_hi = state_boxes[0].bounds(config, dt)
        if len(state_boxes) > 1:
            for lim in state_boxes[1:]:
                lo, hi = lim.bounds(config, dt)
                s_lo, s_hi = np.maximum(s_lo, lo), np.minimum(s_hi, hi)
        # (reductions of a few numbers are faster on Python floats than in numpy)
        violated = max(s_lo.tolist()) > 0.0 or min(s_hi.tolist()) < 0.0
        if violated:
            g = self.recovery_gain
            s_lo = np.where(s_lo > 0.0, g * s_lo, s_lo)
            s_hi = np.where(s_hi < 0.0, g * s_hi, s_hi)
        if r_lo is None or r_hi is None:
            return s_lo, s_hi, violated
        lo, hi = np.maximum(s_lo, r_lo), np.minimum(s_hi, r_hi)
        if violated:
            # a violation beyond one step's reach: recover at the full rate
            down = (lo > hi) & (s_hi < 0.0)
            up = (lo > hi) & (s_lo > 0.0)
            lo = np.where(down, r_lo, np.where(up, r_hi, lo))
            hi = np.where(down, r_lo, np.where(up, r_hi, hi))
        return lo, hi, violated

    def _layout(self, cons: list[Constraint], n_rate: int, n_linear: int) -> tuple[int, int]:
        """Fix the row layout from one cycle's rows (``n_rate`` rate limits first, then
        ``n_linear`` linear ones): each limit's slice and the stacking buffers.

        Returns:
            The number of rate rows and of rate plus linear rows (also kept in ``_rows``).
        """
        sizes = [k.h.size for k in cons]
        rows = (sum(sizes[:n_rate]), sum(sizes[: n_rate + n_linear]))
        self._rows = rows
        ends = np.cumsum([0, *sizes]).tolist()
        self._row_slices = [slice(a, b) for a, b in itertools.pairwise(ends)]
        nq = self._no_rows.shape[1]
        self._G_rows = np.empty((ends[-1], nq))
        self._h_rows = np.empty(ends[-1])
        return rows
