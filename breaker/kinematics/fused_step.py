"""The standard (vertical-hammer) QP IK step fused into two compiled kernels.

:meth:`QpIK.vertical <breaker.kinematics.QpIK.vertical>` poses the same problem every control
cycle: position, vertical-axis and posture tasks; joint and velocity boxes; stroke rows, optional
stroke-rate rows and an optional floor row. Built from the task and limit objects, one step
costs some 25 numpy and Pinocchio calls; :class:`FusedVertical` forms the same QP (the normal
equations ``H``, ``c``, the box and the stacked rows ``G``, ``h`` in :class:`LimitStack`'s
layout, and the strokes and J_c by the law of cosines where the boom allows it) in one call
of :func:`assemble`, and after the QP solve holds the box and rate rows and runs the
second-order end-point test in one call of :func:`finish`. Everything else (a start outside a
limit, a step that must be cut back, a failed solve) stays with :class:`QpIK`'s general code,
which the fused path hands the same arrays.

The results equal the general path's up to the rounding of the sums in ``H`` (same terms, other
order): ``tests/test_ik_fused.py`` compares both. The kernels are numba-compiled with
``cache=True`` and run once on construction, so no compilation happens in a control loop.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba
import numpy as np
import pinocchio as pin

from breaker.kinematics.limits import (
    FloorLimit,
    JointLimit,
    Limit,
    StrokeLimit,
    StrokeRateLimit,
    VelocityLimit,
)
from breaker.kinematics.tasks import AxisTask, PositionTask, PostureTask, Task
from breaker.model import Boom
from breaker.model.boom_state import law_strokes, stroke_laws

if TYPE_CHECKING:
    from breaker.kinematics.qp_ik import QpIK

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

# The kernels' data: one float64 buffer ``W`` (constants, parameters and outputs) whose parts
# start at the offsets in the int64 array ``L`` (few arguments: numba's dispatch costs ~0.2 us
# per array argument).
(_N, _M, _NR, _NS, _LAWS, _BOX, _STROKES, _RATES, _AXLOC, _P, _AXT, _QREF, _H, _F, _UP, _LO, _G,
 _C, _JC, _COEF, _HMIN, _N_OFFSETS) = range(22)  # fmt: skip
# scalars at W[L[_P]:]
_SQRT_DAMPING, _SW_POS, _K_POS, _SW_AXIS, _K_AXIS, _SW_POST, _K_POST, _DT, _Z_MIN, _FLOOR_ON = (
    range(10)
)
_N_PARAMS = 10
# nonlinear-limit bounds at W[L[_COEF]:]: stroke and floor linearisation coefficients and
# gradient bounds (inf: none known)
_STROKE_COEF, _STROKE_SLOPE, _FLOOR_COEF, _FLOOR_SLOPE = range(4)


@numba.njit(cache=True)
def assemble(
    J6: np.ndarray, T: np.ndarray, q: np.ndarray, target: np.ndarray, W: np.ndarray, L: np.ndarray
) -> tuple[bool, float]:  # pragma: no cover - compiled (tested through QpIK)
    """Form one vertical step's QP in ``W``.

    Reads the tool frame Jacobian ``J6`` (6, n, world-aligned), its homogeneous matrix ``T``,
    the joint positions ``q`` (rad), the tool tip target (m) and, in ``W``: per actuator
    (kind, joint, offset or gear, k, ab), kind 1 a law of cosines, 2 a motor, 0 neither (then
    the strokes ``c`` and ``J_c`` are given in ``W``, else written there); the joint limits
    and velocity limits (3, n); the stroke limit rows (actuator, lower, upper); the stroke rate
    rows (actuator, extend, retract); the tool axis in the tool frame; the scalars; the
    commanded axis and the posture reference. Writes ``H``, ``f``, and daqp's bound layout:
    ``upper = [ub, h]``, ``lower = [lb, -inf]`` for ``lb <= dq <= ub``, ``G dq <= h`` (rate
    rows, stroke rows, the floor row), and the smallest ``h``.

    Returns:
        True if the joints start outside their limits (``lb``, ``ub`` are then not valid),
        and the smallest ``h``.
    """
    n, m, nr, ns = L[_N], L[_M], L[_NR], L[_NS]
    laws = W[L[_LAWS] : L[_LAWS] + 5 * m].reshape((m, 5))
    q_box = W[L[_BOX] : L[_BOX] + 3 * n].reshape((3, n))
    strokes = W[L[_STROKES] : L[_STROKES] + 3 * ns].reshape((ns, 3))
    rates = W[L[_RATES] : L[_RATES] + 3 * nr].reshape((nr, 3))
    axis_local = W[L[_AXLOC] : L[_AXLOC] + 3]
    p = W[L[_P] : L[_P] + _N_PARAMS]
    axis_target = W[L[_AXT] : L[_AXT] + 3]
    q_ref = W[L[_QREF] : L[_QREF] + n]
    H = W[L[_H] : L[_H] + n * n].reshape((n, n))
    f = W[L[_F] : L[_F] + n]
    rows = 2 * nr + 2 * ns + (1 if p[_FLOOR_ON] != 0.0 else 0)
    upper = W[L[_UP] : L[_UP] + n + rows]
    lower = W[L[_LO] : L[_LO] + n + rows]
    G = W[L[_G] : L[_G] + rows * n].reshape((rows, n))
    c = W[L[_C] : L[_C] + m]
    jc = W[L[_JC] : L[_JC] + m * n].reshape((m, n))
    if m and laws[0, 0] != 0.0:
        law_strokes(laws, q, c, jc)
    # tool axis
    x = np.empty(3)
    for i in range(3):
        x[i] = T[i, 0] * axis_local[0] + T[i, 1] * axis_local[1] + T[i, 2] * axis_local[2]
    # task rows: position (3), axis (3); damping and posture are diagonal
    sw, kp = p[_SW_POS], p[_K_POS]
    sa, ka = p[_SW_AXIS], p[_K_AXIS]
    A = np.empty((6, n))
    b = np.empty(6)
    for r in range(3):
        for j in range(n):
            A[r, j] = sw * J6[r, j]
        b[r] = kp * (T[r, 3] - target[r])
    a0, a1, a2 = sa * x[0], sa * x[1], sa * x[2]
    for j in range(n):
        w0, w1, w2 = J6[3, j], J6[4, j], J6[5, j]
        A[3, j] = a2 * w1 - a1 * w2
        A[4, j] = -a2 * w0 + a0 * w2
        A[5, j] = a1 * w0 - a0 * w1
    for r in range(3):
        b[3 + r] = ka * (x[r] - axis_target[r])
    sd, sp, kq = p[_SQRT_DAMPING], p[_SW_POST], p[_K_POST]
    diag = sd * sd + sp * sp
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for r in range(6):
                s += A[r, i] * A[r, j]
            if i == j:
                s += diag
            H[i, j] = s
            H[j, i] = s
        s = 0.0
        for r in range(6):
            s += A[r, i] * b[r]
        f[i] = s + sp * (kq * (q[i] - q_ref[i]))
    # box: joint limits (a start outside them is left to the general code) and velocities
    dt = p[_DT]
    violated = False
    for i in range(n):
        lo = q_box[0, i] - q[i]
        hi = q_box[1, i] - q[i]
        if lo > 0.0 or hi < 0.0:
            violated = True
        v = q_box[2, i] * dt
        lower[i] = lo if lo > -v else -v
        upper[i] = hi if hi < v else v
    # rows: rates (+, then -), strokes (+, then -), floor
    h = upper[n:]
    for k in range(nr):
        a = int(rates[k, 0])
        for j in range(n):
            G[k, j] = jc[a, j]
            G[nr + k, j] = -jc[a, j]
        h[k] = rates[k, 1] * dt
        h[nr + k] = rates[k, 2] * dt
    o = 2 * nr
    for k in range(ns):
        a = int(strokes[k, 0])
        for j in range(n):
            G[o + k, j] = jc[a, j]
            G[o + ns + k, j] = -jc[a, j]
        h[o + k] = strokes[k, 2] - c[a]
        h[o + ns + k] = -strokes[k, 1] + c[a]
    o += 2 * ns
    if rows > o:
        for j in range(n):
            G[o, j] = -J6[2, j]
        h[o] = T[2, 3] - p[_Z_MIN]
    h_min = math.inf
    for k in range(rows):
        if h[k] < h_min:
            h_min = h[k]
    W[L[_HMIN]] = h_min
    return violated, h_min


@numba.njit(cache=True)
def finish(
    dq: np.ndarray, q0: np.ndarray, W: np.ndarray, L: np.ndarray, out: np.ndarray
) -> int:  # pragma: no cover - compiled
    """Hold the box and the rate rows, take the step and test it (a step from inside every
    limit, the joint limits active): :meth:`ExactCheck._hold_rates`, the end point's joint clip
    and the second-order test of :meth:`QpIK.step` in one call, on the QP that
    :func:`assemble` left in ``W``.

    Writes the held step, the end point and the step taken into the rows of ``out`` (3, n),
    a fresh array from the caller (a kernel returning an array it allocated costs a Python
    call to box it).

    Returns:
        0 if the step provably holds every limit, else 1 (check its end point).
    """
    n, nr, ns = L[_N], L[_NR], L[_NS]
    p = W[L[_P] : L[_P] + _N_PARAMS]
    floor_on = p[_FLOOR_ON] != 0.0
    rows = 2 * nr + 2 * ns + (1 if floor_on else 0)
    q_box = W[L[_BOX] : L[_BOX] + 3 * n].reshape((3, n))
    upper = W[L[_UP] : L[_UP] + n + rows]
    lower = W[L[_LO] : L[_LO] + n]
    h = upper[n:]
    G = W[L[_G] : L[_G] + rows * n].reshape((rows, n))
    bounds = W[L[_COEF] : L[_COEF] + 4]
    h_min = W[L[_HMIN]]
    held, q1, step = out[0], out[1], out[2]
    for i in range(n):
        v = dq[i]
        v = v if v > lower[i] else lower[i]
        held[i] = v if v < upper[i] else upper[i]
    n_rate = 2 * nr
    if n_rate:
        ratio = math.inf
        for k in range(n_rate):
            g = 0.0
            for j in range(n):
                g += G[k, j] * held[j]
            if g > h[k]:
                ratio = min(ratio, h[k] / g)
        if ratio < math.inf:
            ratio = max(0.0, ratio)
            for i in range(n):
                held[i] *= ratio
    l1 = 0.0
    for i in range(n):
        v = q0[i] + held[i]
        v = v if v > q_box[0, i] else q_box[0, i]
        v = v if v < q_box[1, i] else q_box[1, i]
        q1[i] = v
        step[i] = v - q0[i]
        l1 += abs(step[i])
    # the second-order test: stroke rows, then the floor row
    coef, slope = bounds[_STROKE_COEF], bounds[_STROKE_SLOPE]
    if floor_on:
        if coef != math.inf:
            coef = max(coef, bounds[_FLOOR_COEF])
        slope = max(slope, bounds[_FLOOR_SLOPE])
        if bounds[_FLOOR_COEF] == math.inf:
            coef = math.inf
    if coef == math.inf:  # no bound known: the end point must be evaluated
        return 1
    worst = max(0.0, coef * l1 * l1)
    if h_min - slope * l1 >= worst:
        return 0
    lowest = math.inf
    for k in range(n_rate, rows):
        g = 0.0
        for j in range(n):
            g += G[k, j] * step[j]
        lowest = min(lowest, h[k] - g)
    return 0 if lowest >= worst else 1


def _laws(boom: Boom) -> np.ndarray:
    """:func:`~breaker.model.boom_state.stroke_laws` of ``boom``; one row of kind 0 if some
    cylinder is not a law of cosines (the strokes then come from the boom)."""
    laws = stroke_laws(boom.actuators)
    return np.zeros((1, 5)) if laws is None else laws


def _standard(
    tasks: list[Task], limits: list[Limit]
) -> tuple[PositionTask, AxisTask, PostureTask, StrokeRateLimit | None, FloorLimit | None] | None:
    """The parts of a :meth:`QpIK.vertical` problem, or None if ``tasks`` and ``limits`` are
    not one (in its order)."""
    kinds = [type(t) for t in tasks]
    if kinds != [PositionTask, AxisTask, PostureTask]:
        return None
    lims = list(limits)
    if [type(x) for x in lims[:3]] != [JointLimit, StrokeLimit, VelocityLimit]:
        return None
    rest = lims[3:]
    rate = rest.pop(0) if rest and type(rest[0]) is StrokeRateLimit else None
    floor = rest.pop(0) if rest and type(rest[0]) is FloorLimit else None
    if rest:
        return None
    pos, axis, post = tasks
    assert isinstance(pos, PositionTask) and isinstance(axis, AxisTask)
    assert isinstance(post, PostureTask)
    assert rate is None or isinstance(rate, StrokeRateLimit)
    assert floor is None or isinstance(floor, FloorLimit)
    return pos, axis, post, rate, floor


class FusedVertical:
    """The fused form of a :meth:`QpIK.vertical` step (see the module docstring).

    Built by :meth:`make`, which returns None when the IK is not the standard problem; each
    cycle :meth:`usable` says whether it still is (no limit but the floor switched off), then
    :meth:`assemble` and :meth:`finish` replace the general code's parts. The commanded axis
    and the posture reference are read again when :meth:`AxisTask.set_axis` or a new
    ``PostureTask.q_ref`` replaced them (not after a change in place).
    """

    def __init__(
        self,
        ik: QpIK,
        parts: tuple[PositionTask, AxisTask, PostureTask, StrokeRateLimit | None, FloorLimit | None],
    ):
        boom = ik.boom
        self.ik = ik
        self.position, self.axis, self.posture, self.rate, self.floor = parts
        self._joint, self._stroke, self._velocity = ik.limits[:3]
        assert isinstance(self._joint, JointLimit) and isinstance(self._stroke, StrokeLimit)
        assert isinstance(self._velocity, VelocityLimit)
        n, m = boom.nq, len(boom.actuators)
        self.n = n
        self._model, self._data, self._frame = boom.model, ik._data, boom.tool_frame
        laws = _laws(boom)
        self._general = m > 0 and laws[0, 0] == 0.0
        s = self._stroke
        strokes = np.array(
            [(float(r), lo, hi) for r, lo, hi in zip(s.rows, s.lower, s.upper, strict=True)]
        ).reshape(-1, 3)
        r = self.rate
        rates = (
            np.zeros((0, 3))
            if r is None
            else np.array(
                [(float(k), e, t) for k, e, t in zip(r.rows, r.extend_m_s, r.retract_m_s, strict=True)]
            ).reshape(-1, 3)
        )
        nr, ns = rates.shape[0], strokes.shape[0]
        rows = 2 * nr + 2 * ns + 1  # with the floor row
        #: Rate rows (first in ``G``); no linear state rows follow, so also the state rows' start.
        self.n_rate = 2 * nr
        self._rows = {False: rows - 1, True: rows}
        sizes = [
            0, 0, 0, 0, laws.size, 3 * n, strokes.size, rates.size, 3, _N_PARAMS, 3, n, n * n,
            n, n + rows, n + rows, rows * n, m, m * n, 4, 1,
        ]  # fmt: skip
        offsets = np.cumsum([0, *sizes])
        L = offsets[:_N_OFFSETS].astype(np.int64)
        L[_N], L[_M], L[_NR], L[_NS] = n, m, nr, ns
        self._L = L
        self._W = W = np.zeros(int(offsets[-1]))

        def part(k: int, shape: tuple[int, ...]) -> np.ndarray:
            return W[L[k] : L[k] + int(np.prod(shape))].reshape(shape)

        part(_LAWS, laws.shape)[:] = laws
        self._box = part(_BOX, (3, n))
        self._box[:] = (self._joint.lower, self._joint.upper, self._velocity.v_max)
        part(_STROKES, strokes.shape)[:] = strokes
        part(_RATES, rates.shape)[:] = rates
        part(_AXLOC, (3,))[:] = ik.stroke_map.tool_axis_local
        self._p = part(_P, (_N_PARAMS,))
        self._axis_target = part(_AXT, (3,))
        self._q_ref = part(_QREF, (n,))
        self._bounds = part(_COEF, (4,))
        self._seen: tuple[object, object] = (None, None)
        self._key: tuple[float, ...] = ()
        #: This cycle's QP (views of ``W``; the QP backends copy what they keep).
        self.H = part(_H, (n, n))
        self.f = part(_F, (n,))
        self._upper = part(_UP, (n + rows,))
        self._lower = part(_LO, (n + rows,))
        self._lower[n:] = -1e20  # daqp's "no lower bound"
        self.lb, self.ub = self._lower[:n], self._upper[:n]
        G = part(_G, (rows, n))
        # per floor state: G, h, upper, lower
        self._qp = {
            on: (
                G[: self._rows[on]],
                self._upper[n : n + self._rows[on]],
                self._upper[: n + self._rows[on]],
                self._lower[: n + self._rows[on]],
            )
            for on in (False, True)
        }
        self._on = False
        self._c = part(_C, (m,))
        self._jc = part(_JC, (m, n))
        self._bounds_of: bool | None = None
        self.warm_up()

    @classmethod
    def make(cls, ik: QpIK) -> FusedVertical | None:
        """The fused step of ``ik``, or None if its tasks and limits are not the standard ones."""
        parts = _standard(ik.tasks, ik.limits)
        return None if parts is None else cls(ik, parts)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) and run both kernels once, at the neutral
        posture, so that no compilation happens in a control loop."""
        q = self.ik.boom.neutral()
        self.assemble(q, 0.01)
        finish(np.zeros(self.n), q, self._W, self._L, np.empty((3, self.n)))

    def usable(self) -> bool:
        """Whether the IK's limits are still the standard problem's (only the floor may be
        switched off)."""
        return bool(
            self._joint.active
            and self._stroke.active
            and self._velocity.active
            and (self.rate is None or self.rate.active)
        )

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """This cycle's ``G``, ``h`` (written by :meth:`assemble`)."""
        G, h, _, _ = self._qp[self._on]
        return G, h

    def bounds(self) -> tuple[np.ndarray, np.ndarray, int]:
        """The QP in daqp's layout: ``upper = [ub, h]``, ``lower = [lb, -inf]`` and the number
        of simple bounds (written by :meth:`assemble`)."""
        _, _, upper, lower = self._qp[self._on]
        return upper, lower, self.n

    def _refresh(self, dt: float) -> None:
        """The scalar parameters, the axis and posture references and the nonlinear limits'
        bounds, when a weight, gain, dt, the floor or a reference changed."""
        pos, axis, post, floor = self.position, self.axis, self.posture, self.floor
        on = floor is not None and floor.active
        key = (
            self.ik.damping, pos.weight, pos.gain, axis.weight, axis.gain, post.weight,
            post.gain, dt, floor.z_min if floor is not None else 0.0, float(on),
        )  # fmt: skip
        if key != self._key:
            p = self._p
            # a task of weight 0 is skipped by the general code: here it adds exact zeros
            p[_SQRT_DAMPING] = math.sqrt(self.ik.damping)
            p[_SW_POS] = pos._sqrt_w if pos.weight > 0.0 else 0.0
            p[_K_POS] = p[_SW_POS] * pos.gain
            p[_SW_AXIS] = axis._sqrt_w if axis.weight > 0.0 else 0.0
            p[_K_AXIS] = p[_SW_AXIS] * axis.gain
            p[_SW_POST] = post._sqrt_w if post.weight > 0.0 else 0.0
            p[_K_POST] = p[_SW_POST] * post.gain
            p[_DT] = dt
            p[_Z_MIN] = key[8]
            p[_FLOOR_ON] = key[9]
            self._on = on
            self._key = key
            b = self._bounds
            b[_STROKE_COEF] = _or_inf(self._stroke.linearization_bound(1.0))
            b[_STROKE_SLOPE] = _or_inf(self._stroke.gradient_bound())
            if floor is not None:
                b[_FLOOR_COEF] = _or_inf(floor.linearization_bound(1.0))
                b[_FLOOR_SLOPE] = _or_inf(floor.gradient_bound())
        seen_axis, seen_ref = self._seen
        if axis.axis is not seen_axis or post.q_ref is not seen_ref:
            self._axis_target[:] = axis.axis
            self._q_ref[:] = post.q_ref
            self._seen = (axis.axis, post.q_ref)

    def assemble(self, q: np.ndarray, dt: float) -> tuple[bool, float]:
        """Form the QP at ``q`` (a float64 (n,) array) over ``dt`` (s) into :attr:`H`,
        :attr:`f`, :attr:`lb`, :attr:`ub` and :meth:`rows`.

        Returns:
            True if the joints start outside their limits (the box is then the general
            code's to form), and the smallest ``h`` (inf without rows).
        """
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._frame, _WORLD)
        if self.n == 1:
            J6 = J6.reshape(6, 1)
        T = pin.updateFramePlacement(self._model, self._data, self._frame).homogeneous
        if self._general:
            self._c[:], self._jc[:] = self.ik.stroke_map.strokes_and_jacobian(q)
        self._refresh(dt)
        out: tuple[bool, float] = assemble(J6, T, q, self.position.target, self._W, self._L)
        return out

    def finish(self, dq: np.ndarray, q0: np.ndarray) -> tuple[int, np.ndarray]:
        """:func:`finish` on this cycle's QP (a start inside every limit): 0 if the step holds
        (else 1) and the held step, the end point and the step taken, as rows."""
        out = np.empty((3, self.n))
        code: int = finish(dq, q0, self._W, self._L, out)
        return code, out


def _or_inf(x: float | None) -> float:
    """``x``, or inf for None (no bound known)."""
    return math.inf if x is None else float(x)
