"""Rocks with shape: convex polyhedra lying on the grid, with faces, slopes and friction.

A :class:`ConvexRock` is a data object: its vertices, its faces (vertex index loops, counter-
clockwise seen from outside) and each face's plane ``n . x = b`` (``n`` the outward unit
normal), all in the base frame. Besides the contact the simulator evaluates
(:mod:`breaker.plants.sim.contact`), it answers geometric queries a simulated depth sensor needs:
:meth:`ConvexRock.signed_distance` (exact, negative inside) and :meth:`ConvexRock.ray_cast`.

:func:`random_rock` builds one from a seeded generator: a flat base ring on the grid, a flank ring
and a top ring (a plateau whose faces are tilted by the drawn ``tilt``), with random azimuths and
radii, stretched by an aspect ratio and turned by a yaw; the hull of those points is the rock,
so it rests on its lowest face (the base, on the grid top) and its top is the highest vertex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from breaker.errors import InvalidParameter
from breaker.plants.sim.rock import ROCK_DAMPING, ROCK_STIFFNESS

ROCK_FRICTION = 0.5
"""Default Coulomb friction coefficient of steel on rock (dry granite against a steel tool:
0.4-0.7 in the literature)."""

FRICTION_STIFFNESS = 3.0e6
"""Default tangential (stick) stiffness of the regularised Coulomb law (N/m): a tool stuck on a
rock moves ``F_t / k_t`` sideways (7 mm at 20 kN); low enough that the explicit tangential term
stays stable at the simulator's 2.5 ms step with the lightest tool-tip mass of the shipped booms
(about 200 kg: ``h sqrt(k_t / m) = 0.3``)."""

FRICTION_DAMPING = 2.0e4
"""Default tangential damping of the stick spring (N s/m)."""

_PLANE_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class ConvexRock:
    """A convex rock: a polyhedron in the base frame with contact and breaking properties.

    Build it with :meth:`from_points` or :func:`random_rock`; the arrays are read-only.

    Attributes:
        vertices: Hull vertices (m), shape (V, 3).
        faces: Vertex index loops of the faces, counter-clockwise seen from outside.
        normals: Outward unit normal of each face, shape (F, 3).
        offsets: Plane offset of each face, ``normals @ x <= offsets`` inside (m), shape (F,).
        stiffness: Normal contact stiffness (N/m).
        damping: Normal contact damping (N s/m).
        friction: Coulomb friction coefficient of the tool on the rock (1).
        friction_stiffness: Tangential stick stiffness of the regularised friction (N/m).
        friction_damping: Tangential damping of the stick (N s/m).
        break_time: Hammering time to break (s): a number, or a ``(low, high)`` range drawn
            uniformly by the simulator.
        min_feed_force: Normal force that counts as hammering (N); None takes the hammer's
            ``min_feed_force`` from the boom's URDF.
    """

    vertices: np.ndarray
    faces: tuple[tuple[int, ...], ...]
    normals: np.ndarray
    offsets: np.ndarray
    stiffness: float = ROCK_STIFFNESS
    damping: float = ROCK_DAMPING
    friction: float = ROCK_FRICTION
    friction_stiffness: float = FRICTION_STIFFNESS
    friction_damping: float = FRICTION_DAMPING
    break_time: float | tuple[float, float] = (2.0, 8.0)
    min_feed_force: float | None = None
    _triangles: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=float)
        n = np.array(self.normals, dtype=float)
        b = np.array(self.offsets, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
            raise InvalidParameter("ConvexRock.vertices", v.shape, "at least 4 finite points (m), shape (V, 3)")
        if n.shape != (len(self.faces), 3) or b.shape != (len(self.faces),):
            raise InvalidParameter("ConvexRock.normals", n.shape, f"one normal and offset per face ({len(self.faces)})")
        if not np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9):
            raise InvalidParameter("ConvexRock.normals", "norms", "unit vectors")
        if np.any(n @ v.T - b[:, None] > 1e-7):
            raise InvalidParameter("ConvexRock.vertices", "outside a face", "every vertex inside every face plane (convex)")
        for name in ("stiffness", "friction_stiffness"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidParameter(f"ConvexRock.{name}", value, "a finite number > 0 (N/m)")
        for name in ("damping", "friction", "friction_damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InvalidParameter(f"ConvexRock.{name}", value, "a finite number >= 0")
        lo, hi = self.break_range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise InvalidParameter("ConvexRock.break_time", self.break_time, "a time > 0 or a range 0 < low <= high (s)")
        if self.min_feed_force is not None and not self.min_feed_force >= 0.0:
            raise InvalidParameter("ConvexRock.min_feed_force", self.min_feed_force, "None or >= 0 (N)")
        tris = np.array([[v[f[0]], v[f[k]], v[f[k + 1]]] for f in self.faces for k in range(1, len(f) - 1)])
        for name, arr in (("vertices", v), ("normals", n), ("offsets", b), ("_triangles", tris)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_points(cls, points: np.ndarray, **properties: object) -> ConvexRock:
        """The convex hull of ``points`` (m, shape (N, 3)) as a rock; coplanar facets are merged.

        Args:
            points: The points.
            **properties: The other fields (stiffness, friction, break_time, ...).

        Raises:
            InvalidParameter: Fewer than 4 points, or all in one plane.
        """
        pts = np.asarray(points, dtype=float)
        try:
            hull = ConvexHull(pts)
        except (QhullError, ValueError) as err:
            raise InvalidParameter("ConvexRock points", pts.shape, f"at least 4 points spanning a volume ({err})") from None
        used = np.array(hull.vertices)
        remap = {int(j): i for i, j in enumerate(used)}
        verts = pts[used]
        normals: list[np.ndarray] = []
        offsets: list[float] = []
        members: list[set[int]] = []
        for eq, simplex in zip(hull.equations, hull.simplices, strict=True):
            nrm, off = eq[:3], -float(eq[3])
            for k, (n0, b0) in enumerate(zip(normals, offsets, strict=True)):
                if float(n0 @ nrm) > 1.0 - 1e-9 and abs(b0 - off) < 1e-9:
                    members[k].update(remap[int(j)] for j in simplex)
                    break
            else:
                normals.append(nrm)
                offsets.append(off)
                members.append({remap[int(j)] for j in simplex})
        faces = []
        for nrm, idx in zip(normals, members, strict=True):
            ids = sorted(idx)
            c = verts[ids].mean(axis=0)
            u = verts[ids[0]] - c
            u /= np.linalg.norm(u)
            w = np.cross(nrm, u)
            ang = [math.atan2(float((verts[i] - c) @ w), float((verts[i] - c) @ u)) for i in ids]
            faces.append(tuple(i for _, i in sorted(zip(ang, ids, strict=True))))
        return cls(verts, tuple(faces), np.array(normals), np.array(offsets), **properties)  # type: ignore[arg-type]

    # ------------------------------------------------------------------ properties
    @property
    def break_range(self) -> tuple[float, float]:
        """The break time range (low, high) (s)."""
        if isinstance(self.break_time, tuple):
            return float(self.break_time[0]), float(self.break_time[1])
        return float(self.break_time), float(self.break_time)

    @property
    def top_z(self) -> float:
        """Height of the highest vertex, base frame (m)."""
        return float(self.vertices[:, 2].max())

    @property
    def base_z(self) -> float:
        """Height of the lowest vertex, base frame (m): where it rests."""
        return float(self.vertices[:, 2].min())

    @property
    def x(self) -> float:
        """Mean x of the vertices, base frame (m)."""
        return float(self.vertices[:, 0].mean())

    @property
    def y(self) -> float:
        """Mean y of the vertices, base frame (m)."""
        return float(self.vertices[:, 1].mean())

    @property
    def radius(self) -> float:
        """Largest horizontal distance of a vertex from (:attr:`x`, :attr:`y`) (m)."""
        return float(np.hypot(self.vertices[:, 0] - self.x, self.vertices[:, 1] - self.y).max())

    @property
    def plan_area(self) -> float:
        """Area of the rock seen from above (m^2): where a vertical descent meets it."""
        return plan_view_area(self.vertices)

    @property
    def center(self) -> np.ndarray:
        """Mean of the vertices (m)."""
        return np.asarray(self.vertices.mean(axis=0))

    def covers(self, x: float, y: float) -> bool:
        """Whether the vertical line through (x, y) (m) meets the rock."""
        return bool(np.isfinite(self.ray_cast(np.array([x, y, self.top_z + 1.0]), np.array([0.0, 0.0, -1.0]))))

    def slope(self, face: int) -> float:
        """Angle of face ``face`` against the horizontal (rad)."""
        return math.acos(max(-1.0, min(1.0, float(self.normals[face, 2]))))

    # ------------------------------------------------------------------ queries
    def plane_distance(self, point: np.ndarray) -> tuple[float, int]:
        """The largest signed plane distance ``max_i (n_i . p - b_i)`` (m) and its face.

        Exact signed distance inside; outside a lower bound of it, exact where the nearest
        feature is a face (the contact law uses it: a tip of radius r then meets the rock
        grown by r with sharp edges).
        """
        d = self.normals @ np.asarray(point, dtype=float) - self.offsets
        i = int(np.argmax(d))
        return float(d[i]), i

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance of points to the surface (m): negative inside.

        Args:
            points: One point (3,) or many (N, 3) (m).

        Returns:
            A float array of shape () or (N,).
        """
        p = np.asarray(points, dtype=float)
        single = p.ndim == 1
        p = p.reshape(-1, 3)
        planes = p @ self.normals.T - self.offsets  # (N, F)
        inside = planes.max(axis=1)
        outside = _triangle_distance(p, self._triangles)
        out = np.where(inside <= 0.0, inside, outside)
        return out[0] if single else out

    def ray_cast(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along each ray to where it enters the rock (m); inf for a miss.

        A ray starting inside returns 0.

        Args:
            origins: Ray origins (3,) or (N, 3) (m).
            directions: Ray directions, unit vectors, same shape.

        Returns:
            Distances, shape () or (N,).
        """
        o = np.asarray(origins, dtype=float)
        d = np.asarray(directions, dtype=float)
        single = o.ndim == 1
        o, d = o.reshape(-1, 3), d.reshape(-1, 3)
        num = self.offsets - o @ self.normals.T  # (N, F): b - n.o, >= 0 inside the face plane
        den = d @ self.normals.T  # n.d
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        enter = np.where(den < -_PLANE_TOL, t, -np.inf).max(axis=1)
        leave = np.where(den > _PLANE_TOL, t, np.inf).min(axis=1)
        parallel_out = np.any((np.abs(den) <= _PLANE_TOL) & (num < 0.0), axis=1)
        hit = (enter <= leave) & (leave >= 0.0) & ~parallel_out
        dist = np.where(hit, np.maximum(enter, 0.0), np.inf)
        return dist[0] if single else dist


def _triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Unsigned distance of points (N, 3) to the nearest of triangles (M, 3, 3) (m), shape (N,)."""
    a, b, c = tri[:, 0][None], tri[:, 1][None], tri[:, 2][None]
    x = p[:, None, :]
    ab, ac = b - a, c - a
    nrm = np.cross(ab, ac)
    nrm = nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)
    h = np.sum((x - a) * nrm, axis=-1)
    proj = x - h[..., None] * nrm
    # barycentric inside test of the projection
    v0, v1, v2 = ab, ac, proj - a
    d00, d01, d11 = np.sum(v0 * v0, -1), np.sum(v0 * v1, -1), np.sum(v1 * v1, -1)
    d20, d21 = np.sum(v2 * v0, -1), np.sum(v2 * v1, -1)
    den = d00 * d11 - d01 * d01
    bv = (d11 * d20 - d01 * d21) / den
    bw = (d00 * d21 - d01 * d20) / den
    inside = (bv >= 0.0) & (bw >= 0.0) & (bv + bw <= 1.0)
    best = np.where(inside, np.abs(h), np.inf)
    for s, e in ((a, b), (b, c), (c, a)):
        se = e - s
        u = np.clip(np.sum((x - s) * se, -1) / np.sum(se * se, -1), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(x - (s + u[..., None] * se), axis=-1))
    return np.asarray(best.min(axis=1))


