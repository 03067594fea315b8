"""Physically consistent rigid-body parameters through the log-Cholesky parametrisation.

A body's 10 parameters are physically realisable (a non-negative mass density exists: positive
mass, positive definite inertia, the triangle inequalities on its principal moments, and more)
exactly when its pseudo-inertia ``J = [[Sigma, h], [h^T, m]]`` with ``Sigma = tr(I)/2 1 - I``
is positive definite (Wensing, Kim and Slotine 2017). Writing ``J = U U^T`` with ``U`` upper
triangular, ``U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3],
[0, 0, 0, 1]]``, maps every real vector ``theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2,
t3)`` to a realisable body and back (Rucker and Wensing 2022). The identification optimises over
``theta``, so the result is feasible by construction instead of by hope. Pinocchio's
``LogCholeskyParameters`` gives the forward map and its Jacobian; the inverse is below.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from breaker.errors import IdentificationError

_FLIP = np.eye(4)[::-1]


def pseudo_inertia(phi: np.ndarray) -> np.ndarray:
    """The 4 x 4 pseudo-inertia of 10 dynamic parameters (kg, kg m, kg m^2)."""
    return np.asarray(pin.PseudoInertia.FromDynamicParameters(np.asarray(phi, float)).toMatrix())


def is_realisable(phi: np.ndarray, tol: float = 0.0) -> bool:
    """Whether 10 dynamic parameters are physically realisable (pseudo-inertia PD)."""
    j = pseudo_inertia(phi)
    return bool(np.min(np.linalg.eigvalsh(0.5 * (j + j.T))) > tol * max(1.0, float(np.abs(j).max())))


def to_log_cholesky(phi: np.ndarray, floor: float = 1e-9) -> np.ndarray:
    """Log-Cholesky parameters ``theta`` of 10 dynamic parameters.

    A parameter vector that is not realisable is first projected onto the realisable set by
    clipping the pseudo-inertia's eigenvalues to ``floor`` times its largest one.

    Raises:
        IdentificationError: The mass is not positive.
    """
    phi = np.asarray(phi, float)
    if not phi[0] > 0.0:
        raise IdentificationError("inertial parameters", f"mass must be positive (kg), got {phi[0]!r}")
    j = pseudo_inertia(phi)
    j = 0.5 * (j + j.T)
    w, vecs = np.linalg.eigh(j)
    if w.min() <= floor * w.max():
        j = (vecs * np.maximum(w, floor * w.max())) @ vecs.T
    lower = np.linalg.cholesky(_FLIP @ j @ _FLIP)
    u = _FLIP @ lower @ _FLIP
    scale = u[3, 3]
    alpha = np.log(scale)
    d = np.log(np.diag(u)[:3] / scale)
    return np.array(
        [alpha, *d, u[0, 1] / scale, u[1, 2] / scale, u[0, 2] / scale, *(u[:3, 3] / scale)]
    )


def from_log_cholesky(theta: np.ndarray) -> np.ndarray:
    """The 10 dynamic parameters of log-Cholesky parameters ``theta``."""
    return np.asarray(pin.LogCholeskyParameters(np.asarray(theta, float)).toDynamicParameters())


def log_cholesky_jacobian(theta: np.ndarray) -> np.ndarray:
    """d phi / d theta (10 x 10) at ``theta``."""
    return np.asarray(pin.LogCholeskyParameters(np.asarray(theta, float)).calculateJacobian())
