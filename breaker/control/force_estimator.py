"""Contact force estimation from chamber pressures, thesis Eq. 3.3.

``F_ext = J_x^-T ( J_c^T (p1 A1 - p2 A2) - G(q) [- M(q) a] )``, low-pass filtered. The result
is the task-space force (Fx, Fy, Fz in N, the pitch moment in N m) that the environment exerts
on the tool, in base-frame axes: a rock pushing the tool up gives Fz > 0.
"""

from __future__ import annotations

import math

import numpy as np

from breaker.errors import InvalidParameter
from breaker.model import Boom, BoomState
from breaker.model.task_inverse import task_right_inverse


class ForceEstimator:
    """Pressure-based tool force estimate with a first-order low-pass.

    Args:
        boom: The boom (actuator areas).
        dt: Update period (s).
        cutoff_hz: Low-pass corner frequency (Hz); ``None`` for no filtering.
        inertia: Subtract the inertial term M(q) a (needs ``a`` at each update).
    """

    def __init__(self, boom: Boom, dt: float, cutoff_hz: float | None = 5.0, inertia: bool = False):
        if not dt > 0.0:
            raise InvalidParameter("dt", dt, "positive (s)")
        if cutoff_hz is not None and not (cutoff_hz > 0.0 and cutoff_hz < 0.5 / dt):
            raise InvalidParameter("cutoff_hz", cutoff_hz, f"positive and below Nyquist {0.5 / dt:g} Hz")
        self.boom = boom
        self.dt = float(dt)
        self.inertia = inertia
        # Tustin discretisation of 1 / (s / w + 1)
        if cutoff_hz is None:
            self._alpha = 1.0
            self._beta = 0.0
        else:
            w = 2.0 * math.pi * cutoff_hz
            k = 2.0 / (w * dt)
            self._alpha = 1.0 / (1.0 + k)
            self._beta = (k - 1.0) / (k + 1.0)
        self._u_prev: np.ndarray | None = None
        self.raw = np.zeros(4)
        self.force = np.zeros(4)

    def reset(self) -> None:
        """Forget the filter state."""
        self._u_prev = None
        self.raw = np.zeros(4)
        self.force = np.zeros(4)

    def instantaneous(
        self,
        state: BoomState,
        p1: np.ndarray,
        p2: np.ndarray,
        a: np.ndarray | None = None,
        J_task_inv: np.ndarray | None = None,
    ) -> np.ndarray:
        """The unfiltered estimate (N, N m) for one sample, Eq. 3.3.

        Args:
            state: The model at the sample's joint positions.
            p1: Piston-side pressures (Pa).
            p2: Rod-side pressures (Pa).
            a: Joint accelerations (rad/s^2) for the inertial term.
            J_task_inv: The inverse of ``state.J_task`` when the caller has it already.
        """
        f = self.boom.piston_forces(p1, p2)
        tau = state.J_c.T @ f - state.gravity
        if self.inertia and a is not None:
            tau = tau - state.mass_matrix @ a
        # the force the environment exerts: tau_actuators + J^T F_ext = G (+ M a)
        if J_task_inv is None and state.J_task.shape[0] != state.J_task.shape[1]:
            J_task_inv = task_right_inverse(self.boom, state)  # more joints than the task
        if J_task_inv is not None:
            return np.asarray(-(J_task_inv.T @ tau))
        return np.asarray(-np.linalg.solve(state.J_task.T, tau))

    def update(
        self,
        state: BoomState,
        p1: np.ndarray,
        p2: np.ndarray,
        a: np.ndarray | None = None,
        J_task_inv: np.ndarray | None = None,
    ) -> np.ndarray:
        """Filter in one sample; returns the filtered estimate (N, N m)."""
        u = self.instantaneous(state, np.asarray(p1, float), np.asarray(p2, float), a, J_task_inv)
        self.raw = u
        if self._u_prev is None:
            self.force = u.copy()
        else:
            self.force = self._beta * self.force + self._alpha * (u + self._u_prev)
        self._u_prev = u
        return self.force