def random_rock(
    rng: np.random.Generator,
    x: float,
    y: float,
    base_z: float,
    top_z: float,
    radius: float,
    *,
    plateau: float = 0.4,
    tilt_rad: float = 0.15,
    aspect: float = 1.0,
    jitter: float = 0.15,
    points_per_ring: int = 7,
    plan_area: float | None = None,
    **properties: object,
) -> ConvexRock:
    """A random convex rock resting on its base at ``base_z``, its highest vertex at ``top_z``.

    Args:
        rng: The generator (the same state gives the same rock).
        x: Centre of the base ring, base frame (m).
        y: Centre of the base ring, base frame (m).
        base_z: Height of the base face, the grid top (m).
        top_z: Height of the top (m); at least 1 cm above ``base_z``.
        radius: Radius of the base ring along its long axis (m).
        plateau: Radius of the top ring as a fraction of ``radius``, in [0, 0.9].
        tilt_rad: Largest tilt of the top faces (rad), in [0, 1.2]: the top ring's points lie
            up to ``tan(tilt) * plateau * radius`` below the apex.
        aspect: Short over long axis of the base, in (0, 1].
        jitter: Relative random spread of each ring point's radius, in [0, 0.5).
        points_per_ring: Points on each of the three rings (>= 3).
        plan_area: Area of the rock's outline seen from above (m^2): where given, every point is
            moved radially from the base centre by one factor so the hull's vertical projection
            has this area (a flat disc of radius ``r`` has ``pi r^2``: the rock a vertical
            descent meets over the same area as the disc); None keeps ``radius`` as drawn.
        **properties: The other :class:`ConvexRock` fields (stiffness, friction, break_time...).

    Raises:
        InvalidParameter: A value out of its range.
    """
    height = top_z - base_z
    checks = (
        ("height", height, 0.01, math.inf), ("radius", radius, 1e-3, math.inf), ("plateau", plateau, 0.0, 0.9),
        ("tilt_rad", tilt_rad, 0.0, 1.2), ("aspect", aspect, 1e-3, 1.0), ("jitter", jitter, 0.0, 0.49),
    )
    for name, value, lo, hi in checks:
        if not (math.isfinite(value) and lo <= value <= hi):
            raise InvalidParameter(f"random_rock.{name}", value, f"within [{lo:g}, {hi:g}]")
    if points_per_ring < 3:
        raise InvalidParameter("random_rock.points_per_ring", points_per_ring, ">= 3")
    if plan_area is not None and not (math.isfinite(plan_area) and plan_area > 0.0):
        raise InvalidParameter("random_rock.plan_area", plan_area, "finite and positive (m^2)")
    yaw = float(rng.uniform(0.0, 2.0 * math.pi))
    rings = []
    # (radius fraction, height fraction): base on the grid, flank, top plateau below the apex
    flank_z = float(rng.uniform(0.45, 0.75))
    drop = min(math.tan(tilt_rad) * plateau * radius / height, 0.9 * (1.0 - flank_z)) if height > 0 else 0.0
    for r_frac, kind in ((1.0, "base"), (0.5 * (1.0 + plateau) + 0.1 * (1.0 - plateau), "flank"), (plateau, "top")):
        phi = np.sort(rng.uniform(0.0, 2.0 * math.pi, points_per_ring))
        rr = r_frac * radius * (1.0 - jitter * rng.random(points_per_ring))
        if kind == "base":
            z = np.zeros(points_per_ring)
        elif kind == "flank":
            z = height * (flank_z + 0.1 * (rng.random(points_per_ring) - 0.5))
        else:
            z = height * (1.0 - drop * rng.random(points_per_ring))
        rings.append(np.column_stack([rr * np.cos(phi), aspect * rr * np.sin(phi), z]))
    apex_r = plateau * radius * 0.3 * float(rng.random())
    apex_phi = float(rng.uniform(0.0, 2.0 * math.pi))
    apex = np.array([[apex_r * math.cos(apex_phi), aspect * apex_r * math.sin(apex_phi), height]])
    pts = np.vstack([*rings, apex])
    if plan_area is not None:
        pts[:, :2] *= math.sqrt(plan_area / plan_view_area(pts))
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pts = pts @ rot.T + np.array([x, y, base_z])
    return ConvexRock.from_points(pts, **properties)


def plan_view_area(points: np.ndarray) -> float:
    """Area of the convex hull of ``points`` seen from above (m^2): its vertical projection."""
    xy = np.asarray(points, dtype=float)[:, :2]
    return float(ConvexHull(xy).volume)  # in 2-D, qhull's "volume" is the area


def plan_view_centroid(points: np.ndarray) -> np.ndarray:
    """Centroid (x, y) of the convex hull of ``points`` seen from above (m)."""
    xy = np.asarray(points, dtype=float)[:, :2]
    poly = xy[ConvexHull(xy).vertices]
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area3 = 3.0 * float(cross.sum())
    return np.array([float(((x + xn) * cross).sum()) / area3, float(((y + yn) * cross).sum()) / area3])
