"""The objective term of a QP differential IK problem."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Objective(NamedTuple):
    """A quadratic cost ``0.5 dq^T H dq + c^T dq`` on the joint step ``dq`` (rad).

    Attributes:
        H: Hessian, symmetric positive semi-definite, shape (n, n).
        c: Linear term, shape (n,).
    """

    H: np.ndarray
    c: np.ndarray
