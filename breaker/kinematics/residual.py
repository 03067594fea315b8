"""The least-squares form of an IK task: the objective as a weighted residual."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Residual(NamedTuple):
    """A task's cost ``|A dq + b|^2`` on the joint step ``dq`` (rad), weights folded in.

    It is the objective ``H = A^T A``, ``c = A^T b`` (plus a constant); the solver stacks the
    residuals of all tasks and forms H and c once.

    Attributes:
        A: Weighted task Jacobian, shape (k, n).
        b: Weighted negative target change, shape (k,).
    """

    A: np.ndarray
    b: np.ndarray
