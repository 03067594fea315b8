"""The constraint term of a QP differential IK problem."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Constraint(NamedTuple):
    """Linear inequalities ``G dq <= h`` on the joint step ``dq`` (rad).

    A row with ``h < 0`` is violated at the current configuration (``dq = 0``); the solver
    recovers such rows toward the limit instead of posing an infeasible problem.

    Attributes:
        G: Constraint matrix, shape (k, n).
        h: Upper bounds, shape (k,).
    """

    G: np.ndarray
    h: np.ndarray
