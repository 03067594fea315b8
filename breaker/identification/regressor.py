"""The linear parametrisation of the boom's dynamics, thesis Eq. 2.13.

``tau = Y(q, v, a) phi``: the rigid-body part is Pinocchio's joint torque regressor on
``boom.model`` (10 parameters per body, ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz,
I_zz]`` in the body's joint frame, inertias about the joint origin); the friction part maps a
per-actuator Coulomb + viscous model through ``J_c^T`` (thesis section 2.2, the ``Y_f`` block),
optionally with separate coefficients for extension and retraction. Joint torques are the
actuator forces mapped through ``J_c^T``, so friction is an actuator-space force in N (cylinder)
or N m of the motor shaft (motor), against the stroke velocity in m/s (rad/s of the shaft).

The torque-difference form (thesis, after Tafazoli 1997) subtracts, for every joint whose
single child joint has a parallel axis, the child's row: ``tau_i - tau_{i+1}``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from breaker.errors import IdentificationError
from breaker.model import Boom

#: Names of Pinocchio's 10 dynamic parameters of one body, in its order.
INERTIAL_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


@dataclass(frozen=True)
class ParameterLayout:
    """Which column of the full regressor is which parameter.

    Attributes:
        bodies: Body (joint) names, one block of 10 inertial parameters each.
        actuators: Actuator names, one block of friction parameters each.
        directional: Separate friction for extension and retraction (4 per actuator:
            ``Fc+``, ``Fv+``, ``Fc-``, ``Fv-``) instead of 2 (``Fc``, ``Fv``).
        offsets: One more column per actuator, a constant force ``f0`` (N; N m): pressure
            sensor offsets, or anything else constant in actuator space. Not with
            ``directional`` (where it is the difference of the two Coulomb forces).
    """

    bodies: tuple[str, ...]
    actuators: tuple[str, ...]
    directional: bool = False
    offsets: bool = False

    @property
    def n_inertial(self) -> int:
        """Number of rigid-body parameters."""
        return 10 * len(self.bodies)

    @property
    def per_actuator(self) -> int:
        """Friction parameters per actuator."""
        return (4 if self.directional else 2) + (1 if self.offsets else 0)

    @property
    def n_friction(self) -> int:
        """Number of friction parameters."""
        return self.per_actuator * len(self.actuators)

    @property
    def size(self) -> int:
        """Total number of parameters."""
        return self.n_inertial + self.n_friction

    @property
    def positive(self) -> np.ndarray:
        """Which friction-block parameters must be positive (all but the offsets)."""
        per = [True] * (4 if self.directional else 2) + ([False] if self.offsets else [])
        return np.array(per * len(self.actuators), dtype=bool)

    @property
    def names(self) -> tuple[str, ...]:
        """One name per column, e.g. ``"boom.mx"`` or ``"lift_cylinder.Fc+"``."""
        out = [f"{b}.{p}" for b in self.bodies for p in INERTIAL_NAMES]
        kinds = ("Fc+", "Fv+", "Fc-", "Fv-") if self.directional else ("Fc", "Fv")
        kinds = (*kinds, "f0") if self.offsets else kinds
        out += [f"{a}.{k}" for a in self.actuators for k in kinds]
        return tuple(out)


def layout(boom: Boom, directional: bool = False, offsets: bool = False) -> ParameterLayout:
    """The parameter layout of ``boom``'s regressor.

    Raises:
        IdentificationError: Both ``directional`` and ``offsets``.
    """
    if directional and offsets:
        raise IdentificationError(
            "options 'directional' and 'offsets'", "cannot be combined: the offset is the difference of the directional Coulomb forces"
        )
    return ParameterLayout(tuple(boom.joint_names), tuple(boom.actuator_names), directional, offsets)


def inertial_parameters(boom: Boom) -> np.ndarray:
    """The model's own rigid-body parameters, stacked in regressor order, shape (10 nb,)."""
    return np.concatenate(
        [np.asarray(boom.model.inertias[j].toDynamicParameters()) for j in range(1, boom.model.njoints)]
    )


