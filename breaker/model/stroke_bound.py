"""The exact range of every actuator's stroke over the whole joint box (not sampled).

* A motor's shaft angle is its gear ratio times its joint's angle: the range is at the ends.
* A cylinder driving its joint through a four-bar (:class:`~breaker.model.linkage.FourBar`) is
  a function of that joint alone. In the rocker's angle ``phi`` the stroke is a sinusoid,
  ``c^2 = |B - E|^2 + l_1^2 + dz^2 + 2 l_1 (B - E) . (cos phi, sin phi)``, whose extremes over an
  interval are closed-form; the interval of ``phi`` the joint range covers has its ends at the
  range's ends or where ``d phi / d theta = 0`` (coupler and crank in line: the rod eye on a
  circle of radius ``r + l_2`` or ``|r - l_2|`` about the joint), again closed-form.
* Any other cylinder, ``c(q) = |p_rod(q) - p_base(q)|`` over the joints between its eyes, is
  bounded by branch and bound on the box: on a cell of half-widths ``h`` about ``q_c``,
  ``|c(q) - c(q_c) - g . (q - q_c)| <= h^T H h / 2`` with ``g = J_c(q_c)`` and the bound
  ``H_ij = rho_ij + rho_i rho_j / c_low`` (``rho_i`` an upper bound of the moving eye's distance
  from joint ``i``'s axis, from the chain's constant offsets, ``rho_ij = max(rho_i, rho_j)`` for
  joints on the same side of the eyes' common link and 0 otherwise, ``c_low`` a lower bound of
  ``c`` on the cell). Cells are split until the bound proves the limits hold (to
  :data:`TOLERANCE`) or a cell centre breaks them (a witness).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from breaker.errors import ModelError
from breaker.model.actuator import Cylinder
from breaker.model.linkage import FourBar

if TYPE_CHECKING:
    from breaker.model.boom import Boom

#: Stroke tolerance of the proof (m, or rad of shaft).
TOLERANCE = 1e-6
#: Cells the branch and bound may split before it gives up (it refuses then).
MAX_CELLS = 200_000


@dataclass(frozen=True)
class StrokeBound:
    """An actuator's stroke range over the joint box.

    Attributes:
        actuator: The actuator's name.
        lowest: Lowest stroke (m, or rad of shaft); exact to :data:`TOLERANCE`.
        highest: Highest stroke.
        q_lowest: A joint configuration (rad) where ``lowest`` is reached (to the tolerance).
        q_highest: Where ``highest`` is.
        cells: Cells the proof took (1 for the closed forms).
    """

    actuator: str
    lowest: float
    highest: float
    q_lowest: tuple[float, ...]
    q_highest: tuple[float, ...]
    cells: int


def _angles_on_circle(center: tuple[float, float], radius: float, other: tuple[float, float], other_radius: float) -> list[tuple[float, float]]:
    """Points where circle (center, radius) meets circle (other, other_radius)."""
    dx, dy = other[0] - center[0], other[1] - center[1]
    d = math.hypot(dx, dy)
    eps = 1e-9 * (radius + other_radius)
    if d < 1e-15 or d > radius + other_radius + eps or d < abs(radius - other_radius) - eps:
        return []
    a = (radius * radius - other_radius * other_radius + d * d) / (2.0 * d)  # tangent circles: h = 0
    h = math.sqrt(max(0.0, radius * radius - a * a))
    mx, my = center[0] + a * dx / d, center[1] + a * dy / d
    return [(mx - h * dy / d, my + h * dx / d), (mx + h * dy / d, my - h * dx / d)]


def four_bar_critical_angles(fb: FourBar) -> list[float]:
    """Joint angles (rad, inside the range) where the stroke may have an interior extreme:
    ``d c / d phi = 0`` (rod eye in line with the rocker pivot and the base eye) or
    ``d phi / d theta = 0`` (coupler in line with the crank), each solved in closed form."""
    bx, by = fb.pivot
    ex, ey = fb.base
    points: list[tuple[float, float]] = []
    d = math.hypot(bx - ex, by - ey)
    if d > 1e-15:
        ux, uy = (bx - ex) / d, (by - ey) / d
        points += [(bx + fb.rocker * ux, by + fb.rocker * uy), (bx - fb.rocker * ux, by - fb.rocker * uy)]
    for radius in (fb.pin_radius + fb.coupler, abs(fb.pin_radius - fb.coupler)):
        points += _angles_on_circle(fb.pivot, fb.rocker, (0.0, 0.0), radius)
    thetas: list[float] = []
    for cx, cy in points:
        for px, py in _angles_on_circle((0.0, 0.0), fb.pin_radius, (cx, cy), fb.coupler):
            theta = math.atan2(py, px) - fb.pin_angle
            for turn in (-2.0, 0.0, 2.0):
                t = theta + turn * math.pi
                if fb.theta_lower < t < fb.theta_upper:
                    try:
                        rx, ry = fb.rod_eye(t)
                    except Exception:
                        continue
                    if math.hypot(rx - cx, ry - cy) < 1e-6 * max(1.0, fb.rocker):
                        thetas.append(t)
    return thetas


def four_bar_range(fb: FourBar) -> tuple[float, float]:
    """Shortest and longest cylinder length (m) of a four-bar over its joint range: at the ends
    and the closed-form critical angles (:func:`four_bar_critical_angles`)."""
    c = [fb.length(t) for t in (fb.theta_lower, fb.theta_upper, *four_bar_critical_angles(fb))]
    return min(c), max(c)


def _one_joint(boom: Boom, k: int, candidates: list[float]) -> StrokeBound:
    act = boom.actuators[k]
    i = act.index
    mid = 0.5 * (boom.q_lower + boom.q_upper)
    qs = []
    for t in [float(boom.q_lower[i]), float(boom.q_upper[i]), *candidates]:
        q = mid.copy()
        q[i] = t
        qs.append(q)
    c = np.array([boom.strokes(q)[k] for q in qs])
    lo, hi = int(np.argmin(c)), int(np.argmax(c))
    return StrokeBound(act.name, float(c[lo]), float(c[hi]), tuple(qs[lo].tolist()), tuple(qs[hi].tolist()), 1)


def _reach(boom: Boom, frame: int) -> tuple[list[int], dict[int, float]]:
    """Pinocchio joints supporting ``frame`` and, for each, an upper bound of the frame's
    distance from that joint's origin (m): the chain's constant offsets summed."""
    model = boom.model
    parent = model.frames[frame].parentJoint
    support = [int(j) for j in model.supports[parent] if int(j) > 0]
    rho: dict[int, float] = {}
    total = float(np.linalg.norm(model.frames[frame].placement.translation))
    for j in reversed(support):
        rho[j] = total
        total += float(np.linalg.norm(model.jointPlacements[j].translation))
    return support, rho


def _branch_and_bound(boom: Boom, k: int, cyl: Cylinder) -> StrokeBound:
    model = boom.model
    base, base_rho = _reach(boom, cyl.base_frame)
    rod, rod_rho = _reach(boom, cyl.rod_frame)
    side = {j: 0 for j in base if j not in rod} | {j: 1 for j in rod if j not in base}
    joints = sorted(side)
    rho_of = {j: (base_rho[j] if side[j] == 0 else rod_rho[j]) for j in joints}
    cols = [int(model.idx_qs[j]) for j in joints]
    rho = np.array([rho_of[j] for j in joints])
    same = np.array([[side[a] == side[b] for b in joints] for a in joints], dtype=float)
    rho_pair = np.maximum.outer(rho, rho) * same
    mid = 0.5 * (boom.q_lower + boom.q_upper)
    lo = boom.q_lower[cols]
    hi = boom.q_upper[cols]

    def evaluate(centre: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        q = mid.copy()
        q[cols] = centre
        c, jc = boom.strokes_and_jacobian(q)
        return float(c[k]), np.asarray(jc)[k, cols], q

    def bounds(c: float, g: np.ndarray, h: np.ndarray) -> tuple[float, float]:
        c_low = c - float(rho @ h)
        if c_low <= 0.0:
            return -math.inf, math.inf
        hess = rho_pair + np.outer(rho, rho) / c_low
        rem = 0.5 * float(h @ hess @ h)
        lin = float(np.abs(g) @ h)
        return c - lin - rem, c + lin + rem

    best_lo = (math.inf, mid)
    best_hi = (-math.inf, mid)
    cells = 0
    results: list[tuple[float, tuple[float, ...]]] = []
    for sign in (1.0, -1.0):  # minimum of sign * c
        heap: list[tuple[float, int, np.ndarray, np.ndarray]] = []
        count = 0

        def push(centre: np.ndarray, h: np.ndarray, sign: float = sign, heap: list[tuple[float, int, np.ndarray, np.ndarray]] = heap) -> None:
            nonlocal count, best_lo, best_hi
            c, g, q = evaluate(centre)
            if c < best_lo[0]:
                best_lo = (c, q)
            if c > best_hi[0]:
                best_hi = (c, q)
            low, high = bounds(c, g, h)
            key = low if sign > 0 else -high
            count += 1
            heapq.heappush(heap, (key, count, centre, h))

        push(0.5 * (lo + hi), 0.5 * (hi - lo))
        while heap:
            key, _, centre, h = heap[0]
            best = best_lo[0] if sign > 0 else -best_hi[0]
            if key >= best - TOLERANCE:
                break
            heapq.heappop(heap)
            cells += 1
            if cells > MAX_CELLS:
                raise ModelError(
                    f"actuator '{cyl.name}'", cells, "stroke range over the joint box not proved within the cell budget"
                )
            a = int(np.argmax(h * (np.abs(rho) + 1e-12)))
            h2 = h.copy()
            h2[a] *= 0.5
            for s in (-1.0, 1.0):
                c2 = centre.copy()
                c2[a] += s * h2[a]
                push(c2, h2)
        found = best_lo if sign > 0 else best_hi
        results.append((found[0], tuple(found[1].tolist())))
    (c_min, q_min), (c_max, q_max) = results
    return StrokeBound(cyl.name, c_min, c_max, q_min, q_max, max(cells, 1))


def stroke_bound(boom: Boom, k: int) -> StrokeBound:
    """The exact stroke range of actuator ``k`` over the joint box (see the module)."""
    act = boom.actuators[k]
    if not isinstance(act, Cylinder):
        return _one_joint(boom, k, [])
    if act.linkage is not None:
        return _one_joint(boom, k, four_bar_critical_angles(act.linkage))
    if act.triangle is not None:
        t = act.triangle
        crit = [m * math.pi - t.offset + 2.0 * math.pi * n for m in (0, 1) for n in (-1, 0, 1)]
        i = act.index
        return _one_joint(boom, k, [x for x in crit if boom.q_lower[i] < x < boom.q_upper[i]])
    return _branch_and_bound(boom, k, act)


def stroke_bounds(boom: Boom) -> tuple[StrokeBound, ...]:
    """:func:`stroke_bound` of every actuator, in actuator order."""
    return tuple(stroke_bound(boom, k) for k in range(len(boom.actuators)))
