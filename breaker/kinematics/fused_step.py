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
from breaker.model import Boom, Cylinder, RotaryMotor

if TYPE_CHECKING:
    from breaker.kinematics.qp_ik import QpIK

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

# scalar parameters of assemble(), in one array
_SQRT_DAMPING, _SW_POS, _K_POS, _SW_AXIS, _K_AXIS, _SW_POST, _K_POST, _DT, _Z_MIN, _FLOOR_ON = (
    range(10)
)
_N_PARAMS = 10


@numba.njit(cache=True)  # type: ignore[misc]
def assemble(
    J6: np.ndarray,
    T: np.ndarray,
    q: np.ndarray,
    c: np.ndarray,
    jc: np.ndarray,
    laws: np.ndarray,
    target: np.ndarray,
    axis_target: np.ndarray,
    q_ref: np.ndarray,
    q_box: np.ndarray,
    strokes: np.ndarray,
    rates: np.ndarray,
    p: np.ndarray,
    axis_local: np.ndarray,
    H: np.ndarray,
    f: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
) -> tuple[bool, float]:  # pragma: no cover - compiled (tested through QpIK)
    """Form one vertical step's QP in place.

    Args:
        J6: Tool frame Jacobian, world-aligned (6, n).
        T: Tool frame homogeneous matrix (4, 4).
        q: Joint positions (rad), (n,).
        c, jc: Strokes (m) and J_c (m, n): written here when every row of ``laws`` is a law
            of cosines or a motor, else given.
        laws: Per actuator (kind, joint, offset or gear, k, ab): kind 1 a law of cosines, 2 a
            motor, 0 neither (then ``c``, ``jc`` are given).
        target, axis_target: Tool tip target (m) and commanded tool axis.
        q_ref: Posture reference (rad).
        q_box: Joint lower and upper limits (rad) and velocity limits (rad/s), (3, n).
        strokes: Stroke limit rows (actuator, lower, upper) (m).
        rates: Stroke rate rows (actuator, extend, retract) (m/s); none without the limit.
        p: Scalars (see the ``_SQRT_DAMPING`` ... ``_FLOOR_ON`` indices).
        axis_local: The tool axis in the tool frame.
        H, f, lb, ub, G, h: Outputs: ``0.5 dq^T H dq + f^T dq``, ``lb <= dq <= ub``,
            ``G dq <= h`` (rate rows, stroke rows, the floor row).

    Returns:
        True if the joints start outside their limits (``lb``, ``ub`` are then not written),
        and the smallest ``h``.
    """
    n = q.size
    m = laws.shape[0]
    if laws.shape[0] == 0 or laws[0, 0] != 0.0:
        for k in range(m):
            kind = laws[k, 0]
            col = int(laws[k, 1])
            if kind == 1.0:
                angle = q[col] + laws[k, 2]
                ck = math.sqrt(laws[k, 3] - 2.0 * laws[k, 4] * math.cos(angle))
                c[k] = ck
                for j in range(n):
                    jc[k, j] = 0.0
                jc[k, col] = laws[k, 4] * math.sin(angle) / ck
            else:
                c[k] = laws[k, 2] * q[col]
                for j in range(n):
                    jc[k, j] = 0.0
                jc[k, col] = laws[k, 2]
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
        lb[i] = lo if lo > -v else -v
        ub[i] = hi if hi < v else v
    # rows: rates (+, then -), strokes (+, then -), floor
    nr, ns = rates.shape[0], strokes.shape[0]
    h_min = math.inf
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
    if p[_FLOOR_ON] != 0.0:
        for j in range(n):
            G[o, j] = -J6[2, j]
        h[o] = T[2, 3] - p[_Z_MIN]
    for k in range(h.size):
        if h[k] < h_min:
            h_min = h[k]
    return violated, h_min


