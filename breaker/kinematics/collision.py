"""Collision distances of the boom, and a minimum distance as a limit of the QP IK.

:class:`CollisionModel` reads the boom's collision geometry (the URDF's ``<collision>``
elements) into Pinocchio's geometry model (coal shapes) and adds the obstacles: the grid frame
(a slab under the grid's outline, its top at ``grid.top_z_m``) and convex rocks (their vertices,
base frame). Its pairs: every boom shape against every obstacle, and the boom's shapes against
each other on links two or more joints apart (self collision). :meth:`CollisionModel.distances`
gives each pair's distance (m; negative inside), and with Jacobians the rate of each distance
per joint: for nearest points ``p_a`` on a boom link and ``p_b`` on an obstacle or another link,
``d' = n . (v(p_a) - v(p_b))`` with ``n`` the unit vector from ``p_b`` to ``p_a``.

:class:`CollisionLimit` is a nonlinear state limit of :class:`~breaker.kinematics.QpIK`: one
linearised row per pair, ``-J_d dq <= d - d_min``, the exact distances at the step's end point as
its margins. With a velocity damper (Faverjon and Tournassoud) a pair closer than an influence
distance ``d_i`` may approach only at ``v_max (d - d_min) / (d_i - d_min)`` (m/s), so the reference
slows down gradually and a hydraulic boom lagging it does not overshoot the distance. Switch it on (:attr:`CollisionLimit.active`) for free travel only: in a contact
approach the tool meets a rock by design.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter, ModelError
from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint
from breaker.kinematics.limits.limit import Limit
from breaker.model import Boom
from breaker.model.site import Site

#: Thickness of the grid frame's slab below its top (m): a shape, not a number of a boom.
GRID_SLAB_M = 0.2
#: A pair is evaluated exactly when its broad-phase bound is within this of the limit's reach
#: (the damper's influence distance, else the least distance) (m): far more than one control
#: step of travel, so a pair left out cannot reach the limit before it is evaluated again.
CUTOFF_MARGIN_M = 0.15


class CollisionModel:
    """The boom's collision shapes, the obstacles and their distances.

    Args:
        boom: The boom (its URDF must give ``<collision>`` elements).
        site: The site: the grid frame is an obstacle.
        rocks: Obstacles as convex point sets, base frame (m), each shape (V, 3).
        self_collision: Include pairs of the boom's own links two or more joints apart.

    Raises:
        ModelError: The URDF gives no collision geometry.
        InvalidParameter: A rock is not a point set spanning a volume.
    """

    def __init__(self, boom: Boom, site: Site, rocks: Sequence[np.ndarray] = (), self_collision: bool = True):
        coal = _coal()
        self.boom = boom
        self.model = boom.model
        self.data = self.model.createData()
        geom = pin.buildGeomFromUrdfString(self.model, boom.description.xml, pin.GeometryType.COLLISION)
        n_boom = len(geom.geometryObjects)
        if n_boom == 0:
            raise ModelError(
                "collision", 0, "the URDF gives no <collision> elements: the boom has no collision geometry",
                boom.description.path and str(boom.description.path),
            )
        self.boom_shapes = [o.name for o in geom.geometryObjects]
        c, s = math.cos(site.grid_yaw_rad), math.sin(site.grid_yaw_rad)
        frame = pin.SE3(
            np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]),
            np.array([*site.grid_center_m, site.grid_top_z_m - 0.5 * GRID_SLAB_M]),
        )
        size = (site.rows * site.cell_pitch_m, site.columns * site.cell_pitch_m, GRID_SLAB_M)
        obstacles: list[tuple[str, Any, pin.SE3]] = [("grid_frame", coal.Box(*size), frame)]
        for k, v in enumerate(rocks):
            pts = np.asarray(v, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4:
                raise InvalidParameter(f"rocks[{k}]", pts.shape, "at least 4 points (m), shape (V, 3)")
            obstacles.append((f"rock_{k}", _convex(pts), pin.SE3.Identity()))
        for name, shape, placement in obstacles:
            geom.addGeometryObject(pin.GeometryObject(name, 0, 0, placement, shape))
        self.obstacles = [name for name, _, _ in obstacles]
        objs = geom.geometryObjects
        for a in range(n_boom):
            for b in range(n_boom, len(objs)):
                geom.addCollisionPair(pin.CollisionPair(a, b))
        if self_collision:
            for a in range(n_boom):
                for b in range(a + 1, n_boom):
                    if abs(objs[a].parentJoint - objs[b].parentJoint) >= 2:
                        geom.addCollisionPair(pin.CollisionPair(a, b))
        self.geom = geom
        self.geom_data = pin.GeometryData(geom)
        self.pairs = [(objs[p.first].name, objs[p.second].name) for p in geom.collisionPairs]
        # broad phase: each shape's local box (its AABB in its own frame), the pairs' indices
        lo, hi = [], []
        for o in objs:
            o.geometry.computeLocalAABB()
            lo.append(np.asarray(o.geometry.aabb_local.min_, dtype=float))
            hi.append(np.asarray(o.geometry.aabb_local.max_, dtype=float))
        self._local_lo = np.array(lo)
        self._local_c, self._local_h = 0.5 * (np.array(lo) + np.array(hi)), 0.5 * (np.array(hi) - np.array(lo))
        self._world_c, self._world_h = np.zeros_like(self._local_c), np.zeros_like(self._local_h)
        self._n_boom = n_boom  # shapes 0..n_boom-1 move with the boom; the obstacles are fixed
        self._static_boxes: bool | None = None
        self._first = np.array([p.first for p in geom.collisionPairs], dtype=int)
        self._second = np.array([p.second for p in geom.collisionPairs], dtype=int)
        self._joints = [o.parentJoint for o in objs]
        #: Narrow-phase evaluations made (pairs), and pairs the broad phase answered.
        self.evaluated = self.culled = 0
        #: The pairs evaluated exactly by the latest :meth:`distances`.
        self.last_evaluated: list[int] = []
        # the latest narrow phase: (q, cutoff) -> distances, evaluated pairs, their nearest points
        # (a step's end point is the next step's start: its distances are asked twice)
        self._memo: tuple[bytes, float | None, np.ndarray, list[int], list[tuple[np.ndarray, np.ndarray, np.ndarray]]] | None = None

    def distances(
        self, q: np.ndarray, jacobians: bool = False, cutoff: float | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Each pair's distance at ``q`` (m; negative: penetration depth), and with ``jacobians``
        their rates per joint (m/rad), shape (pairs, nq).

        With ``cutoff`` (m), a broad phase first bounds each pair's distance from below by the
        distance of the two shapes' world-aligned boxes (each shape's local box, placed); a pair
        whose bound is at least ``cutoff`` is not evaluated: its entry is that bound (a lower
        bound of the true distance, itself >= ``cutoff``) and its rates are zero. Pairs below
        the cutoff are exact.
        """
        model, data, geom, gdata = self.model, self.data, self.geom, self.geom_data
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        memo = self._memo
        if memo is not None and memo[0] == key and memo[1] == cutoff:
            # the same configuration as the latest narrow phase: its answer (exactly the same)
            _, _, d_memo, near, points = memo
            d = d_memo.copy()
            self.last_evaluated = list(near)
            if not jacobians:
                return d, None
            pin.computeJointJacobians(model, data, q)
        else:
            if jacobians:
                pin.computeJointJacobians(model, data, q)
            else:
                pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, geom, gdata)
            n = len(self.pairs)
            if cutoff is None:
                pin.computeDistances(geom, gdata)
                near = list(range(n))
                d = np.array([r.min_distance for r in gdata.distanceResults])
                results = list(gdata.distanceResults)
            else:
                d = self._bounds()
                near = np.flatnonzero(d < cutoff).tolist()
                results = [pin.computeDistance(geom, gdata, k) for k in near]
                for k, res in zip(near, results, strict=True):
                    d[k] = res.min_distance
                self.culled += n - len(near)
                results = [None] * n if not near else _spread(near, results, n)
            self.evaluated += len(near)
            self.last_evaluated = list(near)
            points = []
            for k in near:
                res = results[k]
                assert res is not None
                points.append((np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()), np.array(res.normal)))
            self._memo = (key, cutoff, d.copy(), list(near), points)
            if not jacobians:
                return d, None
        J = np.zeros((len(self.pairs), model.nv))
        joint_jac: dict[int, np.ndarray] = {}
        for k, (pa, pb, normal) in zip(near, points, strict=True):
            diff = pa - pb
            nrm = float(np.linalg.norm(diff))
            u = diff / nrm if nrm > 1e-9 else -normal  # coal's normal points from 1 to 2
            J[k] = u @ self._point_jacobian(self._joints[self._first[k]], pa, joint_jac)
            J[k] -= u @ self._point_jacobian(self._joints[self._second[k]], pb, joint_jac)
        return d, J

    def _bounds(self) -> np.ndarray:
        """Per pair a lower bound of its distance (m): the gap between the shapes' world boxes
        (the obstacles' boxes are fixed: computed once)."""
        oMg = self.geom_data.oMg
        nb = self._n_boom
        wc, wh = self._world_c, self._world_h
        shapes = len(self._local_lo) if self._static_boxes is None else nb
        self._static_boxes = True
        R = np.array([oMg[g].rotation for g in range(shapes)])
        t = np.array([oMg[g].translation for g in range(shapes)])
        wc[:shapes] = np.einsum("gij,gj->gi", R, self._local_c[:shapes]) + t
        wh[:shapes] = np.einsum("gij,gj->gi", np.abs(R), self._local_h[:shapes])
        gap = np.abs(wc[self._first] - wc[self._second]) - wh[self._first] - wh[self._second]
        return np.asarray(np.sqrt(np.square(np.maximum(gap, 0.0)).sum(axis=1)))

    def boom_points(self, q: np.ndarray, ring: int = 16) -> list[np.ndarray]:
        """Each boom shape at ``q`` as points whose convex hull it is (base frame, m): a box's
        corners, a cylinder's two end circles (``ring`` points each, the hull inscribed), else
        the corners of its local bounding box. For the depth sensor (the boom as an occluder)."""
        coal = _coal()
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)
        out = []
        for g in range(self._n_boom):
            shape = self.geom.geometryObjects[g].geometry
            if isinstance(shape, coal.Cylinder):
                a = np.linspace(0.0, 2.0 * math.pi, ring, endpoint=False)
                circle = np.column_stack([shape.radius * np.cos(a), shape.radius * np.sin(a)])
                local = np.vstack([np.column_stack([circle, np.full(ring, z)]) for z in (-shape.halfLength, shape.halfLength)])
            else:  # a box's bounding box is the box
                lo, hi = self._local_lo[g], 2.0 * self._local_c[g] - self._local_lo[g]
                local = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            m = self.geom_data.oMg[g]
            out.append(local @ np.asarray(m.rotation).T + np.asarray(m.translation))
        return out

    def min_distance(self, q: np.ndarray, cutoff: float | None = None) -> tuple[float, tuple[str, str]]:
        """The least distance at ``q`` (m) and its pair's shape names (exact below ``cutoff``,
        see :meth:`distances`)."""
        d, _ = self.distances(q, cutoff=cutoff)
        k = int(np.argmin(d))
        return float(d[k]), self.pairs[k]

    def _point_jacobian(self, joint: int, point: np.ndarray, cache: dict[int, np.ndarray]) -> np.ndarray:
        """Translational Jacobian of a point fixed on ``joint``'s body (base frame), shape (3, nv);
        ``cache`` keeps each joint's Jacobian for one configuration."""
        if joint == 0:
            return np.zeros((3, self.model.nv))
        J = cache.get(joint)
        if J is None:
            J = cache[joint] = pin.getJointJacobian(self.model, self.data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = point - self.data.oMi[joint].translation
        return np.asarray(J[:3] - _skew(r) @ J[3:])


class CollisionLimit(Limit):
    """``d + J_d dq >= d_min`` for every pair of a :class:`CollisionModel` (m).

    Args:
        collision: The collision model.
        d_min: The least distance allowed (m), >= 0.
        active: Start switched on.
        damper: ``(d_i, v_max)``: influence distance (m, > ``d_min``) and approach speed at it
            (m/s, > 0) of the velocity damper; None for the bare distance rows.

    Pairs whose broad-phase bound is beyond :attr:`cutoff` (the reach plus
    :data:`CUTOFF_MARGIN_M`) get a zero row (see :meth:`CollisionModel.distances`).

    Raises:
        InvalidParameter: ``d_min`` negative or not finite, or a bad damper.
    """

    def __init__(self, collision: CollisionModel, d_min: float, active: bool = False,
                 damper: tuple[float, float] | None = None):
        if not (math.isfinite(d_min) and d_min >= 0.0):
            raise InvalidParameter("CollisionLimit.d_min", d_min, "a finite distance >= 0 (m)")
        if damper is not None and not (math.isfinite(damper[0]) and damper[0] > d_min and math.isfinite(damper[1]) and damper[1] > 0.0):
            raise InvalidParameter("CollisionLimit.damper", damper, "(influence distance > d_min (m), speed > 0 (m/s))")
        self.collision = collision
        self.d_min = float(d_min)
        self.active = active
        self.damper = damper
        self.closest = math.inf  # least distance seen at a step's end while active (m)
        # pairs farther than this are left to the broad phase (their rows cannot bind in a step)
        self.cutoff = (self.d_min if damper is None else damper[0]) + CUTOFF_MARGIN_M

    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """One row per pair: ``-J_d dq <= d - d_min`` (with the damper, the lesser of that and
        ``v_max dt (d - d_min) / (d_i - d_min)`` where ``d < d_i``)."""
        d, J = self.collision.distances(configuration.q, jacobians=True, cutoff=self.cutoff)
        assert J is not None
        h = d - self.d_min
        if self.damper is not None:
            d_i, v = self.damper
            h = np.where((d < d_i) & (h > 0.0), np.minimum(h, v * dt * h / (d_i - self.d_min)), h)
        return Constraint(-J, h)

    def margin(self, end: Configuration) -> np.ndarray:
        """Exact ``d - d_min`` at ``end`` (m)."""
        d, _ = self.collision.distances(end.q, cutoff=self.cutoff)
        self.closest = min(self.closest, float(d.min()))
        return d - self.d_min


def _coal() -> Any:
    """The coal module (installed with Pinocchio; untyped: used through Any)."""
    return importlib.import_module("coal")


def _spread(near: list[int], results: list[Any], n: int) -> list[Any]:
    """``results`` (one per index of ``near``) at their indices of a list of ``n``."""
    out: list[Any] = [None] * n
    for k, res in zip(near, results, strict=True):
        out[k] = res
    return out


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def _convex(points: np.ndarray) -> Any:
    """A coal convex hull of ``points`` (its own qhull)."""
    coal = _coal()

    vec = coal.StdVec_Vec3s()
    for v in points:
        vec.append(np.asarray(v, dtype=float))
    try:
        return coal.Convex.convexHull(vec, False, None)
    except Exception as err:  # coal raises its own C++ errors for a flat set
        raise InvalidParameter("rock points", points.shape, f"points spanning a volume ({err})") from None
