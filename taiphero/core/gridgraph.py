"""The 8-connected grid graph: path lengths through free cells.

One graph for every geodesic the project measures: the mapping tour's coverage
goals and the report's distances along the arena. (The planner's graph is its
own: navfn's cell costs weigh its edges.)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra


def grid_graph(mask: np.ndarray, resolution: float):
    """8-connected graph over the True cells of ``mask[iy, ix]``, edges weighted by
    their length in metres (resolution, or resolution * sqrt 2 on a diagonal).
    Returns (csr graph, node) with node[iy, ix] the cell's vertex, -1 off the mask."""
    h, w = mask.shape
    node = np.full(mask.shape, -1, dtype=np.int64)
    node[mask] = np.arange(int(mask.sum()))
    pad = np.pad(node, 1, constant_values=-1)
    rows, cols, vals = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = node
        b = pad[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        vals.append(np.full(int(both.sum()), resolution * math.hypot(dx, dy)))
    n = int(mask.sum())
    g = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(n, n)).tocsr()
    return g, node


def distances_from(graph, vertex: int) -> np.ndarray:
    """Path lengths (m) from one vertex to every vertex; inf where unconnected."""
    return dijkstra(graph, directed=False, indices=vertex)


def geodesic(mask: np.ndarray, resolution: float, start: tuple[int, int]) -> np.ndarray:
    """Path lengths (m) through the True cells of mask from cell start = (iy, ix), as
    an array of mask's shape; inf where unreachable (and everywhere if start is off
    the mask)."""
    out = np.full(mask.shape, np.inf)
    graph, node = grid_graph(mask, resolution)
    if node[start] < 0:
        return out
    out[mask] = distances_from(graph, int(node[start]))
    return out
