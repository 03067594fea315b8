"""The boom evaluated once per control cycle: :class:`BoomState` and its fast update.

:class:`StateUpdate` is a base class of :class:`~breaker.model.Boom` holding
:meth:`~StateUpdate.state`; use it through a boom: ``boom.state(q)``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, NamedTuple

import numba
import numpy as np
import pinocchio as pin

from breaker.model.actuator import Cylinder, RotaryMotor
from breaker.model.actuator_space import ActuatorSpace

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_TWO_PI = 2.0 * math.pi
# the compiled update's calls as module globals (one lookup each, not two)
_NDARRAY, _empty = np.ndarray, np.empty
_jacobian, _placement = pin.computeFrameJacobian, pin.updateFramePlacement
_gravity, _crba = pin.computeGeneralizedGravity, pin.crba
_F64 = np.dtype(np.float64)  # (arrays of native float64 share this one dtype object)
_new_tuple = tuple.__new__  # BoomState without its generated __new__'s Python call
# numpy.linalg.inv's kernel (a private module of numpy's; the public wrapper where it is missing)
_INV = getattr(getattr(np.linalg, "_umath_linalg", None), "inv", None) or (lambda a, signature: np.linalg.inv(a))
# A singular matrix comes back as NaN (raised below as LinAlgError); numpy's default error state
# would also print "invalid value encountered in inv" from here: that one message is silenced.
warnings.filterwarnings(
    "ignore", message="invalid value encountered in inv", category=RuntimeWarning, module=__name__
)


class BoomState(NamedTuple):
    """The model evaluated at one joint configuration (one control cycle's worth).

    Attributes:
        q: Joint positions (rad).
        tool_position: Tool tip in the base frame (m), shape (3,).
        tool_rotation: Tool frame orientation in the base frame, shape (3, 3).
        tool_axis: Unit tool axis in the base frame, shape (3,).
        pitch: Tool pitch phi in the boom plane (rad); -pi is vertical, pointing down. Measured
            about the lift joint's axis, unwrapped to within pi of its mid-range value.
        J_tool: Linear tool-tip Jacobian, world-aligned (m/rad), shape (3, n).
        J_task: Task Jacobian of (x, y, z, pitch), shape (4, n).
        gravity: Gravity torques G(q) (N m), shape (n,).
        mass_matrix: Joint-space inertia M(q), shape (n, n).
        strokes: Actuator strokes c (m or rad), shape (m,).
        J_c: Actuator Jacobian, c_dot = J_c q_dot, shape (m, n).
    """

    q: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    tool_axis: np.ndarray
    pitch: float
    J_tool: np.ndarray
    J_task: np.ndarray
    gravity: np.ndarray
    mass_matrix: np.ndarray
    strokes: np.ndarray
    J_c: np.ndarray


def stroke_laws(actuators: tuple[object, ...]) -> np.ndarray | None:
    """Per actuator (kind, joint, offset or gear, k, ab) for the compiled stroke kernels: kind
    1 a cylinder spanning exactly its joint (the law of cosines of its :class:`Triangle`), kind
    2 a motor; None if some cylinder is neither (its strokes need the eye frames).
    """
    rows = []
    for k, act in enumerate(actuators):
        if isinstance(act, Cylinder) and act.triangle is not None:
            law = act.triangle.law(k, act.index)
            rows.append((1.0, float(law.col), law.offset, law.k, law.ab))
        elif isinstance(act, RotaryMotor):
            rows.append((2.0, float(act.index), act.gear_ratio, 0.0, 0.0))
        else:
            return None
    return np.array(rows, dtype=float).reshape(-1, 5)


@numba.njit(cache=True)
def law_strokes(
    laws: np.ndarray, q: np.ndarray, c: np.ndarray, jc: np.ndarray
) -> None:  # pragma: no cover - compiled (tested through its callers)
    """Strokes ``c`` (m or rad) and J_c (the whole (m, n) array written) at ``q`` (rad) from
    :func:`stroke_laws`: the compiled form of :func:`~breaker.model.actuator.cosine_strokes`."""
    n = q.size
    for k in range(laws.shape[0]):
        col = int(laws[k, 1])
        for j in range(n):
            jc[k, j] = 0.0
        if laws[k, 0] == 1.0:
            angle = q[col] + laws[k, 2]
            ck = math.sqrt(laws[k, 3] - 2.0 * laws[k, 4] * math.cos(angle))
            c[k] = ck
            jc[k, col] = laws[k, 4] * math.sin(angle) / ck
        else:
            c[k] = laws[k, 2] * q[col]
            jc[k, col] = laws[k, 2]


SM_TRI, SM_MOTOR, SM_OTHER, SM_FOUR_BAR = 0.0, 1.0, 2.0, 3.0
N_SM = 12


def stroke_map_rows(boom: ActuatorSpace) -> tuple[np.ndarray, bool]:
    """Per actuator (kind, joint, constants) of the model's closed-form stroke map, one source
    of the constants: the law of cosines (offset, k, ab of ``Boom._tri``), a gear
    (``Boom._mot_gears``) or a four-bar linkage (``Boom._linked``: base eye, rocker pivot, pin
    radius and angle, rocker, coupler, dz, branch); and whether every actuator has one (otherwise
    the model's stroke map runs between the kernels)."""
    rows = np.zeros((len(boom.actuators), N_SM))
    rows[:, 0] = SM_OTHER
    for law in boom._tri:
        rows[law.row, :5] = (SM_TRI, law.col, law.offset, law.k, law.ab)
    for k, i, gear in boom._mot_gears:
        rows[k, :3] = (SM_MOTOR, i, gear)
    for k, i, fb in boom._linked:
        rows[k] = (SM_FOUR_BAR, i, *fb.base, *fb.pivot, fb.pin_radius, fb.pin_angle, fb.rocker, fb.coupler, fb.dz, fb.branch)
    return rows, bool(np.all(rows[:, 0] != SM_OTHER))


@numba.njit(cache=True)
def _four_bar(r: np.ndarray, theta: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:meth:`~breaker.model.linkage.FourBar.length_and_derivative` (the same statements) from a
    :func:`stroke_map_rows` row; NaN where the linkage cannot close or sits at a toggle point."""
    ex0, ey0, bx, by, rp, delta, l1, l2, dz, branch = r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11]
    a = theta + delta
    dx, dy = rp * math.cos(a), rp * math.sin(a)
    ex, ey = dx - bx, dy - by
    d2 = ex * ex + ey * ey
    d = math.sqrt(d2)
    a = (l1 * l1 - l2 * l2 + d2) / (2.0 * d)
    h2 = l1 * l1 - a * a
    if h2 < 0.0:
        return math.nan, math.nan
    h = branch * math.sqrt(h2)
    cx, cy = bx + (a * ex - h * ey) / d, by + (a * ey + h * ex) / d
    r1x, r1y = cx - bx, cy - by
    r2x, r2y = cx - dx, cy - dy
    rhs = r2x * -dy + r2y * dx
    det = r1x * r2y - r1y * r2x
    if abs(det) < 1e-12 * l1 * l2:
        return math.nan, math.nan
    dcx = -r1y * rhs / det
    dcy = r1x * rhs / det
    px, py = cx - ex0, cy - ey0
    c = math.sqrt(px * px + py * py + dz * dz)
    return c, (px * dcx + py * dcy) / c


@numba.njit(cache=True)
def strokes_kernel(SM: np.ndarray, q: np.ndarray, c: np.ndarray, jc: np.ndarray, with_jacobian: bool) -> bool:  # pragma: no cover - compiled
    """Strokes ``c`` (m or rad) at ``q`` (rad) and, ``with_jacobian``, the entries of J_c it
    knows (the rest left as they are) from :func:`stroke_map_rows`: the law of cosines, the gears
    and the four-bars (``cosine_strokes``, ``Boom.strokes_and_jacobian``, the same statements);
    False where a linkage cannot close (NaN strokes)."""
    ok = True
    for k in range(SM.shape[0]):
        i = int(SM[k, 1])
        kind = SM[k, 0]
        if kind == SM_TRI:
            angle = q[i] + SM[k, 2]
            ck = math.sqrt(SM[k, 3] - 2.0 * SM[k, 4] * math.cos(angle))
            c[k] = ck
            if with_jacobian:
                jc[k, i] = SM[k, 4] * math.sin(angle) / ck
        elif kind == SM_FOUR_BAR:
            ck, dk = _four_bar(SM[k], q[i])
            ok = ok and ck == ck
            c[k] = ck
            if with_jacobian:
                jc[k, i] = dk
        else:
            c[k] = SM[k, 2] * q[i]
            if with_jacobian:
                jc[k, i] = SM[k, 2]
    return ok


@numba.njit(cache=True)
def _state_kernel(
    j6: np.ndarray,
    T: np.ndarray,
    q: np.ndarray,
    table: np.ndarray,
    out: np.ndarray,
) -> float:  # pragma: no cover - compiled (tested through Boom.state)
    """J_task (rows 0-3), J_c (rows 4 to 4 + m) and the strokes (the rows after, flat) into
    ``out`` (a fresh (4 + m + r, n) array from the caller: a kernel returning an array it
    allocated costs a Python call to box it); returns the pitch (rad), NaN where a linkage cannot
    close. ``table``: the rows of :func:`stroke_map_rows`, then the pitch joint's column, the tool
    axis' column of ``T`` (-1: the axis ``R a`` of the local axis ``a`` in the row's columns 3-5,
    written into ``T``'s last row, which the caller does not hand out) and the pitch's reference
    (rad)."""
    n, m = q.size, table.shape[0] - 1
    sm = table[:m]
    col, ax, ref = int(table[m, 0]), int(table[m, 1]), table[m, 2]
    n0, n1, n2 = j6[3, col], j6[4, col], j6[5, col]
    for j in range(n):
        out[0, j] = j6[0, j]
        out[1, j] = j6[1, j]
        out[2, j] = j6[2, j]
        out[3, j] = n0 * j6[3, j] + n1 * j6[4, j] + n2 * j6[5, j]
    jc = out[4 : 4 + m]
    jc[:, :] = 0.0
    if not strokes_kernel(sm, q, out[4 + m :].ravel()[:m], jc, True):
        return math.nan
    if ax >= 0:
        a0, a1, a2 = T[0, ax], T[1, ax], T[2, ax]
    else:
        l0, l1, l2 = table[m, 3], table[m, 4], table[m, 5]
        a0 = T[0, 0] * l0 + T[0, 1] * l1 + T[0, 2] * l2
        a1 = T[1, 0] * l0 + T[1, 1] * l1 + T[1, 2] * l2
        a2 = T[2, 0] * l0 + T[2, 1] * l1 + T[2, 2] * l2
        T[3, 0], T[3, 1], T[3, 2] = a0, a1, a2
    pitch: float = math.atan2(a2, n0 * a1 - n1 * a0) - 0.5 * math.pi
    pitch += _TWO_PI * round((ref - pitch) / _TWO_PI)
    return pitch


def square_inverse(a: np.ndarray) -> np.ndarray:
    """The inverse of a square matrix: :func:`numpy.linalg.inv`'s own kernel (LAPACK ``gesv``
    on the identity, the same numbers) without its Python wrapper (type checks and an error
    state context, 3 us of a control cycle).

    Args:
        a: A float64 matrix, shape (n, n).

    Raises:
        numpy.linalg.LinAlgError: ``a`` is singular (an exactly zero pivot: the kernel returns
            NaN everywhere, as numpy's error state would have turned into this error).
        ValueError: ``a`` is not square.
    """
    out: np.ndarray = _INV(a, signature="d->d")
    if out.size and out.flat[0] != out.flat[0]:  # NaN
        raise np.linalg.LinAlgError("Singular matrix")
    return out


class StateUpdate(ActuatorSpace):
    """The once-per-cycle evaluation of a boom (a base class of :class:`~breaker.model.Boom`,
    which sets the attributes declared here)."""

    tool_frame: int
    _tool_axis_local: np.ndarray
    _pitch_col: int
    _pitch_ref: float

    def _init_state_constants(self) -> None:
        """Constants of :meth:`state`: the input shape, the tool axis column, the CRBA fill."""
        self._q_shape = (self.nq,)
        local = self._tool_axis_local
        unit = [k for k in range(3) if local[k] == 1.0 and np.count_nonzero(local) == 1]
        self._tool_axis_column = unit[0] if unit else -1
        m = pin.crba(self.model, self.data, self.neutral())
        self._crba_full = bool(np.allclose(m, m.T))
        # Pinocchio (>= 3) hands back G and M as fresh arrays, not views of its data: no copies
        g = pin.computeGeneralizedGravity(self.model, self.data, self.neutral())
        fresh = bool(m.flags.owndata and g.flags.owndata)
        # the compiled update where every actuator has a closed-form stroke map (the law of
        # cosines, a gear, a four-bar linkage)
        rows, closed = stroke_map_rows(self)
        self._state_laws = rows if closed and self.nq > 1 else None
        self._state_fast = self._crba_full
        n, k = self.nq, len(self.actuators)
        col = self._tool_axis_column
        # its output: J_task, J_c, then the strokes in one row (or, beyond n actuators, flat)
        self._state_shape = (4 + k + -(-k // n), n)
        row = 4 + k if k <= n else -1
        self._state_views = (  # indices of the fields in T and in the output
            (slice(None, 3), 3), (slice(None, 3), slice(None, 3)), (slice(None, 3), col) if col >= 0 else (3, slice(None, 3)),
            slice(None, 3), slice(None, 4), (row, slice(None, k)) if row >= 0 else None, slice(4, 4 + k),
        )  # fmt: skip
        self._state_args: tuple[Any, ...] | None = None
        if self._state_laws is not None:
            par = np.zeros((1, N_SM))
            par[0, :6] = (self._pitch_col, col, 0.0, *local)
            self._state_table = np.vstack([self._state_laws, par])
            if self._state_fast:  # what the compiled update reads, in one attribute
                self._state_args = (
                    self.model, self.data, self.tool_frame, self._state_shape, self._state_table, *self._state_views,
                    fresh,
                )
            q = self.neutral()
            j6 = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame, _WORLD)
            T = pin.updateFramePlacement(self.model, self.data, self.tool_frame).homogeneous
            _state_kernel(j6, T, q, self._state_table, np.empty(self._state_shape))

    def _set_pitch_ref(self, ref: float) -> None:
        """The pitch's reference (rad): :meth:`state` unwraps the pitch to within pi of it."""
        self._pitch_ref = float(ref)
        if self._state_laws is not None:
            self._state_table[-1, 2] = self._pitch_ref

    def state(self, q: np.ndarray) -> BoomState:
        """Evaluate the whole model at ``q``: tool pose and Jacobians, G, M, strokes and J_c.

        This is the once-per-control-cycle update. Strokes and J_c use the exact closed form of
        :class:`Triangle` for cylinders that span exactly their joint (the same geometry as the
        eye frames, tested against them) and the eye-frame Jacobians otherwise.
        """
        if type(q) is not _NDARRAY or q.dtype is not _F64 or q.shape != self._q_shape:
            q = self._q(q)
        laws = self._state_laws
        args = self._state_args
        if laws is not None and args is not None:
            # one compiled call for J_task, the strokes, J_c and the pitch (same formulas); the
            # fields are views of two fresh arrays (out, T) and two copies
            model, data, frame, shape, table, pos, rot, axis, j_tool, j_task, strokes, j_c, fresh = args
            j6 = _jacobian(model, data, q, frame, _WORLD)
            T = _placement(model, data, frame).homogeneous
            out = _empty(shape)
            pitch = _state_kernel(j6, T, q, table, out)
            if pitch == pitch:  # (NaN: a linkage that cannot close; the general path raises)
                g, mass = _gravity(model, data, q), _crba(model, data, q)
                return _new_tuple(BoomState, (
                    q.copy(), T[pos], T[rot], T[axis], pitch, out[j_tool], out[j_task],
                    g if fresh else g.copy(), mass if fresh else mass.copy(),
                    out[strokes] if strokes is not None else out[4 + len(laws) :].ravel()[: len(laws)], out[j_c],
                ))  # fmt: skip
        model, data = self.model, self.data
        j6 = pin.computeFrameJacobian(model, data, q, self.tool_frame, _WORLD)
        if self.nq == 1:  # Pinocchio hands back a flat (6,) array when n = 1
            j6 = j6.reshape(6, 1)
        # one fresh homogeneous matrix: the position, rotation and axis are views of it
        T = pin.updateFramePlacement(model, data, self.tool_frame).homogeneous
        rot = T[:3, :3]
        col = self._tool_axis_column
        axis = T[:3, col] if col >= 0 else rot @ self._tool_axis_local
        n = j6[3:, self._pitch_col]
        a0, a1, a2 = axis.tolist()
        n0, n1, _ = n.tolist()
        pitch = math.atan2(a2, n0 * a1 - n1 * a0) - 0.5 * math.pi
        pitch += _TWO_PI * round((self._pitch_ref - pitch) / _TWO_PI)
        j_task = j6[:4].copy()
        j_task[3] = n.dot(j6[3:])
        c, jc = self.strokes_and_jacobian(q)
        m = pin.crba(model, data, q)
        m = m.copy() if self._crba_full else np.triu(m) + np.triu(m, 1).T
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        return BoomState(q.copy(), T[:3, 3], rot, axis, pitch, j_task[:3], j_task, g, m, c, jc)

    def tool_pitch(self, q: np.ndarray) -> float:
        """The thesis' pitch phi (rad): angle of the tool in the boom plane; -pi is vertical.

        For booms of the thesis' structure phi = theta2 + theta3 + theta4.
        """
        return self.state(q).pitch

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of (x, y, z, pitch) of the tool, shape (4, n)."""
        return self.state(q).J_task

    def tool_wrench(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Task-space force F_x = J_x^-T tau: (Fx, Fy, Fz) in N and the pitch moment in N m.

        With more joints than the task (a hammer side-tilt) ``W^T tau`` with the right inverse
        ``W`` of :func:`breaker.model.task_inverse.task_right_inverse` (no side-tilt moment).
        """
        state = self.state(q)
        if state.J_task.shape[0] == state.J_task.shape[1]:
            return np.linalg.solve(state.J_task.T, np.asarray(tau, float))
        from breaker.model.task_inverse import (
            task_right_inverse,  # it imports Boom: no cycle at load
        )

        return np.asarray(task_right_inverse(self, state).T @ np.asarray(tau, float))  # type: ignore[arg-type]

    def combined_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J = J_x J_c^-1, mapping actuator velocities to task velocities (x, y, z, pitch); with
        several actuators on a joint J_x J_c^+ (for consistent actuator velocities)."""
        s = self.state(q)
        if s.J_c.shape[0] != s.J_c.shape[1]:
            return np.asarray(s.J_task @ np.linalg.pinv(s.J_c))
        return np.linalg.solve(s.J_c.T, s.J_task.T).T
