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
