"""The global planner's graph: navfn-style cell costs on an 8-connected grid, and D* Lite's
heuristic on it (Koenig & Likhachev 2002). The compiled planner that the simulation
uses is taiphero.robot.planner_pool; taiphero.robot.dstar_lite is the same search in
plain Python, its reference.

Graph. Vertices are the cells of a float array ``cell_cost (H, W)``: the cost of
entering / leaving a cell per cell length, ``inf`` = blocked (see
taiphero.robot.costmap.step_cost). The cost of the edge between 8-neighbours a and b is
``distance(a, b) * (cell_cost[a] + cell_cost[b]) / 2`` with distance 1 or sqrt(2),
i.e. the integral of the cost along the segment between the two centres when each
half lies in its own cell. A diagonal edge exists only when both cells it passes
between (the two orthogonal neighbours) are unblocked: no corner cutting. Edges
are symmetric, so Pred(s) = Succ(s), and as in the paper the search runs from the
goal: g(s) estimates the cost from s to ``s_goal``.

Heuristic. h(a, b) = octile distance (cells) x the minimum finite cell cost x
(1 - 1e-7): a lower bound of every path's cost, and consistent. If an update lowers
a cell's cost below that minimum the heuristic would no longer be admissible, so
the planner then reseeds (below) with the lower minimum (rare: costmap costs are >= 1).

Floating-point ties. With unit costs, h(s_start, s) equals the cost of a shortest
path to s exactly in real arithmetic, so keys tie exactly, and the order of the
two float sums then decides whether a stale vertex is expanded before
ComputeShortestPath stops: a test (test_float_ties_between_heuristic_and_path_costs)
found a wrong g(s_start) that way. The 1e-7 shrink makes those inequalities strict
by far more than rounding error (about 1e-16 x key), at no measurable cost in
expansions. As a last guard plan() checks that the extracted path costs
rhs(s_start); if not (never seen since), it logs a warning and reseeds.

The plain-Python search (taiphero.robot.dstar_lite), measured on scenario "two"'s
costmap (158 x 202 cells at 0.05 m, start home, goal resource B, path of 191 cells;
this machine's 2 CPU cores, best of several runs):
- seeding: scipy 3.5-4 ms (6-7 ms as an undirected COO graph); a heapq Dijkstra
  on the same flat lists 28-35 ms.
- first plan (constructor + plan): 8-9 ms; the paper's Initialize() +
  ComputeShortestPath (``seed=False``, unbounded) 35-40 ms; a plan after no
  change (path extraction only) 0.3 ms.
- replan after 20 cells (a 4 x 5 box) on the path become blocked in ``cell_cost``,
  robot 30 cells before them: median 6 ms, max 11-14 ms (incremental, no reseed).
- the same box as sensed obstacles through Costmap: Costmap.update 0.7 ms
  (~840 cells change cost through inflation), then update_cells + plan median
  7 ms, max 20 ms with the default budget, vs median 44-53 ms, max 76-92 ms for
  the unbounded incremental repair.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

# update_cells reseeds at once when changed cells x this ratio exceed max_expansions
RESEED_CHANGE_RATIO = 4

INF = math.inf
SQRT2 = math.sqrt(2.0)
R2 = SQRT2 - 1.0
# The heuristic is shrunk by this factor so that it is consistent with a margin; see
# "Floating-point ties" in the module docstring.
H_SHRINK = 1.0 - 1e-7

Cell = tuple[int, int]


def padded_index(cell: Cell, shape: tuple[int, int]) -> int:
    """The vertex of cell (iy, ix) in the flat grid padded by one blocked cell on every side."""
    iy, ix = (int(v) for v in cell)
    h, w = shape
    if not (0 <= iy < h and 0 <= ix < w):
        raise ValueError(f"cell {cell!r} lies outside the {h} x {w} grid")
    return (iy + 1) * (w + 2) + ix + 1


def as_cost(cell_cost) -> np.ndarray:
    cost = np.array(cell_cost, dtype=np.float64)
    if cost.ndim != 2 or cost.size == 0:
        raise ValueError(f"cell_cost must be a non-empty 2-D array, got shape {cost.shape}")
    if np.isnan(cost).any():
        raise ValueError("cell_cost must not contain NaN")
    if (cost <= 0).any() or np.isneginf(cost).any():
        raise ValueError("cell costs must be > 0 (inf = blocked)")
    return cost


def neighbours(wp: int) -> tuple:
    """The 8 neighbours of a vertex of the padded grid (row length wp), in ascending
    offset: (offset, length, a, b) with a, b the offsets of the two cells a diagonal
    passes between (0, 0 when straight)."""
    return tuple(
        (dy * wp + dx, SQRT2 if dx and dy else 1.0,
         dx if dx and dy else 0, dy * wp if dx and dy else 0)
        for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dx or dy
    )


def line_offset(t: int, s: int, goal: int, wp: int) -> int:
    """Padded vertex t's offset from the line through s and the goal (rows of wp
    vertices), in units of the line's length: of the cheapest successors, `straight`
    path extraction takes the least, which keeps a path of least cost on the straight
    line where costs tie, as navfn's are."""
    sy, sx = divmod(s, wp)
    return abs((t // wp - sy) * (goal % wp - sx) - (t % wp - sx) * (goal // wp - sy))


def distance_field(cflat: np.ndarray, nb: tuple, goal: int) -> np.ndarray:
    """Exact cost-to-goal of every vertex of the padded grid whose flat cell costs are
    cflat (neighbours nb), by scipy's Dijkstra.

    The graph goes straight to CSR, both directions of every edge stored, rows in
    vertex order: half the time of an undirected COO graph (no sorting, no
    symmetrization), measured."""
    c = cflat
    finite = np.isfinite(c)
    src = np.flatnonzero(finite)  # never a border cell, so src + offset is in range
    cs = c[src]
    k = len(nb)
    cols = np.empty((k, src.size), np.int64)
    weights = np.empty((k, src.size))
    ok = np.empty((k, src.size), bool)
    for j, (o, d, a, b) in enumerate(nb):  # ascending offsets: sorted rows
        t = src + o
        cols[j] = t
        valid = finite[t]
        if a:
            valid &= finite[src + a] & finite[src + b]
        ok[j] = valid
        # the same float expression as in the search: bit-identical weights
        weights[j] = d * (cs + c[t]) / 2
    ok_t = ok.T
    n = c.size
    counts = np.zeros(n, np.int64)
    counts[src] = ok_t.sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(counts)])
    graph = csr_matrix((weights.T[ok_t], cols.T[ok_t], indptr), shape=(n, n))
    return dijkstra(graph, directed=True, indices=goal)
