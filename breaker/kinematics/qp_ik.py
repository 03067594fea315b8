"""QP differential inverse kinematics under joint, stroke, velocity and floor limits.

Each control cycle solves one QP in the joint step ``dq`` (rad)::

    min  sum_tasks |A_t dq + b_t|^2 (or 0.5 dq^T H_t dq + c_t^T dq)  +  damping |dq|^2
    s.t. lower <= dq <= upper        (box limits: joint positions, joint velocities)
         G_l dq <= h_l               (every other limit: strokes through J_c, floor, ...)

The tasks (:mod:`breaker.kinematics.tasks`) and limits (:mod:`breaker.kinematics.limits`) each
return their term; the solver only stacks them (:mod:`breaker.kinematics.limit_stack`). Limits
hold beyond the QP solver's tolerance (:mod:`breaker.kinematics.exact_check`): the box is clipped
exactly, rate rows are scaled exactly, and the step's end point is checked against the exact
(nonlinear) strokes and tool height -- skipped only when second-order bounds (with the rows'
gradient bounds, or with ``G dq`` itself) prove the step safe -- and cut back (or re-solved with
tightened rows, along a curved limit) until every limit holds. Joint limits then hold exactly;
strokes and the floor to the rounding of their evaluation
(:data:`~breaker.kinematics.exact_check.ROUNDING` = 1e-12 m). A configuration that starts outside
a limit is driven back toward it (violated rows are asked to recover part of the way, or at worst
not to get worse), so the QP never becomes infeasible.

A step of one control cycle ``dt`` is bounded by the velocity limits. Tasks have gains (the
fraction of the error removed per step) and weights; the vertical-axis task's weight dominates
the position task's by orders of magnitude, so the hammer stays vertical whenever the limits
allow it and the position is approached as closely as that permits.

The standard problem (:meth:`QpIK.vertical`) forms its QP and tests its step in two compiled
kernels (:mod:`breaker.kinematics.fused_step`): the same QP as the task and limit objects give,
to the rounding of the sums; a start outside a limit, a cut back or a re-solve run the general
code on the kernel's arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from breaker.errors import InvalidParameter, TaskError, UnreachableTarget
from breaker.kinematics.backends import QpBackend, make_backend
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.exact_check import ROUNDING, ExactCheck, clip
from breaker.kinematics.fused_step import FusedVertical
from breaker.kinematics.ik_result import VERTICAL_TOLERANCE, IkResult, IkStep
from breaker.kinematics.limit_stack import LimitStack
from breaker.kinematics.limits import (
    FloorLimit,
    JointLimit,
    Limit,
    StrokeLimit,
    StrokeRateLimit,
    VelocityLimit,
)
from breaker.kinematics.limits.floor_limit import tool_reach
from breaker.kinematics.stroke_map import StrokeMap
from breaker.kinematics.tasks import AxisTask, PositionTask, PostureTask, Task
from breaker.model import Boom


class QpIK(LimitStack, ExactCheck):
    """Differential IK of a boom: stacked task objectives under hard linear limits.

    Args:
        boom: The boom.
        tasks: Objectives (e.g. :class:`PositionTask`, :class:`AxisTask`, :class:`PostureTask`).
        limits: Hard limits (e.g. :class:`JointLimit`, :class:`StrokeLimit`, :class:`FloorLimit`).
        solver: QP backend name (:func:`breaker.kinematics.backends.available_backends`);
            None picks the fastest exact one installed.
        damping: Levenberg-Marquardt damping on the step (1/rad^2), keeps the QP strictly convex.
        recovery_gain: Fraction of a violation to recover in one step, in (0, 1].

    Raises:
        UnknownName: The solver is not installed.
        TaskError: ``damping`` or ``recovery_gain`` is out of range.
    """

    def __init__(
        self,
        boom: Boom,
        tasks: Sequence[Task],
        limits: Sequence[Limit],
        solver: str | None = None,
        damping: float = 1e-8,
        recovery_gain: float = 0.5,
    ):
        if not (math.isfinite(damping) and damping >= 0.0):
            raise TaskError("damping", damping, "a finite number >= 0")
        if not (math.isfinite(recovery_gain) and 0.0 < recovery_gain <= 1.0):
            raise TaskError("recovery_gain", recovery_gain, "a number in (0, 1]")
        self.boom = boom
        self.tasks = list(tasks)
        self.limits = list(limits)
        self.backend: QpBackend = make_backend(solver)
        self.damping = float(damping)
        self.recovery_gain = float(recovery_gain)
        self.stroke_map = StrokeMap(boom)
        self._data = boom.model.createData()
        self._damping_A = math.sqrt(self.damping) * np.eye(boom.nq)
        self._zeros = np.zeros(boom.nq)
        self._init_limit_stack(boom.nq)
        self._joint_limit = next((lim for lim in self.limits if isinstance(lim, JointLimit)), None)
        # set by vertical(); None for custom task lists
        self.position: PositionTask | None = None
        self.axis: AxisTask | None = None
        self.posture: PostureTask | None = None
        self.floor: FloorLimit | None = None
        self._q_shape = (boom.nq,)
        # the standard problem's compiled step (set by vertical(); None for custom problems)
        self._fused: FusedVertical | None = None
        self._extra: tuple[Limit, ...] = ()  # limits beyond the compiled kernels' (vertical())

    @classmethod
    def vertical(
        cls,
        boom: Boom,
        *,
        floor_z: float | None = None,
        q_posture: np.ndarray | None = None,
        pump_flow_m3_s: float | None = None,
        solver: str | None = None,
        position_weight: float = 1.0,
        axis_weight: float = 1e4,
        posture_weight: float = 1e-6,
        fused: bool = True,
        extra_limits: Sequence[Limit] = (),
    ) -> QpIK:
        """The boom's standard IK: tool position, hammer vertical (dominant), posture; joint,
        stroke and velocity limits, an optional stroke-rate limit and an optional floor.

        Args:
            boom: The boom.
            floor_z: Lowest tool tip height (m); None for no floor.
            q_posture: Posture reference (rad); the joint mid-range if None.
            pump_flow_m3_s: Pump flow for the cylinder speed limit (m^3/s); None for none.
            solver: QP backend name; None for the default.
            position_weight: Weight of the position task (1/m^2).
            axis_weight: Weight of the vertical-axis task (1/rad^2).
            posture_weight: Weight of the posture task (1/rad^2).
            fused: Form each step's QP with the compiled kernels of
                :mod:`breaker.kinematics.fused_step` (the same QP as the task and limit
                objects give, several times faster); False for the general code alone.
            extra_limits: Further limits (a collision distance); a step with any of them active
                runs the general code (the compiled kernels know only the standard limits).

        Raises:
            UnknownName: The solver is not installed.
            TaskError: A parameter is out of range.
        """
        position = PositionTask(weight=position_weight)
        axis = AxisTask(weight=axis_weight)
        posture = PostureTask(
            boom.neutral() if q_posture is None else q_posture, weight=posture_weight
        )
        limits: list[Limit] = [JointLimit(boom), StrokeLimit(boom), VelocityLimit(boom)]
        if pump_flow_m3_s is not None:
            limits.append(StrokeRateLimit(boom, pump_flow_m3_s))
        floor = None if floor_z is None else FloorLimit(floor_z, reach=tool_reach(boom))
        if floor is not None:
            limits.append(floor)
        limits += extra_limits
        ik = cls(boom, [position, axis, posture], limits, solver=solver)
        ik.position, ik.axis, ik.posture, ik.floor = position, axis, posture, floor
        if fused:  # the compiled kernels for the cycles when every extra limit is off (a hook of h18auto)
            ik.limits = limits[: len(limits) - len(extra_limits)]
            ik._fused = FusedVertical.make(ik)
            ik.limits = limits
        ik._extra = tuple(extra_limits)
        return ik

    # ------------------------------------------------------------------ one control cycle
    def configuration(self, q: np.ndarray) -> Configuration:
        """The kinematics at ``q`` that the tasks and limits read."""
        return Configuration(self.boom, q, self.stroke_map, self._data)

    def _pose(self, q: np.ndarray) -> Configuration:
        """The tool pose at ``q`` for the convergence checks: the kinematics without the
        Jacobians (the same forward pass, the same numbers)."""
        return Configuration(self.boom, q, self.stroke_map, self._data, jacobians=False)

    def step(self, q: np.ndarray, dt: float, target: np.ndarray | None = None) -> IkStep:
        """One control cycle: the joint step over ``dt`` toward the tasks' targets.

        Args:
            q: Current joint positions (rad).
            dt: Cycle time (s); scales the velocity limits.
            target: New tool tip target (m) for the position task, if any.

        Raises:
            TaskError: ``dt`` is not positive, or ``target`` is malformed.
            QpSolverError: The QP backend raised an error.
        """
        if not dt > 0.0:
            raise TaskError("dt", dt, "a positive time step (s)")
        if target is not None:
            if self.position is None:
                raise TaskError("target", target, "only with a PositionTask set (QpIK.vertical)")
            self.position.set_target(target)
        fused = self._fused
        if fused is not None and fused.usable() and not any(lim.active for lim in self._extra):
            # the standard problem: formed by one compiled kernel (breaker.kinematics.fused_step)
            q0 = np.array(q, dtype=float)
            if q0.shape != self._q_shape:
                raise InvalidParameter("q", q0.shape, f"shape {self._q_shape}: one position per joint (rad)")
            box_violated, h_min = fused.assemble(q0, dt)
            H, c = fused.H, fused.f
            lb: np.ndarray | None = fused.lb
            ub: np.ndarray | None = fused.ub
            G, h = fused.rows()
            if box_violated:
                config = Configuration(self.boom, q0, self.stroke_map, self._data)
                lb, ub, box_violated = self._box(self._groups()[0], config, dt)
            n_rate = n_state = fused.n_rate
        else:
            fused = None
            config = Configuration(self.boom, q, self.stroke_map, self._data)
            q0 = config.q
            H, c, lb, ub, box_violated, G, h, (n_rate, n_state) = self._assemble(config, dt)
            # (reductions of a few numbers are faster on Python floats than in numpy)
            h_min = min(h.tolist()) if h.size else math.inf
        # rate rows are >= 0: only state rows can be violated (beyond the margins' rounding)
        rows_violated = h_min < -ROUNDING
        recovering = rows_violated or box_violated
        h_used = h
        if rows_violated:
            h_state = h[n_rate:]
            violated = h_state < 0.0
            # ask violated rows to recover part of the way; if that is infeasible, not to worsen
            h_used = h.copy()
            h_used[n_rate:] = np.where(violated, self.recovery_gain * h_state, h_state)
            dq = self.backend.solve(H, c, G, h_used, lb, ub)
            if dq is None:
                h_used[n_rate:] = np.maximum(h_state, 0.0)
                dq = self.backend.solve(H, c, G, h_used, lb, ub)
        elif fused is not None and not box_violated:
            upper, lower, nb = fused.bounds()  # the same QP, bounds stacked as daqp takes them
            dq = self.backend.solve_stacked(H, c, G, upper, lower, nb)
        else:
            dq = self.backend.solve(H, c, G, h, lb, ub)
        if dq is None or (not self.backend.exact and not np.isfinite(dq).all()):
            self.backend.reset()
            return IkStep(q0.copy(), np.zeros_like(q0), 0.0, "solver failed")
        m_start = h[n_state:] if n_state else h
        if fused is not None and not recovering:
            # the box and rate rows held, the end point clipped and the second-order test below
            code, out = fused.finish(dq, q0)
            dq, q1, step = out
            if code == 0:
                return IkStep(q1, step, 1.0, "ok")
        elif n_rate:
            dq = self._hold_rates(G, h, n_rate, dq, lb, ub)
        elif lb is not None and ub is not None:
            dq = clip(dq, lb, ub)  # (what _hold_rates does without rate rows)
        nonlinear = self._groups()[3]
        if fused is None and not recovering:
            q1 = q0 + dq  # (what _end_point does for the whole step)
            joint = self._joint_limit
            if joint is not None and joint.active:
                q1 = clip(q1, joint.lower, joint.upper)
            step = q1 - q0
            if not nonlinear:
                return IkStep(q1, step, 1.0, "ok")
            # skip the end-point evaluation when every row provably holds (second-order bounds)
            l1 = 0.0
            for x in step.tolist():
                l1 += abs(x)
            worst = 0.0
            slope = 0.0
            for lim in nonlinear:
                bound = lim.linearization_bound(l1)
                if bound is None:
                    worst = math.inf
                    break
                worst = max(worst, bound)
                grad = lim.gradient_bound()
                slope = math.inf if grad is None else max(slope, grad)
            if worst < math.inf:
                # every linearised margin is >= h_min - slope * l1; else evaluate them
                if h_min - slope * l1 >= worst:
                    return IkStep(q1, step, 1.0, "ok")
                G_state = G[n_state:] if n_state else G
                if min((m_start - G_state.dot(step)).tolist()) >= worst:
                    return IkStep(q1, step, 1.0, "ok")
        scale, end = self._cut_back(q0, dq, nonlinear, m_start, recovering)
        # A step along a curved limit (the floor, a stroke) is cut back to almost nothing: tighten
        # the linearised rows by the curvature overshoot seen at the whole step and solve again.
        h_ref = h_used.copy()
        for _ in range(2):
            if not nonlinear or scale >= 0.5:
                break
            q_full = self._end_point(q0, dq, 1.0, recovering)
            full = Configuration(self.boom, q_full, self.stroke_map, self._data, jacobians=False)
            m_exact = np.concatenate([lim.margin(full) for lim in nonlinear])
            m_lin = m_start - G[n_state:].dot(q_full - q0)
            h_ref[n_state:] -= 2.0 * np.maximum(m_lin - m_exact, 0.0) + ROUNDING
            dq2 = self.backend.solve(H, c, G, h_ref, lb, ub)
            if dq2 is None or not np.isfinite(dq2).all():
                break
            dq2 = self._hold_rates(G, h, n_rate, dq2, lb, ub)
            scale2, end2 = self._cut_back(q0, dq2, nonlinear, m_start, recovering)
            if end2 is None or scale2 <= scale:
                break
            dq, scale, end = dq2, scale2, end2
        if end is None:
            return IkStep(q0.copy(), np.zeros_like(q0), 0.0, "held")
        status = "recovering" if recovering else ("ok" if scale == 1.0 else "cut back")
        return IkStep(end, end - q0, scale, status)

    def _assemble(
        self, config: Configuration, dt: float
    ) -> tuple[
        np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None, bool, np.ndarray, np.ndarray,
        tuple[int, int],
    ]:  # fmt: skip
        """The QP of one cycle from the task and limit objects: ``H``, ``c``, the box, whether
        a state box starts violated, the stacked ``G``, ``h`` and their layout (rate rows,
        rate plus linear rows)."""
        # least-squares tasks are stacked and H, c formed once; other tasks add their (H, c)
        A_rows = [self._damping_A]
        b_rows = [self._zeros]
        extra = []
        for task in self.tasks:
            if task.weight > 0.0:
                r = task.residual(config)
                if r is None:
                    extra.append(task.objective(config))
                else:
                    A_task, b_task = r
                    A_rows.append(A_task)
                    b_rows.append(b_task)
        A = np.concatenate(A_rows)
        At = A.T
        H = At.dot(A)
        c = At.dot(np.concatenate(b_rows))
        for obj in extra:
            H += obj.H
            c += obj.c
        boxes, rate, linear, _ = self._groups()
        state_boxes, rate_boxes = self._box_kinds
        if len(state_boxes) == 1 and len(rate_boxes) == 1:
            # the usual box (joint positions and velocities), unless the joints start outside
            s_lo, s_hi = state_boxes[0].bounds(config, dt)
            if max(s_lo.tolist()) > 0.0 or min(s_hi.tolist()) < 0.0:
                lb, ub, box_violated = self._box(boxes, config, dt)
            else:
                r_lo, r_hi = rate_boxes[0].bounds(config, dt)
                lb, ub, box_violated = np.maximum(s_lo, r_lo), np.minimum(s_hi, r_hi), False
        else:
            lb, ub, box_violated = self._box(boxes, config, dt)
        cons = [lim.constraint(config, dt) for lim in self._row_limits]
        layout = self._rows
        if layout is None:
            layout = self._layout(cons, len(rate), len(linear))
        if len(cons) > 1:
            # rows stacked in place (the layout is fixed while the active limits are): one slice
            # store per limit instead of two concatenations of fresh arrays
            G, h = self._G_rows, self._h_rows
            for k, rows in zip(cons, self._row_slices):  # noqa: B905 - same length by construction
                G[rows] = k.G
                h[rows] = k.h
        elif cons:
            G, h = cons[0]  # only read by step (a copy is made before any change)
        else:
            G, h = self._no_rows, self._no_h
        return H, c, lb, ub, box_violated, G, h, layout

    def solve(
        self,
        target: np.ndarray,
        q0: np.ndarray,
        *,
        dt: float = 0.1,
        max_iterations: int = 300,
        tolerance: float = 1e-4,
        raise_unreachable: bool = False,
    ) -> IkResult:
        """Iterate :meth:`step` until the target is reached or no more progress is made.

        Args:
            target: Tool tip target (m).
            q0: Start joint positions (rad).
            dt: Pseudo time step (s) per iteration (scales the velocity limits).
            max_iterations: Most steps to take.
            tolerance: Position tolerance (m).
            raise_unreachable: Raise instead of returning an unreached result.

        Raises:
            UnreachableTarget: ``raise_unreachable`` and the target was not reached; carries
                the nearest pose's tool position and its distance.
            TaskError: The IK has no position task, or a parameter is malformed.
        """
        if self.position is None:
            raise TaskError("target", target, "only with a PositionTask set (QpIK.vertical)")
        self.position.set_target(target)
        q = np.array(q0, dtype=float)
        best = math.inf
        stall = 0
        it = 0
        config = None
        for it in range(1, max_iterations + 1):  # noqa: B007 - reported below
            res = self.step(q, dt)
            q = res.q_next
            config = self._pose(q)
            err = self.position.error(config)
            axis_err = self.axis.error(config) if self.axis is not None else 0.0
            if err < tolerance and axis_err < VERTICAL_TOLERANCE and np.linalg.norm(res.dq) < 1e-7:
                break
            if err < best - 1e-7:
                best, stall = err, 0
            else:
                stall += 1
                if stall > 20:
                    break
        if config is None:  # no step taken (otherwise the errors are the last step's)
            config = self._pose(q)
            err = self.position.error(config)
            axis_err = self.axis.error(config) if self.axis is not None else 0.0
        reached = err < tolerance and axis_err < VERTICAL_TOLERANCE
        result = IkResult(q, reached, err, axis_err, it, config.tool_position.copy())
        if raise_unreachable and not reached:
            raise UnreachableTarget(
                self.position.target.tolist(),
                f"the IK stopped {err:.4f} m away, axis {math.degrees(axis_err):.3f} deg off, after {it} steps",
                err,
                config.tool_position.tolist(),
            )
        return result
