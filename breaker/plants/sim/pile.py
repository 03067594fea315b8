"""Rock piles drawn from a seed: several convex rocks on the grid, on each other, some small.

:func:`random_pile` draws a count of rocks, each with a size (its base radius as a fraction of the
site's cell opening: some small enough to fall through, most not), a height, an aspect and a yaw,
placed at random on the grid. A rock placed where another lies is lifted to rest on it: by the
least height that puts none of its vertices inside a rock already placed (a simple stacking; it
may rest on one vertex). :class:`PileRock` keeps, with each rock, the truth perception is judged
against: whether it passes the grid.

A rock *passes* when the second largest of its three extents (the footprint's length and width
along its principal axes, and its height) is below the opening: it can fall through lengthwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.errors import InvalidParameter
from breaker.model.site import Site
from breaker.plants.sim.convex_rock import ConvexRock, random_rock


@dataclass(frozen=True, eq=False)
class PileRock:
    """A rock of a pile and its truth.

    Attributes:
        rock: The convex rock, base frame.
        extents_m: Footprint length, width (along its principal axes) and height (m).
        passes: Whether it falls through the grid's openings (see the module docstring).
        resting_on: Index of the rock it was lifted onto, or None (on the grid).
    """

    rock: ConvexRock
    extents_m: tuple[float, float, float]
    passes: bool
    resting_on: int | None


def extents(vertices: np.ndarray) -> tuple[float, float, float]:
    """Footprint length and width along the principal axes of the horizontal spread, height (m)."""
    xy = vertices[:, :2] - vertices[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    proj = xy @ vecs
    span = proj.max(axis=0) - proj.min(axis=0)
    return float(span.max()), float(span.min()), float(np.ptp(vertices[:, 2]))


def passes_opening(ext: tuple[float, float, float], opening_m: float) -> bool:
    """Whether a rock of extents ``ext`` (m) falls through an opening of ``opening_m`` (m)."""
    return sorted(ext)[1] < opening_m


def random_pile(
    site: Site,
    seed: int,
    *,
    count: tuple[int, int] = (3, 8),
    size: tuple[float, float] = (0.4, 2.2),
    stack_probability: float = 0.2,
) -> tuple[PileRock, ...]:
    """A seeded random pile on the site's grid.

    Args:
        site: The site (its grid and ``grid.bar_width_m``).
        seed: The seed: the same seed gives the same pile.
        count: Least and most rocks (inclusive).
        size: Range of a rock's base diameter as a multiple of the opening (1).
        stack_probability: Chance a rock is placed on an earlier one, in [0, 1].

    Raises:
        InvalidParameter: A range is empty or out of bounds.
    """
    if not (1 <= count[0] <= count[1]):
        raise InvalidParameter("random_pile.count", count, "1 <= low <= high")
    if not (0.0 < size[0] <= size[1]):
        raise InvalidParameter("random_pile.size", size, "0 < low <= high")
    if not 0.0 <= stack_probability <= 1.0:
        raise InvalidParameter("random_pile.stack_probability", stack_probability, "in [0, 1]")
    rng = np.random.default_rng(seed)
    opening = site.opening_m
    half_u = 0.5 * site.rows * site.cell_pitch_m
    half_v = 0.5 * site.columns * site.cell_pitch_m
    cy, sy = math.cos(site.grid_yaw_rad), math.sin(site.grid_yaw_rad)
    out: list[PileRock] = []
    for _ in range(int(rng.integers(count[0], count[1] + 1))):
        diameter = float(rng.uniform(*size)) * opening
        radius = 0.5 * diameter
        height = max(0.02, diameter * float(rng.uniform(0.4, 0.9)))
        aspect = float(rng.uniform(0.6, 1.0))
        if out and rng.random() < stack_probability:
            base = out[int(rng.integers(len(out)))].rock
            x, y = base.x + float(rng.normal(0, 0.3 * base.radius)), base.y + float(rng.normal(0, 0.3 * base.radius))
        else:
            m = radius
            u = float(rng.uniform(-half_u + m, half_u - m)) if half_u > m else 0.0
            v = float(rng.uniform(-half_v + m, half_v - m)) if half_v > m else 0.0
            x = site.grid_center_m[0] + u * cy - v * sy
            y = site.grid_center_m[1] + u * sy + v * cy
        z0 = site.grid_top_z_m
        rock = random_rock(rng, x, y, z0, z0 + height, radius, aspect=aspect, plateau=float(rng.uniform(0.3, 0.6)))
        lift, on = _lift(rock, [p.rock for p in out])
        if lift > 0.0:
            rock = ConvexRock.from_points(rock.vertices + np.array([0.0, 0.0, lift]))
        ext = extents(rock.vertices)
        out.append(PileRock(rock, ext, passes_opening(ext, opening), on))
    return tuple(out)


def _lift(rock: ConvexRock, others: list[ConvexRock]) -> tuple[float, int | None]:
    """Least upward shift putting no vertex of ``rock`` inside one of ``others``, and the rock it rests on."""
    v = rock.vertices
    best, on = 0.0, None
    down = np.tile([0.0, 0.0, -1.0], (len(v), 1))
    for k, other in enumerate(others):
        start = np.column_stack([v[:, :2], np.full(len(v), other.top_z + 1.0)])
        t = other.ray_cast(start, down)
        surface = other.top_z + 1.0 - t  # the other rock's top surface over each vertex
        need = np.where(np.isfinite(t), surface - v[:, 2], 0.0).max()
        if need > best:
            best, on = float(need), k
    if on is not None:  # the lift may push it into another: repeat on the shifted rock
        shifted = ConvexRock.from_points(v + np.array([0.0, 0.0, best]))
        more, _ = _lift(shifted, [o for i, o in enumerate(others) if i != on]) if len(others) > 1 else (0.0, None)
        best += more
    return best, on
