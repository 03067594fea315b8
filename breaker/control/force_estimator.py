"""Contact force estimation from chamber pressures, thesis Eq. 3.3.

``F_ext = J_x^-T ( J_c^T (p1 A1 - p2 A2) - G(q) [- M(q) a] )``, low-pass filtered. The result
is the task-space force (Fx, Fy, Fz in N, the pitch moment in N m) that the environment exerts
on the tool, in base-frame axes: a rock pushing the tool up gives Fz > 0.

While the hammer runs the pressures carry its blows at ``<breaker:hammer blow_frequency>``: a
first-order low-pass at ``f_c`` passes ``1 / sqrt(1 + (f_b / f_c)^2)`` of them (64 % of a 6 Hz
blow at 5 Hz). An optional notch at the blow frequency (:func:`blow_notch`) removes them
exactly (a Tustin notch prewarped to ``f_b``) while it adds little lag below it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from breaker.errors import InvalidParameter
from breaker.model import Boom, BoomState
from breaker.model.task_inverse import task_right_inverse


def blow_notch(blow_frequency: float, width: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The discrete notch ``(s^2 + w^2) / (s^2 + 2 width w s + w^2)`` at ``w = 2 pi f_b``, Tustin
    prewarped so its zero sits exactly at the blow frequency: numerator and denominator in
    ``z^-1`` (3 each, ``den[0] = 1``).

    Args:
        blow_frequency: The hammer's blow frequency f_b (Hz), below Nyquist.
        width: The notch's damping ratio (1): its -3 dB band is about ``2 width f_b`` wide.
        dt: Sample period (s).

    Raises:
        InvalidParameter: A value is out of range.
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        raise InvalidParameter("dt", dt, "positive (s)")
    if not (0.0 < blow_frequency < 0.5 / dt):
        raise InvalidParameter("blow_frequency", blow_frequency, f"positive and below Nyquist {0.5 / dt:g} Hz")
    if not (width > 0.0 and math.isfinite(width)):
        raise InvalidParameter("width", width, "finite and positive (damping ratio of the notch)")
    wa = 2.0 / dt * math.tan(math.pi * blow_frequency * dt)  # prewarped
    num, den = signal.bilinear([1.0, 0.0, wa * wa], [1.0, 2.0 * width * wa, wa * wa], fs=1.0 / dt)
    return np.asarray(num, float) / den[0], np.asarray(den, float) / den[0]


class ForceEstimator:
    """Pressure-based tool force estimate with a first-order low-pass.

    Args:
        boom: The boom (actuator areas).
        dt: Update period (s).
        cutoff_hz: Low-pass corner frequency (Hz); ``None`` for no filtering.
        inertia: Subtract the inertial term M(q) a (needs ``a`` at each update).
        notch_width: With a value, the low-passed estimate also passes a notch at the boom's
            blow frequency (:func:`blow_notch`, this its damping ratio); None for none.
    """

    def __init__(
        self, boom: Boom, dt: float, cutoff_hz: float | None = 5.0, inertia: bool = False, notch_width: float | None = None
    ):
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
        self._notch = None if notch_width is None else blow_notch(boom.hydraulics.hammer.blow_frequency, notch_width, dt)
        self._u_prev: np.ndarray | None = None
        self._n = np.zeros((2, 4))  # the notch's DF-II-T state
        self._low = np.zeros(4)
        self.raw = np.zeros(4)
        self.force = np.zeros(4)

    def reset(self) -> None:
        """Forget the filter state."""
        self._u_prev = None
        self._n[:] = 0.0
        self._low = np.zeros(4)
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
            self._low = u.copy()
            if self._notch is not None:  # the notch starts at its steady state for this input
                b, a = self._notch
                self._n[1] = (b[2] - a[2]) * u
                self._n[0] = (b[1] - a[1]) * u + self._n[1]
        else:
            self._low = self._beta * self._low + self._alpha * (u + self._u_prev)
        self._u_prev = u
        if self._notch is None:
            self.force = self._low
            return self.force
        b, a = self._notch
        x = self._low
        y = b[0] * x + self._n[0]
        self._n[0] = b[1] * x - a[1] * y + self._n[1]
        self._n[1] = b[2] * x - a[2] * y
        self.force = y
        return self.force
