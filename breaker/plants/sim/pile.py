"""Rock piles drawn from a seed: several convex rocks on the grid, on each other, some small.

:func:`random_pile` draws a count of rocks, each with a size (its base radius as a fraction of the
site's cell opening: some small enough to fall through, most not), a height, an aspect and a yaw,
placed at random on the grid. A rock placed where another lies is lifted to rest on it: by the
least height that puts none of its vertices inside a rock already placed and none of theirs inside
it (a simple stacking; it may rest on one vertex). :class:`PileRock` keeps, with each rock, the truth perception is judged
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
        w = other.vertices  # and no vertex of the other inside it (a corner under its face)
        below = rock.base_z - 1.0
        t_up = rock.ray_cast(np.column_stack([w[:, :2], np.full(len(w), below)]), np.tile([0.0, 0.0, 1.0], (len(w), 1)))
        need = max(float(need), float(np.where(np.isfinite(t_up), w[:, 2] - (below + t_up), 0.0).max()))
        if need > best:
            best, on = float(need), k
    if on is not None:  # the lift may push it into another: repeat on the shifted rock
        shifted = ConvexRock.from_points(v + np.array([0.0, 0.0, best]))
        more, _ = _lift(shifted, [o for i, o in enumerate(others) if i != on]) if len(others) > 1 else (0.0, None)
        best += more
    return best, on


def split_rock(
    rock: ConvexRock, rng: np.random.Generator, pieces: int = 2, spread_m: tuple[float, float] = (0.05, 0.15),
) -> tuple[ConvexRock, ...]:
    """A broken rock's fragments: the rock cut ``pieces - 1`` times by planes of random direction.

    Each cut goes near the centre of the biggest piece so far (by its second largest extent, what
    decides whether it passes the grid) with a normal drawn uniformly on the sphere; a cut that
    leaves a sliver under 1 cm thick is skipped. The two sides of a cut move apart along its
    normal's horizontal part by a gap drawn from ``spread_m`` (m). The fragments keep the rock's
    contact properties; they float or overlap until :func:`settle` drops them.

    Args:
        rock: The rock.
        rng: The generator.
        pieces: Fragments wanted (>= 1).
        spread_m: Range of the gap opened by each cut (m).

    Raises:
        InvalidParameter: ``pieces`` below 1.
    """
    if isinstance(pieces, bool) or not isinstance(pieces, int) or pieces < 1:
        raise InvalidParameter("split_rock.pieces", pieces, "an integer >= 1")
    parts = [rock.vertices]
    for _ in range(pieces - 1):
        parts.sort(key=lambda v: -sorted(extents(v))[1])
        v = parts[0]
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        c = v.mean(axis=0) + n * float(rng.normal(0.0, 0.1 * float(np.ptp(v @ n))))
        halves = _cut(v, n, float(n @ c))
        if halves is None:
            continue
        h = np.array([n[0], n[1], 0.0])
        h = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-3 else np.array([1.0, 0.0, 0.0])
        gap = 0.5 * float(rng.uniform(*spread_m)) * h
        parts = [halves[0] - gap, halves[1] + gap, *parts[1:]]
    out = []
    for v in parts:
        try:
            out.append(lying(ConvexRock.from_points(v, **_props(rock))))
        except InvalidParameter:
            continue  # a degenerate fragment: dust
    return tuple(out)


def lying(rock: ConvexRock) -> ConvexRock:
    """The rock turned about its centroid to lie on its largest face (a fragment that toppled)."""
    v = rock.vertices
    areas = [
        0.5 * float(np.linalg.norm(sum(np.cross(v[f[k]] - v[f[0]], v[f[k + 1]] - v[f[0]]) for k in range(1, len(f) - 1))))
        for f in rock.faces
    ]
    n = rock.normals[int(np.argmax(areas))]
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(n, down)
    s, c = float(np.linalg.norm(axis)), float(n @ down)
    if s < 1e-9:
        rot = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        k = axis / s
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        rot = np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)  # Rodrigues: n -> down
    centre = v.mean(axis=0)
    return ConvexRock.from_points((v - centre) @ rot.T + centre, **_props(rock))


def _cut(v: np.ndarray, n: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray] | None:
    """A convex point set's two halves by the plane ``n @ x = b`` (hulls of each side's points and
    of the crossings of all point pairs: equal to the exact clip for a convex set), or None."""
    s = v @ n - b
    lo, hi = v[s < 0.0], v[s > 0.0]
    if len(lo) < 3 or len(hi) < 3 or -s.min() < 0.01 or s.max() < 0.01:
        return None
    i, j = np.nonzero((s[:, None] < 0.0) & (s[None, :] > 0.0))
    t = s[i] / (s[i] - s[j])
    cross = v[i] + t[:, None] * (v[j] - v[i])
    return np.vstack([lo, cross]), np.vstack([hi, cross])


def settle(rocks: list[ConvexRock], grid_z: float) -> list[ConvexRock]:
    """Rocks dropped onto the grid top (z = ``grid_z``, m) and onto each other, lowest first."""
    out: list[ConvexRock] = []
    for r in sorted(rocks, key=lambda r: r.base_z):
        down = ConvexRock.from_points(r.vertices - np.array([0.0, 0.0, r.base_z - grid_z]), **_props(r))
        lift, _ = _lift(down, out)
        out.append(down if lift <= 0.0 else ConvexRock.from_points(down.vertices + np.array([0.0, 0.0, lift]), **_props(r)))
    return out


def shifted(rock: ConvexRock, dx: float, dy: float) -> ConvexRock:
    """The rock moved horizontally by (dx, dy) (m): a rock that slid."""
    return ConvexRock.from_points(rock.vertices + np.array([dx, dy, 0.0]), **_props(rock))


def _props(rock: ConvexRock) -> dict[str, object]:
    return {k: getattr(rock, k) for k in ("stiffness", "damping", "friction", "friction_stiffness",
                                          "friction_damping", "break_time", "min_feed_force")}
