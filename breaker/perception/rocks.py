"""Rocks from a scan: the grid plane, the points above it cut into rocks, each measured.

:func:`perceive` reads one :class:`~breaker.perception.cloud.PointCloud` against its
:class:`~breaker.model.site.Site` and returns a :class:`Scene`: the grid plane and one
:class:`RockDetection` per rock (largest first), each with its size, top, whether it passes the
grid's openings, and a :class:`BreakingPoint` near its top on a face flat enough for the hammer,
with uncertainties.

What a scan shows of a rock is its surface facing the sensor: the far flank is hidden, so the seen
footprint is a lower bound of the true one. An upper bound is the seen surface with its shadow
(each seen point carried along its ray down to the grid plane): a convex rock lying in the open
lies inside it. A rock *passes* only when that upper bound passes the opening and nothing it
touches (another rock, points too few to be one) can hide more of it; it is *too big* when the
seen part alone cannot pass; in between its size is *unsure* (``size_sure`` False): it is not
said to pass, so it is not left on the grid as cleared.

An unusable scan (no points, too few rays returned, too few points on the grid plane: a sensor
dropout) raises :class:`~breaker.errors.PerceptionError`, so no detection, and nothing that could
start a motion, comes out of it. An empty grid gives a :class:`Scene` with no detections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from breaker.errors import PerceptionError
from breaker.model.site import Site
from breaker.perception.cloud import PointCloud
from breaker.perception.config import PerceptionConfig
from breaker.perception.plane import Plane, fit_plane
from breaker.perception.segment import clusters, split_by_peaks


@dataclass(frozen=True)
class BreakingPoint:
    """Where to hammer a rock.

    Attributes:
        point_m: The point on the rock's surface, base frame (m), shape (3,).
        approach: Unit direction the tool moves along into the rock (the face normal reversed).
        face_tilt_rad: The face's angle against the horizontal (rad).
        point_sigma_m: Standard uncertainty of the point along the normal (m).
        approach_sigma_rad: Standard uncertainty of the direction (rad).
    """

    point_m: np.ndarray
    approach: np.ndarray
    face_tilt_rad: float
    point_sigma_m: float
    approach_sigma_rad: float


@dataclass(frozen=True)
class RockDetection:
    """One rock seen in a scan.

    Attributes:
        centroid_m: Mean of its points (m), shape (3,).
        top_m: Its highest point (m), shape (3,).
        extents_m: Footprint length and width along its principal axes, height above the grid (m).
        extents_sigma_m: Standard uncertainty of each extent (m): the point spacing and noise.
        passes: Whether it certainly passes the grid's openings: the second largest extent of its
            upper bound (``extents_max_m``) below the opening, and nothing beside it that could
            hide more of it (see the module docstring).
        pass_margin_m: Second largest seen extent minus the opening (m).
        breaking_point: Where to hammer it, or None when no face near its top is flat enough:
            the first of ``candidates``.
        cell: The grid cell under its top, or None off the grid.
        points: Points it was measured from.
        surface_m: Those points (m), shape (points, 3), read-only: its seen surface.
        candidates: Breaking points on distinct faces, the flattest first (the autopilot takes
            the first one in the boom's workspace).
        extents_max_m: Upper bound of the extents (m): the seen surface with its shadow on the grid.
        size_note: Why its size is unsure ("" when it surely passes or surely does not).
    """

    centroid_m: np.ndarray
    top_m: np.ndarray
    extents_m: tuple[float, float, float]
    extents_sigma_m: float
    passes: bool
    pass_margin_m: float
    breaking_point: BreakingPoint | None
    cell: int | None
    points: int
    surface_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False, compare=False)
    candidates: tuple[BreakingPoint, ...] = field(default=(), repr=False, compare=False)
    extents_max_m: tuple[float, float, float] | None = None
    size_note: str = ""

    @property
    def size_sure(self) -> bool:
        """Whether it surely passes or surely does not (its seen part alone is too big)."""
        return not self.size_note


@dataclass(frozen=True)
class Scene:
    """What one scan shows.

    Attributes:
        time_s: The scan's time (s).
        plane: The grid plane.
        rocks: The rocks, largest first.
    """

    time_s: float
    plane: Plane
    rocks: tuple[RockDetection, ...]

    @property
    def too_big(self) -> tuple[RockDetection, ...]:
        """The rocks not sure to pass the grid: the ones to break (the unsure ones included)."""
        return tuple(r for r in self.rocks if not r.passes)


def perceive(cloud: PointCloud, site: Site, config: PerceptionConfig | None = None) -> Scene:
    """The grid plane and the rocks of a scan.

    Raises:
        PerceptionError: The scan is unusable (see the module docstring).
        SiteError: The site gives no ``grid.bar_width_m`` (the opening).
    """
    cfg = config or PerceptionConfig()
    opening = site.opening_m
    pts = cloud.points
    if len(pts) == 0 or cloud.return_fraction < cfg.min_return_fraction:
        raise PerceptionError(
            "scan", f"{len(pts)} of {cloud.rays} rays",
            f"returned under {cfg.min_return_fraction:g} of its rays: unusable, nothing is detected",
        )
    plane = fit_plane(pts, cfg.plane_threshold_m)
    if plane.inliers < cfg.min_grid_points:
        raise PerceptionError(
            "scan", f"{plane.inliers} grid points",
            f"fewer than {cfg.min_grid_points} on the grid plane: unusable, nothing is detected",
        )
    h = plane.height(pts)
    above = pts[h > cfg.rock_height_m]
    ha = plane.height(above)
    groups = [
        g[part]
        for g in clusters(above, cfg.cluster_radius_m, cfg.min_rock_points)
        for part in split_by_peaks(above[g], ha[g], cfg.cluster_radius_m, cfg.peak_prominence_m)
        if len(part) >= cfg.min_rock_points
    ]
    groups.sort(key=len, reverse=True)
    noise = float(site.sensor_range_noise_m or 0.0)
    rocks = [_measure(above[g], plane, site, opening, noise, cfg) for g in groups]
    low = pts[(h > 0.5 * cfg.plane_threshold_m) & (h <= cfg.rock_height_m)]  # a flank's foot, or a bar's noise
    rocks = _bound_sizes(rocks, above, groups, low, plane, cloud.sensor_position_m, opening, cfg)
    return Scene(cloud.time_s, plane, tuple(rocks))


def shadow(points: np.ndarray, plane: Plane, sensor_m: np.ndarray) -> np.ndarray | None:
    """Each point carried along its ray from the sensor down to the plane (m), or None when
    the sensor is not above the plane (no ray comes down to it)."""
    d = points - sensor_m
    down = d @ plane.normal
    if float(plane.height(sensor_m[None, :])[0]) <= 0.0 or np.any(down >= 0.0):
        return None
    t = -plane.height(points) / down
    return np.asarray(points + np.maximum(t, 0.0)[:, None] * d)


def _bound_sizes(
    rocks: list[RockDetection], above: np.ndarray, groups: list[np.ndarray], low: np.ndarray, plane: Plane,
    sensor_m: np.ndarray, opening: float, cfg: PerceptionConfig,
) -> list[RockDetection]:
    """Each rock with its size's upper bound and whether it surely passes (the module docstring).

    The bound holds the rock's points, the points too low to be a rock's (``low``) beside it (a
    flank's foot near the grid), and the shadows of both; it passes the opening only by two
    standard uncertainties of an extent."""
    shadows = [shadow(r.surface_m, plane, sensor_m) for r in rocks]
    used = np.zeros(len(above), dtype=bool)
    for g in groups:
        used[g] = True
    stray = above[~used]  # points above the grid in no rock: a rock mostly hidden, or noise
    rays = [None if sh is None else _rays(r.surface_m, sh, cfg.cluster_radius_m) for r, sh in zip(rocks, shadows, strict=True)]
    out = []
    for k, (r, sh) in enumerate(zip(rocks, shadows, strict=True)):
        second = sorted(r.extents_m)[1]
        if sh is None:
            out.append(replace(r, passes=False, size_note="" if second >= opening else "no sensor position: size unbounded"))
            continue
        foot = low[_within(r.surface_m, low, cfg.cluster_radius_m)] if len(low) else low
        fsh = shadow(foot, plane, sensor_m) if len(foot) else None
        fp = np.vstack([r.surface_m, sh, *(() if fsh is None else (foot, fsh))])
        xy = fp[:, :2] - fp[:, :2].mean(axis=0)
        _, vecs = np.linalg.eigh(xy.T @ xy)
        span = np.ptp(xy @ vecs, axis=0) + (r.extents_m[0] - _seen_span(r.surface_m))
        ext_max = (float(span.max()), float(span.min()), r.extents_m[2])
        big = sorted(ext_max)[1]
        note = ""
        if second < opening:
            tree = cKDTree(r.surface_m)
            front = [j for j, ray in enumerate(rays) if j != k and ray is not None and _overlap(r.surface_m, ray, cfg.cluster_radius_m)
                     and _near(tree, ray, cfg.cluster_radius_m)]
            if front:
                note = f"{len(front)} other rock(s) in front of it may hide part of it"
            elif len(stray) and (_near(cKDTree(stray), _rays(r.surface_m, sh, cfg.cluster_radius_m), cfg.cluster_radius_m)
                                 or _near(tree, stray, cfg.cluster_radius_m)):
                note = "beside points too few to be a rock (a rock mostly hidden)"
            elif big >= opening:
                note = f"seen {second:.3f} m, up to {big:.3f} m with its hidden side (opening {opening:.3f} m)"
            elif big + 2.0 * r.extents_sigma_m >= opening:
                note = (f"seen {second:.3f} m, up to {big:.3f} m with its hidden side, within two uncertainties "
                        f"({r.extents_sigma_m:.3f} m) of the opening ({opening:.3f} m)")
        out.append(replace(r, passes=second < opening and not note, extents_max_m=ext_max, size_note=note))
    return out


def _rays(points: np.ndarray, shadows: np.ndarray, spacing_m: float) -> np.ndarray:
    """Points along each ray segment from a seen point to its shadow, at most ``spacing_m`` (m)
    apart, the seen points excluded (m)."""
    longest = float(np.max(np.linalg.norm(shadows - points, axis=1), initial=0.0))
    f = np.linspace(0.0, 1.0, max(2, math.ceil(longest / spacing_m)) + 1)[1:]
    return np.asarray((points[None, :, :] + f[:, None, None] * (shadows - points)[None, :, :]).reshape(-1, 3))


def _within(a: np.ndarray, b: np.ndarray, radius_m: float) -> np.ndarray:
    """Which of ``b`` lie within ``radius_m`` (m) of a point of ``a`` in plan (a mask)."""
    return np.asarray(np.isfinite(cKDTree(a[:, :2]).query(b[:, :2], distance_upper_bound=radius_m)[0]))


def _overlap(a: np.ndarray, b: np.ndarray, margin_m: float) -> bool:
    """Whether the bounding boxes of two point sets come within ``margin_m`` (m) (a cheap first test)."""
    return bool(np.all(a.min(axis=0) - margin_m <= b.max(axis=0)) and np.all(b.min(axis=0) - margin_m <= a.max(axis=0)))


def _near(tree: cKDTree, points: np.ndarray, radius_m: float) -> bool:
    """Whether any of ``points`` lies within ``radius_m`` (m) of the tree's points."""
    return bool(np.isfinite(tree.query(points, distance_upper_bound=radius_m)[0]).any())


def _seen_span(p: np.ndarray) -> float:
    """The largest footprint span of points along their principal axis (m), no edge allowance."""
    xy = p[:, :2] - p[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    return float(np.ptp(xy @ vecs, axis=0).max())


def _measure(p: np.ndarray, plane: Plane, site: Site, opening: float, noise: float, cfg: PerceptionConfig) -> RockDetection:
    h = plane.height(p)
    top = p[int(np.argmax(h))]
    xy = p[:, :2] - p[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    proj = xy @ vecs
    tree = cKDTree(p)
    spacing = float(np.median(tree.query(p, k=2)[0][:, 1])) if len(p) > 1 else 0.0
    span = proj.max(axis=0) - proj.min(axis=0) + spacing  # an edge lies about half a spacing out
    ext = (float(span.max()), float(span.min()), float(h.max()) + 0.5 * spacing)
    second = sorted(ext)[1]
    cell = site.cell_at(float(top[0]), float(top[1]))
    radius = min(max(cfg.face_radius_fraction * second, cfg.min_face_radius_m), cfg.normal_radius_m)
    points = _breaking_points(p, h, tree, plane, noise, radius, cfg)
    return RockDetection(
        p.mean(axis=0), top, ext, math.hypot(spacing, noise), second < opening, second - opening,
        points[0] if points else None, cell, len(p), _frozen(p), points,
    )


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def _breaking_points(
    p: np.ndarray, h: np.ndarray, tree: cKDTree, plane: Plane, noise: float, radius: float, cfg: PerceptionConfig,
) -> tuple[BreakingPoint, ...]:
    """Flat faces near the top, the flattest first, each a neighbourhood from the others.

    A candidate is a surface point within ``cfg.top_band_m`` of the top. Its face is the plane
    fitted to the points within ``radius`` (m) of it: a face if they lie on the plane within
    the sensor's noise and ``cfg.face_roughness_m`` (a neighbourhood across an edge does not),
    flat enough if its tilt plus two standard deviations is within ``cfg.max_face_tilt_rad``,
    and free if no seen point over the face's footprint stands above the face (the chisel
    would meet it first). Ranked by that tilt bound plus the candidate's distance below the
    top and from the top's middle (a point in the middle of the top face, not on its rim).
    """
    cand = np.flatnonzero(h >= h.max() - cfg.top_band_m)
    middle = p[cand, :2].mean(axis=0)
    rough = math.hypot(noise, cfg.face_roughness_m)
    found: list[tuple[float, np.ndarray, BreakingPoint]] = []
    for i in cand:
        nb = tree.query_ball_point(p[i], radius)
        k = len(nb)
        if k < cfg.min_normal_points:
            continue
        q = p[nb]
        c = q.mean(axis=0)
        _, sv, vt = np.linalg.svd(q - c, full_matrices=False)
        n = vt[2] if vt[2] @ plane.normal > 0 else -vt[2]
        rms = float(sv[2]) / math.sqrt(k)
        if rms > rough:
            continue  # not one plane: an edge or a corner
        tilt = math.acos(min(1.0, float(n @ plane.normal)))
        spread = float(sv[:2].mean()) / math.sqrt(k)  # the neighbourhood's RMS radius in its plane
        sigma_dir = math.atan2(math.sqrt(rms**2 + noise**2) / math.sqrt(k), max(spread, 1e-6))
        bound = tilt + 2.0 * sigma_dir
        if bound > cfg.max_face_tilt_rad:
            continue
        over = tree.query_ball_point(c, 1.5 * radius)
        if over and float(np.max((p[over] - c) @ n)) > 3.0 * rough + 0.01:
            continue  # a seen point above the face within the chisel's reach
        bp = BreakingPoint(c, -n, tilt, math.sqrt(rms**2 + noise**2 / k), sigma_dir)
        offset = float(np.linalg.norm(p[i, :2] - middle)) + float(h.max() - h[i])
        found.append((bound + offset / max(radius, 1e-6) * 0.05, c, bp))
    found.sort(key=lambda f: f[0])
    out: list[tuple[np.ndarray, BreakingPoint]] = []
    for _, c, bp in found:
        if all(float(np.linalg.norm(c - o)) >= radius for o, _ in out):
            out.append((c, bp))
            if len(out) >= cfg.max_candidates:
                break
    return tuple(bp for _, bp in out)
