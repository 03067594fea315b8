"""Synthetic experiment logs from a known model: for testing the identification chain.

Joint torques are ``boom.rnea(q, v, a)`` along a trajectory plus the seal friction of the
URDF's ``breaker:friction`` (Stribeck curve, :class:`breaker.model.hydraulics.FrictionParams`)
mapped through ``J_c^T``. The actuator force is split into chamber pressures, the unloaded side held
at ``back_pressure``; then encoder quantisation and pressure noise are added.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from breaker.identification.log import ExperimentLog
from breaker.model import Boom
from breaker.model.actuator import forces_for_torques


def true_torques(boom: Boom, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid-body + friction joint torques (N m) and actuator forces (N; N m) along samples."""
    hyd = boom.hydraulics
    tau = np.empty_like(q)
    f = np.empty((q.shape[0], len(boom.actuators)))
    for k in range(q.shape[0]):
        jc = boom.state(q[k]).J_c
        c_dot = jc @ v[k]
        fric = np.array([act.friction.force(float(cd)) for act, cd in zip(hyd.actuators, c_dot, strict=True)])
        rb = boom.rnea(q[k], v[k], a[k])
        f[k] = forces_for_torques(jc, rb) + fric
        tau[k] = rb + jc.T @ fric
    return tau, f


def synthetic_log(
    boom: Boom,
    trajectory: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    duration: float,
    dt: float = 0.01,
    encoder_resolution: float = 2.0 * np.pi / 2**16,
    pressure_noise: float = 0.3e5,
    back_pressure: float = 3.0e6,
    seed: int = 0,
) -> ExperimentLog:
    """A log of ``boom`` following ``trajectory`` (times -> q, v, a), with sensor noise.

    Args:
        boom: The true boom (its URDF's inertials and friction make the data).
        trajectory: Maps sample times (s) to joint positions, velocities and accelerations.
        duration: Length (s).
        dt: Sample period (s).
        encoder_resolution: Encoder quantisation step (rad); 0 for none.
        pressure_noise: Standard deviation of the pressure noise (Pa).
        back_pressure: Pressure of the unloaded chamber (Pa).
        seed: Random seed of the noise.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, dt)
    q, v, a = trajectory(t)
    _, f = true_torques(boom, q, v, a)
    # the loaded side carries the force, the other stays at the back pressure
    p1, p2 = boom.piston_pressures(f, back_pressure)
    p1 = p1 + rng.normal(0.0, pressure_noise, p1.shape)
    p2 = p2 + rng.normal(0.0, pressure_noise, p2.shape)
    qm = np.round(q / encoder_resolution) * encoder_resolution if encoder_resolution > 0 else q
    return ExperimentLog(t, qm, p1, p2, np.full(t.size, ""), np.zeros(t.size, bool), boom.name)