def rigid_body_regressor(boom: Boom, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Stacked joint torque regressor for samples ``q, v, a`` of shape (N, n).

    Returns:
        Array of shape (N, n, 10 nb): ``tau[k] = Y[k] @ phi``.
    """
    q, v, a = (np.atleast_2d(np.asarray(x, float)) for x in (q, v, a))
    model, data = boom.model, boom.data
    out = np.empty((q.shape[0], boom.nq, 10 * (model.njoints - 1)))
    for k in range(q.shape[0]):
        out[k] = pin.computeJointTorqueRegressor(model, data, q[k], v[k], a[k])
    return out


def actuator_jacobians(boom: Boom, q: np.ndarray) -> np.ndarray:
    """``J_c`` for every sample, shape (N, m, n)."""
    q = np.atleast_2d(np.asarray(q, float))
    return np.stack([boom.state(qk).J_c for qk in q])


def friction_regressor(
    jc: np.ndarray, c_dot: np.ndarray, directional: bool = False, offsets: bool = False
) -> np.ndarray:
    """The friction block ``J_c^T Y_f(c_dot)`` for N samples.

    Args:
        jc: Actuator Jacobians, shape (N, m, n).
        c_dot: Stroke velocities (m/s, rad/s of a motor shaft), shape (N, m).
        directional: Separate coefficients for extension (c_dot > 0) and retraction.
        offsets: Add a constant-force column per actuator.

    Returns:
        Array of shape (N, n, p m), p = 2 or 4, columns per actuator as in
        :attr:`ParameterLayout.names`: the force of ``Fc`` (N) acts along ``sign(c_dot)``, that
        of ``Fv`` (N s/m) is ``Fv c_dot``; retraction magnitudes are positive numbers.
    """
    jc = np.asarray(jc, float)
    c_dot = np.atleast_2d(np.asarray(c_dot, float))
    n_s, m, n = jc.shape
    s = np.sign(c_dot)
    if directional:
        pos = c_dot > 0.0
        neg = c_dot < 0.0
        per = np.stack([pos * 1.0, pos * c_dot, -(neg * 1.0), neg * c_dot], axis=-1)  # (N, m, 4)
    else:
        per = np.stack([s, c_dot], axis=-1)  # (N, m, 2)
    if offsets:
        per = np.concatenate([per, np.ones((*c_dot.shape, 1))], axis=-1)
    p = per.shape[-1]
    # column (k, i) of sample t is J_c[t, k, :] * per[t, k, i]
    out = jc.transpose(0, 2, 1)[:, :, :, None] * per[:, None, :, :]  # (N, n, m, p)
    result: np.ndarray = out.reshape(n_s, n, m * p)
    return result


def full_regressor(
    boom: Boom,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    directional: bool = False,
    jc: np.ndarray | None = None,
    offsets: bool = False,
) -> np.ndarray:
    """Rigid-body and friction regressor side by side, shape (N, n, size of the layout)."""
    q2 = np.atleast_2d(np.asarray(q, float))
    v2 = np.atleast_2d(np.asarray(v, float))
    jc = actuator_jacobians(boom, q2) if jc is None else jc
    c_dot = np.einsum("tkn,tn->tk", jc, v2)
    return np.concatenate(
        [rigid_body_regressor(boom, q2, v2, a), friction_regressor(jc, c_dot, directional, offsets)], axis=2
    )


def torque_difference_matrix(boom: Boom, tol: float = 1e-9) -> np.ndarray:
    """``D`` with ``D tau`` the torque-difference form (thesis section 2.2), shape (n, n).

    Row i is ``e_i - e_child`` when joint i has exactly one child joint and their axes are
    parallel (the planar lift/tilt/breaker chain), else ``e_i``. ``D`` is unit upper triangular
    in URDF order, hence invertible.
    """
    model = boom.model
    data = model.createData()
    pin.forwardKinematics(model, data, boom.neutral())
    d = np.eye(boom.nq)
    axes = {}
    for j in range(1, model.njoints):
        axes[j] = data.oMi[j].rotation @ _joint_axis(model, j)
    for j in range(1, model.njoints):
        children = [k for k in range(1, model.njoints) if model.parents[k] == j]
        if len(children) == 1 and np.linalg.norm(np.cross(axes[j], axes[children[0]])) < tol:
            d[model.joints[j].idx_v, model.joints[children[0]].idx_v] = -1.0
    return d


def _joint_axis(model: pin.Model, j: int) -> np.ndarray:
    jm = model.joints[j]
    short = jm.shortname()
    if short.startswith("JointModelR") and short[-1] in "XYZ" and len(short) == len("JointModelRX"):
        axis = np.zeros(3)
        axis["XYZ".index(short[-1])] = 1.0
        return axis
    if short == "JointModelRevoluteUnaligned":
        return np.array(jm.extract().axis, dtype=float)
    raise IdentificationError(f"joint '{model.names[j]}'", f"{short} is not a revolute joint")