@numba.njit(cache=True)  # type: ignore[misc]
def finish(
    dq: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    n_rate: int,
    n_state: int,
    q0: np.ndarray,
    q_box: np.ndarray,
    joint_on: bool,
    coefs: np.ndarray,
    slope: float,
    h_min: float,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Hold the box and the rate rows, take the step and test it (a step from inside every
    limit): :meth:`ExactCheck._hold_rates`, the end point's joint clip and the second-order
    test of :meth:`QpIK.step` in one call.

    Args:
        dq: The QP's step (rad).
        lb, ub, G, h: The QP's box and rows.
        n_rate, n_state: Rate rows, rate plus linear rows (the nonlinear rows follow).
        q0: Start joint positions (rad).
        q_box: Joint limits (rad) as in :func:`assemble`.
        joint_on: Whether the joint limit is active (the end point is clipped to it).
        coefs: Per nonlinear limit, its linearisation bound over ``step_l1^2`` (inf: none).
        slope: The largest gradient bound of the nonlinear limits (inf: none).
        h_min: The smallest ``h``.

    Returns:
        0 if the step provably holds every limit (else 1: check its end point), the held
        step, the end point and the step taken.
    """
    n = dq.size
    held = np.empty(n)
    for i in range(n):
        v = dq[i]
        v = v if v > lb[i] else lb[i]
        held[i] = v if v < ub[i] else ub[i]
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
    q1 = np.empty(n)
    step = np.empty(n)
    l1 = 0.0
    for i in range(n):
        v = q0[i] + held[i]
        if joint_on:
            v = v if v > q_box[0, i] else q_box[0, i]
            v = v if v < q_box[1, i] else q_box[1, i]
        q1[i] = v
        step[i] = v - q0[i]
        l1 += abs(step[i])
    if coefs.size == 0:
        return 0, held, q1, step
    worst = 0.0
    for k in range(coefs.size):
        if coefs[k] == math.inf:  # no bound known: the end point must be evaluated
            return 1, held, q1, step
        worst = max(worst, coefs[k] * l1 * l1)
    if h_min - slope * l1 >= worst:
        return 0, held, q1, step
    lowest = math.inf
    for k in range(n_state, h.size):
        g = 0.0
        for j in range(n):
            g += G[k, j] * step[j]
        lowest = min(lowest, h[k] - g)
    return (0 if lowest >= worst else 1), held, q1, step


def _laws(boom: Boom) -> np.ndarray:
    """Per actuator (kind, joint, offset or gear, k, ab) for :func:`assemble`; one row of kind 0
    if some cylinder is not a law of cosines (the strokes then come from the boom)."""
    rows = []
    for k, act in enumerate(boom.actuators):
        if isinstance(act, Cylinder) and act.triangle is not None:
            law = act.triangle.law(k, act.index)
            rows.append((1.0, float(law.col), law.offset, law.k, law.ab))
        elif isinstance(act, RotaryMotor):
            rows.append((2.0, float(act.index), act.gear_ratio, 0.0, 0.0))
        else:
            return np.zeros((1, 5))
    return np.array(rows, dtype=float).reshape(-1, 5)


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
    :meth:`assemble` and :meth:`finish` replace the general code's parts.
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
        self._laws = _laws(boom)
        self._general = self._laws.shape[0] == 1 and self._laws[0, 0] == 0.0 and m > 0
        self._box = np.array([self._joint.lower, self._joint.upper, self._velocity.v_max])
        s = self._stroke
        self._strokes = np.array(
            [(float(r), lo, hi) for r, lo, hi in zip(s.rows, s.lower, s.upper, strict=True)]
        ).reshape(-1, 3)
        r = self.rate
        self._rates = (
            np.zeros((0, 3))
            if r is None
            else np.array(
                [
                    (float(k), e, t)
                    for k, e, t in zip(r.rows, r.extend_m_s, r.retract_m_s, strict=True)
                ]
            ).reshape(-1, 3)
        )
        self._axis_local = ik.stroke_map.tool_axis_local
        self._p = np.zeros(_N_PARAMS)
        self._key: tuple[float, ...] = ()
        # outputs, reused every cycle (the QP backends copy what they keep)
        self.H = np.zeros((n, n))
        self.f = np.zeros(n)
        self.lb = np.zeros(n)
        self.ub = np.zeros(n)
        self._c = np.zeros(m)
        self._jc = np.zeros((m, n))
        self._G: dict[bool, np.ndarray] = {}
        self._h: dict[bool, np.ndarray] = {}
        rows = 2 * self._rates.shape[0] + 2 * self._strokes.shape[0]
        #: Rate rows (first in ``G``); no linear state rows follow, so also the state rows' start.
        self.n_rate = 2 * self._rates.shape[0]
        for on in (False, True):
            self._G[on] = np.zeros((rows + int(on), n))
            self._h[on] = np.zeros(rows + int(on))
        self._coefs: dict[bool, np.ndarray] = {}
        self._slope: dict[bool, float] = {}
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
        saved = self.position.target
        try:
            self.assemble(q, 0.01)
            G, h = self.rows()
            finish(
                np.zeros(self.n), self.lb, self.ub, G, h, 0, 0, q, self._box, True,
                np.zeros(1), 0.0, 0.0,
            )  # fmt: skip
        finally:
            self.position.target = saved

    def usable(self) -> bool:
        """Whether the IK's limits are still the standard problem's (only the floor may be
        switched off)."""
        return bool(
            self._joint.active
            and self._stroke.active
            and self._velocity.active
            and (self.rate is None or self.rate.active)
        )

    @property
    def floor_on(self) -> bool:
        """Whether the floor row is posed this cycle."""
        return self.floor is not None and self.floor.active

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """This cycle's ``G``, ``h`` (written by :meth:`assemble`)."""
        on = self.floor_on
        return self._G[on], self._h[on]

    def _params(self, dt: float) -> np.ndarray:
        """The scalar parameters, refreshed when a weight, gain, dt or the floor changed."""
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
            self._key = key
        return self._p

    def assemble(self, q: np.ndarray, dt: float) -> tuple[bool, float]:
        """Form the QP at ``q`` (a float64 (n,) array) over ``dt`` (s) into :attr:`H`,
        :attr:`f`, :attr:`lb`, :attr:`ub` and :meth:`rows`.

        Returns:
            True if the joints start outside their limits (the box is then the general
            code's to form), and the smallest ``h``.
        """
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._frame, _WORLD)
        if self.n == 1:
            J6 = J6.reshape(6, 1)
        T = pin.updateFramePlacement(self._model, self._data, self._frame).homogeneous
        c, jc = self._c, self._jc
        if self._general:
            c, jc = self.ik.stroke_map.strokes_and_jacobian(q)
        G, h = self.rows()
        out: tuple[bool, float] = assemble(
            J6, T, q, c, jc, self._laws, self.position.target, self.axis.axis,
            self.posture.q_ref, self._box, self._strokes, self._rates, self._params(dt),
            self._axis_local, self.H, self.f, self.lb, self.ub, G, h,
        )  # fmt: skip
        return out

    def bounds(self, nonlinear: list[Limit]) -> tuple[np.ndarray, float]:
        """Per nonlinear limit its linearisation bound over ``step_l1^2`` (inf if it has none),
        and the largest gradient bound (inf if one has none); cached per floor state."""
        on = self.floor_on
        if on not in self._coefs:
            coefs = []
            slope = 0.0
            for lim in nonlinear:
                b = lim.linearization_bound(1.0)
                coefs.append(math.inf if b is None else b)
                g = lim.gradient_bound()
                slope = math.inf if g is None else max(slope, g)
            self._coefs[on] = np.array(coefs, dtype=float)
            self._slope[on] = slope
        return self._coefs[on], self._slope[on]

    def finish(
        self, dq: np.ndarray, q0: np.ndarray, n_rate: int, n_state: int, h_min: float,
        nonlinear: list[Limit],
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:func:`finish` on this cycle's QP (a start inside every limit)."""
        G, h = self.rows()
        coefs, slope = self.bounds(nonlinear)
        out: tuple[int, np.ndarray, np.ndarray, np.ndarray] = finish(
            dq, self.lb, self.ub, G, h, n_rate, n_state, q0, self._box, self._joint.active,
            coefs, slope, h_min,
        )  # fmt: skip
        return out
