"""Joint rates and task forces of booms whose joints outnumber the task (x, y, z, pitch).

The task of the sequence is the tool tip position and its pitch in the boom plane: four
coordinates. A boom of the thesis' structure has four joints and its task Jacobian ``J_x``
(4 x n) is square. A boom with a fifth joint (a hammer side-tilt, rolling the hammer about an
axis in the boom plane) has one joint more than the task: ``J_x`` has a null space, and a
least-norm inverse would lean the hammer sideways to help the slew. The inverse here closes the
task with the coordinate the sequence holds at zero, the tool's side-tilt ``s = asin(n . a)``:
the angle of the tool axis ``a`` out of the boom plane (normal ``n``, the pitch joint's axis).
Joints before the pitch joint (the slew) turn ``n`` and ``a`` together and leave ``s``
unchanged; the others turn ``a`` at ``omega`` and ``ds/dt cos s = n . (omega x a) =
(a x n) . omega``: the side-tilt row is ``(a x n)^T J_omega`` over the pitch joint and those after
it, zero before. The augmented Jacobian ``[J_x; side-tilt row]`` is square for five joints; its
inverse's first four columns are a right inverse of ``J_x`` whose joint rates keep the side-tilt
still (and, transposed, the task force that joint torques balance with no side-tilt moment).
Booms with four joints get exactly ``J_x^-1`` (the same floating-point operations as before);
with more than five the augmented system is solved in the least-squares, least-norm sense.
"""

from __future__ import annotations

import numpy as np

from breaker.model.boom import Boom
from breaker.model.boom_state import BoomState

#: The task dimension: tool tip x, y, z (m) and pitch (rad).
TASK_DIM = 4


def side_tilt_row(boom: Boom, state: BoomState) -> np.ndarray:
    """The rate of the tool's side-tilt per joint rate, ``(a x n)^T J_omega`` from the pitch
    joint on, shape (n,) (rad/s per rad/s; ``cos s`` times it at a side-tilt ``s``)."""
    j6 = boom.tool_frame_jacobian(state.q)
    col = boom._pitch_col
    n = j6[3:, col] / np.linalg.norm(j6[3:, col])
    row = np.cross(state.tool_axis, n) @ j6[3:]
    row[:col] = 0.0
    return np.asarray(row)


def _augmented(boom: Boom, state: BoomState) -> np.ndarray:
    """``[J_x; side-tilt row]``: the task Jacobian closed with the side-tilt rate, (5, n)."""
    return np.vstack([state.J_task, side_tilt_row(boom, state)])


def task_right_inverse(boom: Boom, state: BoomState) -> np.ndarray:
    """A right inverse ``W`` of the task Jacobian (``J_x W = I``), shape (n, 4).

    ``W xd`` are joint rates (rad/s) of the task rate ``xd`` (m/s, rad/s) that keep the hammer's
    side-tilt still; ``W^T tau`` is the task force (N, N m) balancing the joint torques ``tau``.

    Raises:
        numpy.linalg.LinAlgError: The task Jacobian is singular (a ValueError).
    """
    J = state.J_task
    if J.shape[1] == TASK_DIM:
        return np.asarray(np.linalg.inv(J))
    aug = _augmented(boom, state)
    if aug.shape[0] == aug.shape[1]:
        return np.asarray(np.linalg.inv(aug)[:, :TASK_DIM])
    return np.asarray(np.linalg.pinv(aug)[:, :TASK_DIM])


def task_joint_rates(boom: Boom, state: BoomState, xd: np.ndarray) -> np.ndarray:
    """Joint rates (rad/s) of the task rate ``xd`` (m/s, rad/s), shape (n,); see
    :func:`task_right_inverse` (``J_x^-1 xd`` by a linear solve for four joints).

    Raises:
        numpy.linalg.LinAlgError: The task Jacobian is singular (a ValueError).
    """
    J = state.J_task
    if J.shape[1] == TASK_DIM:
        return np.asarray(np.linalg.solve(J, xd))
    return np.asarray(task_right_inverse(boom, state) @ np.asarray(xd, float))
