"""Planned motions of the sequence: how long a Cartesian or a joint-space move must take.

A move is a quintic; its duration is the shortest that keeps, sampled along the path, the joint
velocities and the actuator speeds the valves give within the allowed fraction.
"""

from __future__ import annotations

import numpy as np

from breaker.control.deadband import DeadbandCompensation
from breaker.control.sequence.assembly import PoseSolver
from breaker.control.sequence.config import SequenceConfig
from breaker.control.sequence.phase import Phase
from breaker.control.trajectory import Quintic, quintic_duration
from breaker.model import Boom
from breaker.model.task_inverse import task_joint_rates

#: The large moves between poses, where the motion adaptation (``SequenceConfig.motion_adaptation``)
#: learns and compensates: the tool travels in free air, only the valves and the boom's own load
#: answer the spools. Not the settle, the descent or the contact, where the valves' compensation
#: shapes the contact and slip evidence and the force loop.
LARGE_MOVES: frozenset[Phase] = frozenset({Phase.UNFOLD, Phase.MOVE, Phase.RETRACT, Phase.RETURN, Phase.FOLD})

#: The ends of a path are not sampled (speeds vanish there): first and last fraction checked.
_PATH_ENDS = (0.02, 0.98)


def speed_ratio(boom: Boom, valves: DeadbandCompensation, config: SequenceConfig, qd: np.ndarray, J_c: np.ndarray) -> float:
    """How far joint velocities ``qd`` (rad/s) exceed the allowed fraction of the joint limits
    and of the actuator speeds the valves give at full opening and nominal pressure drop."""
    frac = config.joint_speed_fraction
    cd = J_c @ qd
    v_pos, v_neg = valves.max_velocity()
    cap = np.where(cd >= 0.0, v_pos, v_neg)
    return max(float(np.max(np.abs(qd) / (frac * boom.v_max))), float(np.max(np.abs(cd) / (frac * cap))))


def cartesian_duration(
    boom: Boom,
    ik: PoseSolver,
    valves: DeadbandCompensation,
    config: SequenceConfig,
    travel_speed_m_s: float,
    start: np.ndarray,
    goal: np.ndarray,
    slew_hint: float,
) -> float:
    """Shortest quintic (s) from ``start`` to ``goal`` (x, y, z m, pitch rad) within the travel
    speed (m/s), the acceleration limit and, sampled along the path, the joint speeds."""
    cfg = config
    d = float(np.linalg.norm(goal[:3] - start[:3]))
    T = quintic_duration(d, travel_speed_m_s, cfg.cartesian_accel_m_s2, cfg.min_move_s)
    # joint speeds along the path at this duration: scale up where a joint would be too fast
    path = Quintic(start, goal, T)
    hint = slew_hint
    ratio = 0.0
    for tau in np.linspace(*_PATH_ENDS, cfg.path_check_samples):
        x, xd, _ = path.sample(tau * T)
        q = ik.solve(x[:3], float(x[3]), hint, True)
        hint = float(q[0])
        s = boom.state(q)
        qd = task_joint_rates(boom, s, xd)
        ratio = max(ratio, speed_ratio(boom, valves, cfg, qd, s.J_c))
    return T * max(1.0, ratio)


def joint_duration(
    boom: Boom, valves: DeadbandCompensation, config: SequenceConfig, q_from: np.ndarray, q_to: np.ndarray
) -> float:
    """Shortest quintic (s) from ``q_from`` to ``q_to`` (rad) within the allowed fraction of the
    joint velocity limits and, sampled along the path, of the actuator speeds."""
    cfg = config
    dq = np.abs(np.asarray(q_to) - np.asarray(q_from))
    v = cfg.joint_speed_fraction * boom.v_max
    T = max(quintic_duration(float(d), float(vm), float(vm), cfg.min_move_s) for d, vm in zip(dq, v, strict=True))
    path = Quintic(np.asarray(q_from, float), np.asarray(q_to, float), T)
    ratio = 0.0
    for tau in np.linspace(*_PATH_ENDS, cfg.path_check_samples):
        q, qd, _ = path.sample(tau * T)
        ratio = max(ratio, speed_ratio(boom, valves, cfg, qd, boom.state(q).J_c))
    return T * max(1.0, ratio)
