"""Points above the grid cut into rocks: Euclidean connected components (scipy cKDTree).

Chosen over scikit-learn's DBSCAN because it needs no further dependency (scipy ships with
Pinocchio's stack) and, with no minimum-neighbour rule, is DBSCAN with ``min_samples = 1``: the
small clusters it keeps are dropped afterwards by size.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def clusters(points: np.ndarray, radius_m: float, min_points: int) -> list[np.ndarray]:
    """Index arrays of the connected groups of ``points`` (neighbours closer than ``radius_m``).

    Groups of fewer than ``min_points`` are dropped; the rest come largest first.
    """
    n = len(points)
    if n == 0:
        return []
    pairs = cKDTree(points).query_pairs(radius_m, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    groups = [np.flatnonzero(labels == k) for k in np.unique(labels)]
    return sorted((g for g in groups if len(g) >= min_points), key=len, reverse=True)


def split_by_peaks(points: np.ndarray, heights: np.ndarray, radius_m: float, prominence_m: float) -> list[np.ndarray]:
    """Cut one connected group into rocks at the valleys between its peaks.

    Points are visited from the highest down (a watershed on the neighbourhood graph). A point
    joining two regions is a valley between two rocks when it lies more than ``prominence_m``
    below the straight line between the regions' peaks: the top of one convex rock lies above
    every such chord, two rocks side by side dip below it. Otherwise the regions merge (a bump,
    or a flank seen past an occlusion, of one rock). The point goes to its nearest neighbour's
    region.

    Returns:
        Index arrays into ``points``, one per rock.
    """
    n = len(points)
    order = np.argsort(-heights)
    neighbours = cKDTree(points).query_ball_point(points, radius_m)
    parent = np.full(n, -1)
    top = np.zeros(n, dtype=int)  # a region's highest point, at its root

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    def dip(i: int, a: int, b: int) -> float:
        pa, pb, q = points[a, :2], points[b, :2], points[i, :2]
        ab = pb - pa
        s = float(np.clip((q - pa) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
        return float(heights[a] + s * (heights[b] - heights[a]) - heights[i])

    for i in order:
        i = int(i)
        nb = np.asarray(neighbours[i], dtype=int)
        cand = nb[parent[nb] >= 0]
        if not cand.size:
            parent[i], top[i] = i, i
            continue
        roots = {root(j) for j in cand.tolist()}
        tall = sorted(roots, key=lambda r: -heights[top[r]])
        keep = tall[0]
        for r in tall[1:]:
            if dip(i, int(top[keep]), int(top[r])) < prominence_m:
                parent[r] = keep
        # the nearest done neighbour (the first of equals, as ``min`` would give)
        near = int(cand[int(np.argmin(np.square(points[cand] - points[i]).sum(axis=1)))])
        parent[i] = root(near)
    labels = np.array([root(i) for i in range(n)])
    return [np.flatnonzero(labels == k) for k in np.unique(labels)]
