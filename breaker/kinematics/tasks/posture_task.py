"""Posture regulariser: a weak pull toward a reference joint configuration."""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import TaskError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.residual import Residual
from breaker.kinematics.tasks.task import Task


class PostureTask(Task):
    """Pull the joints toward ``q_ref``: ``dq = gain (q_ref - q)``, with a small weight.

    It resolves the redundancy left by the other tasks (and keeps the QP strictly convex).

    Args:
        q_ref: Reference joint positions (rad).
        weight: Cost weight per rad^2.
        gain: Fraction of the error to remove in one step, in (0, 1].

    Raises:
        TaskError: A parameter is out of range.
    """

    def __init__(self, q_ref: np.ndarray, weight: float = 1e-6, gain: float = 0.1):
        super().__init__(weight, gain)
        q = np.asarray(q_ref, dtype=float)
        if q.ndim != 1 or not np.all(np.isfinite(q)):
            raise TaskError("q_ref", q_ref, "a vector of finite joint angles (rad)")
        self.q_ref = q.copy()
        self._A: np.ndarray | None = None
        self._k = math.nan
        self._k_array = np.array(math.nan)

    def residual(self, configuration: Configuration) -> Residual:
        """``sqrt(w) (dq - gain (q_ref - q))``."""
        n = configuration.q.size
        if self._A is None or self._A.shape[0] != n:
            self._A = self._sqrt_w * np.eye(n)
            self._A.setflags(write=False)
        k = self._sqrt_w * self.gain
        if k != self._k:
            # a 0-d array multiplies a small array faster than a Python float (same product)
            self._k, self._k_array = k, np.array(k)
        return Residual(self._A, self._k_array * (configuration.q - self.q_ref))

    def error(self, configuration: Configuration) -> float:
        """Norm of ``q_ref - q`` (rad)."""
        return float(np.linalg.norm(self.q_ref - configuration.q))
