"""The retract after a contact, and the feasible set its moves are kept in.

After a slip the retract goes straight up from where the tool slid to, and the re-approach point
is the cell's travel point shifted against the slide: neither was checked when the target was
planned (:func:`~breaker.control.sequence.approach.plan_target` checks the cell's own points). At
a far cell that goal can lie a few mrad past a joint limit (mc_compact cell 63: the tilt joint 5
mrad past its limit at the travel height), and a reference that leaves the limits is a fault.
Here the goals are kept inside the feasible set instead:

* :func:`clamp_goal`: the point furthest along the straight move from a feasible start towards
  the goal whose whole path the IK reaches within the joint and stroke limits (the retract stops
  lower, the move over the re-approach point short of it);
* :func:`feasible_shift`: the re-approach shift scaled back towards the cell's own travel point
  (feasible: checked at planning) until the re-approach's vertical, from the travel height down to
  the floor, is reachable as well.
"""

from __future__ import annotations

import numpy as np

from breaker.control.sequence.approach import precontact_z
from breaker.control.sequence.context import SequenceContext
from breaker.control.sequence.phase import Phase
from breaker.errors import UnreachableTarget
from breaker.model import BoomState

#: Bisection steps of the clamps: the feasible fraction to 2^-14 of the move.
_BISECT_STEPS = 14


def _reachable(ctx: SequenceContext, points: list[np.ndarray], pitch: float) -> bool:
    """Whether the IK reaches every point (m) at ``pitch`` (rad) within the joint and stroke
    limits (as the move's planning checks it: :func:`~breaker.control.sequence.motion.cartesian_duration`),
    the joints ``retract_limit_margin_rad`` inside theirs, in order."""
    margin = ctx.config.retract_limit_margin_rad
    lo, hi = ctx.boom.q_lower + margin, ctx.boom.q_upper - margin
    hint = float(ctx.refs.q_ref[0])
    for p in points:
        try:
            q = ctx.parts.ik.solve(np.asarray(p[:3], float), pitch, hint, True)
        except UnreachableTarget:
            return False
        if np.any(q < lo) or np.any(q > hi):
            return False
        hint = float(q[0])
    return True


def _path(ctx: SequenceContext, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
    """The straight move's check points from ``start`` to ``goal``, the goal included (m)."""
    n = max(ctx.config.path_check_samples, 2)
    return [start[:3] + s * (goal[:3] - start[:3]) for s in np.linspace(0.0, 1.0, n)[1:]]


def clamp_goal(ctx: SequenceContext, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The goal (x, y, z m, pitch rad) of a straight move from ``start``, kept in the feasible set:
    ``goal`` itself when the whole path is reachable within the joint and stroke limits, else the
    furthest point along the path whose path from ``start`` is (``start`` when none is)."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    pitch = float(goal[3])
    if _reachable(ctx, _path(ctx, start, goal), pitch):
        return goal
    lo, hi = 0.0, 1.0
    for _ in range(_BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        if _reachable(ctx, _path(ctx, start, start + mid * (goal - start)), pitch):
            lo = mid
        else:
            hi = mid
    out: np.ndarray = start + lo * (goal - start)
    out[3] = pitch
    return out


def _vertical(ctx: SequenceContext, point: np.ndarray) -> list[np.ndarray]:
    """A re-approach's check points below ``point``: travel height, pre-contact, floor (m)."""
    return [np.array([point[0], point[1], z]) for z in (float(point[2]), precontact_z(ctx), ctx.site.floor_z_m)]


def feasible_shift(ctx: SequenceContext, cell_x: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """The re-approach shift (m, x and y) from the cell's travel point ``cell_x``: ``shift``, or,
    where the vertical below the shifted point leaves the limits, the largest fraction of it whose
    vertical does not (zero: the cell's own, checked at planning)."""
    shift = np.asarray(shift, float)
    pitch = float(cell_x[3])

    def ok(scale: float) -> bool:
        p = np.array(cell_x, float)
        p[:2] += scale * shift
        return _reachable(ctx, _vertical(ctx, p), pitch)

    if ok(1.0):
        return shift
    lo, hi = 0.0, 1.0
    for _ in range(_BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return np.asarray(lo * shift, float)


class Retract:
    """Back up to the travel point above the cell."""

    phase = Phase.RETRACT
    successors = (Phase.RETURN, Phase.SETTLE)

    def enter(self, ctx: SequenceContext, t: float) -> None:
        """Hammer and impedance off; plan the move up (straight up after a slip), kept feasible."""
        ctx.hammer_on = False
        ctx.refs.impedance_on = False
        ctx.force_ref = 0.0
        goal = ctx.work.slip.retract_goal(ctx.work.cell_x, ctx.refs.x0)
        self._move(ctx, t, goal, "retract")

    @staticmethod
    def _move(ctx: SequenceContext, t: float, goal: np.ndarray, what: str) -> None:
        """Plan the move to ``goal``, clamped into the feasible set (said when it is)."""
        start = ctx.refs.x0.copy()
        clamped = clamp_goal(ctx, start, goal)
        if not np.allclose(clamped, goal, rtol=0.0, atol=1e-9):
            d = np.linalg.norm(goal[:3] - clamped[:3])
            ctx.event(f"{what} goal {goal[0]:.3f} {goal[1]:.3f} {goal[2]:.3f} m out of the joint limits: "
                      f"stopped {d * 1e3:.0f} mm short, at {clamped[0]:.3f} {clamped[1]:.3f} {clamped[2]:.3f} m")
        ctx.cartesian_move(t, clamped, fixed_time=False)

    def step(self, ctx: SequenceContext, t: float, state: BoomState) -> Phase | None:
        """Follow the move; return to standby at its end, or after a slip, move over the
        re-approach point and settle there."""
        ctx.follow_cartesian(t, state)
        if not ctx.cartesian_done(t):
            return None
        slip = ctx.work.slip
        if not slip.pending:
            return Phase.RETURN
        if not slip.moving_over:
            slip.moving_over = True
            cell_x = ctx.work.cell_x
            shift = feasible_shift(ctx, cell_x, slip.shift)
            if not np.allclose(shift, slip.shift, rtol=0.0, atol=1e-9):
                ctx.event(f"re-approach shift {slip.shift[0]:+.3f} {slip.shift[1]:+.3f} m out of the joint limits: "
                          f"{shift[0]:+.3f} {shift[1]:+.3f} m")
                slip.shift = shift
            self._move(ctx, t, slip.approach_point(cell_x), "re-approach")
            return None
        slip.pending = slip.moving_over = False
        ctx.work.slack_contact = None  # another point of the rock
        ctx.parts.detector.reset()
        ctx.parts.tare.start()
        ctx.parts.noise.start()
        ctx.event(f"re-approach {slip.shift[0]:+.3f} {slip.shift[1]:+.3f} m from the cell centre")
        return Phase.SETTLE
