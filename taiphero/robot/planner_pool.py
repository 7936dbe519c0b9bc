"""The robots' global planners: compiled D* Lite searches (taiphero.kernels.dstar) whose
state lies in one set of arrays, a row per planner.

`PlannerPool(size, shape)` holds `size` planners for grids of `shape` (H, W);
`pool.planner(i, cell_cost, goal)` gives planner i a new graph and goal and returns
a `PooledDStarLite` with the interface of taiphero.robot.dstar_lite.DStarLite (plan,
update_cells, reachable, cost_to_goal), and the same results as that planner with
``seed=False``, bit for bit, except where a start boxed into a small pocket gets
its answer (no path) without a search (see taiphero.kernels.dstar.plan; later paths
are still optimal, but may be another of several equally short ones).
`pool.planner_on_costmap(i, cost, goal)` does the same from a costmap's uint8 costs
(the traversal costs made in the kernel, bit for bit those of step_cost).
`pool.plan_many` runs many planners' searches in one launch, in parallel. A DriveSim
makes one pool for all robots of all worlds; a lone Navigator makes its own of one.

Memory: 48 bytes per padded cell and planner (cost, g, rhs and the heap's two keys in
f64; heap node and position in int32), allocated once, plus about 100 kB of scratch
per planner; on the depot map (307 x 604 cells) 9 MB per robot.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import taichi as ti

from taiphero.core import backend
from taiphero.kernels import dstar
from taiphero.robot.costmap import INSCRIBED, step_cost
from taiphero.robot.planner import H_SHRINK, Cell, as_cost, padded_index

# each costmap cost's step cost, for planners initialized on a costmap
_STEP_COSTS = step_cost(np.arange(256, dtype=np.uint8))

INF = math.inf
_NO_CELLS = np.zeros(0, np.int32)
_NO_VALUES = np.zeros(0, np.float64)
BYTES_PER_CELL = 48  # cost, g, rhs, two heap keys (f64); heap node, heap position (int32)
# planners x padded cells: Taichi indexes an ndarray with int32, and the heap keys
# hold two entries per cell
MAX_CELLS = 2 ** 30


def pool_bytes(size: int, shape: tuple[int, int]) -> int:
    """Memory of a pool of `size` planners on (H, W) grids."""
    return int(size) * (shape[0] + 2) * (shape[1] + 2) * BYTES_PER_CELL


class PlannerPool:
    """State of `size` D* Lite planners on (H, W) grids. pockets: answer a start cut
    off from the goal in a small pocket without a search (False: always search, as
    taiphero.robot.dstar_lite.DStarLite does). straight: of the cheapest paths, the
    one nearest the straight line from start to goal (DStarLite's straight_ties)."""

    def __init__(self, size: int, shape: tuple[int, int], pockets: bool = True,
                 straight: bool = False):
        backend.init()
        self.pockets = bool(pockets)
        self.straight = bool(straight)
        h, w = (int(v) for v in shape)
        self.size = int(size)
        self.shape = (h, w)
        self.n = (h + 2) * (w + 2)
        if self.size * self.n >= MAX_CELLS:
            raise ValueError(f"{self.size} planners of {self.n} cells are more than one pool "
                             f"can index (2^30 cells)")
        rows = (self.size, self.n)
        self.cost = ti.ndarray(ti.f64, rows)
        self.g = ti.ndarray(ti.f64, rows)
        self.rhs = ti.ndarray(ti.f64, rows)
        self.key = ti.ndarray(ti.f64, (self.size, 2 * self.n))
        self.node = ti.ndarray(ti.i32, rows)
        self.pos = ti.ndarray(ti.i32, rows)
        self.meta = ti.ndarray(ti.i32, (self.size, 5))
        self.metaf = ti.ndarray(ti.f64, (self.size, 2))
        # a row per concurrent search: the extracted path (a long path is extracted
        # again into a row of the grid's size), its figures, the pocket test's scratch
        self._path = np.empty((self.size, min(self.n, 4 * (h + w + 2))), np.int32)
        self._info = np.zeros((self.size, 3), np.float64)
        self._seen = np.zeros((self.size, (2 * dstar.RADIUS + 1) ** 2), np.int32)
        self._queue = np.empty((self.size, dstar.POCKET), np.int32)
        self._stamp = 0
        wp = w + 2
        self._around = np.array([dy * wp + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                                np.int32)
        self._mark = np.zeros(self.n, bool)  # scratch of _near

    def _near(self, padded: np.ndarray) -> np.ndarray:
        """The padded vertices whose incident edges change with the cells `padded`
        (each cell and its 8 neighbours), each once, ascending."""
        if padded.size == 0:
            return _NO_CELLS
        around = (padded[:, None] + self._around[None, :]).ravel()
        lo, hi = int(around.min()), int(around.max()) + 1  # only there can marks be
        self._mark[around] = True
        near = (np.flatnonzero(self._mark[lo:hi]) + lo).astype(np.int32)
        self._mark[near] = False
        return near

    def state(self) -> tuple:
        return (self.cost, self.g, self.rhs, self.key, self.node, self.pos, self.meta,
                self.metaf)

    def planner(self, index: int, cell_cost, goal: Cell) -> PooledDStarLite:
        """Planner `index` (0 <= index < size) reset to a new graph and goal."""
        return PooledDStarLite(self, self._checked_index(index), cell_cost, goal)

    def planner_on_costmap(self, index: int, cost: np.ndarray, goal: Cell) -> PooledDStarLite:
        """planner() on a costmap's uint8 costs: the traversal costs (step_cost) are
        made in the kernel, not as a float copy of the grid here."""
        return PooledDStarLite(self, self._checked_index(index), None, goal, costmap=cost)

    def _checked_index(self, index: int) -> int:
        if not 0 <= index < self.size:
            raise IndexError(f"planner {index} outside a pool of {self.size}")
        return index

    def plan_many(self, searches: list[tuple[PooledDStarLite, Cell, np.ndarray, np.ndarray]]
                  ) -> list[np.ndarray | None]:
        """Each (planner, start, cells, values) search: its cost changes (flat cells
        ``iy * W + ix`` and their new costs), then plan(start); all in one launch, in
        parallel. A planner may appear once. Returns each search's path or None."""
        if not searches:
            return []
        req = np.empty((len(searches), 2), np.int32)
        offsets = np.zeros(len(searches) + 1, np.int32)
        near_offsets = np.zeros(len(searches) + 1, np.int32)
        cells, values, nears = [], [], []
        for q, (planner, start, idx, vals) in enumerate(searches):
            planner.s_start = planner._index(start)
            req[q] = planner.index, planner.s_start
            idx, vals = planner._changes(idx, vals)
            near = self._near(idx)
            cells.append(idx)
            values.append(vals)
            nears.append(near)
            offsets[q + 1] = offsets[q] + idx.size
            near_offsets[q + 1] = near_offsets[q] + near.size
        self._stamp += 1
        dstar.plan(*self.state(), req, offsets, np.concatenate(cells),
                   np.concatenate(values), near_offsets, np.concatenate(nears), self._path,
                   self._info, self._seen, self._queue, self._stamp, int(self.pockets),
                   int(self.straight))
        out = []
        for q, (planner, start, _, _) in enumerate(searches):
            length = int(self._info[q, 0])
            path = self._path[q]
            if length == -2:  # longer than a row: extract again (nothing left to search)
                path = np.empty((1, self.n), np.int32)
                self._stamp += 1
                dstar.plan(*self.state(), req[q:q + 1], np.zeros(2, np.int32),
                           np.zeros(0, np.int32), np.zeros(0), np.zeros(2, np.int32),
                           np.zeros(0, np.int32), path, self._info[q:q + 1], self._seen,
                           self._queue, self._stamp, int(self.pockets),
                           int(self.straight))
                length, path = int(self._info[q, 0]), path[0]
            out.append(planner._result(start, length, self._info[q], path))
        return out


class PooledDStarLite:
    """One planner of a PlannerPool; see taiphero.robot.dstar_lite.DStarLite for the interface."""

    def __init__(self, pool: PlannerPool, index: int, cell_cost, goal: Cell,
                 costmap: np.ndarray | None = None):
        self.pool, self.index = pool, index
        self.shape = pool.shape
        self._wp = self.shape[1] + 2
        self.s_goal = self._index(goal)
        self.s_start = self.s_goal
        if costmap is None:
            cost = as_cost(cell_cost)
            if cost.shape != pool.shape:
                raise ValueError(f"cell_cost has shape {cost.shape}, the pool {pool.shape}")
            finite = cost[np.isfinite(cost)]
            self._hmin = float(finite.min()) if finite.size else 1.0
            self._reset(cost)
        else:
            costmap = np.ascontiguousarray(costmap, dtype=np.uint8)
            if costmap.shape != pool.shape:
                raise ValueError(f"costmap has shape {costmap.shape}, the pool {pool.shape}")
            # the least step cost of a passable cell (step_cost grows with the cost):
            # the least cost's, unless no cell is passable
            least = costmap.min(keepdims=True).reshape(1)
            self._hmin = float(step_cost(least)[0]) if least[0] < INSCRIBED else 1.0
            dstar.initialize_costmap(*self.pool.state(), self.index, costmap, self.s_goal,
                                     self._hmin * H_SHRINK, _STEP_COSTS)
        self.expanded = 0  # expansions of the last plan()
        self.reseeds = 0  # restarts from scratch (a cost below the heuristic's scale)
        self._rhs_start = INF
        self._found = False

    def _reset(self, cost: np.ndarray) -> None:
        dstar.initialize(*self.pool.state(), self.index, np.ascontiguousarray(cost),
                         self.s_goal, self._hmin * H_SHRINK)

    def _index(self, cell: Cell) -> int:
        return padded_index(cell, self.shape)

    def plan(self, start: Cell) -> np.ndarray | None:
        """Shortest path (L, 2) of (iy, ix) cells from start to the goal, or None."""
        return self.pool.plan_many([(self, start, _NO_CELLS, _NO_VALUES)])[0]

    def _result(self, start: Cell, length: int, info: np.ndarray, path: np.ndarray
                ) -> np.ndarray | None:
        self._rhs_start, self.expanded = float(info[1]), int(info[2])
        self._found = length > 0
        if length == -1:
            raise RuntimeError(f"D* Lite state inconsistent at start {start}")
        if length <= 0:
            return None
        iy, ix = np.divmod(path[:length], self._wp)
        return np.stack([iy - 1, ix - 1], axis=1)

    def _changes(self, idx: np.ndarray, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell changes as padded vertices and values for the plan kernel; a cost
        below the heuristic's scale restarts the planner here instead (then none)."""
        if idx.size == 0:
            return _NO_CELLS, _NO_VALUES
        finite = vals[np.isfinite(vals)]
        if finite.size and float(finite.min()) < self._hmin:
            # the heuristic would overestimate: start afresh with a smaller scale
            self._hmin = float(finite.min())
            self.reseeds += 1
            cost = self.cost_array()
            cost.ravel()[idx] = vals
            self._reset(cost)
            return _NO_CELLS, _NO_VALUES
        ys, xs = np.divmod(idx, self.shape[1])
        return ((ys + 1) * self._wp + xs + 1).astype(np.int32), np.ascontiguousarray(vals)

    @property
    def reachable(self) -> bool:
        return self._found

    def cost_to_goal(self) -> float:
        if not self.reachable:
            return INF
        return 0.0 if self.s_start == self.s_goal else self._rhs_start

    def update_cells(self, cells, new_cell_cost) -> int:
        """Apply cell-cost changes; the next plan() repairs the search.

        ``cells``: flat indices ``iy * W + ix`` (1-D), an (n, 2) array of (iy, ix), or
        None to compare ``new_cell_cost`` with the current costs (slow: it reads the
        pool back). ``new_cell_cost``: the (H, W) costs, of which only the listed cells
        are read, or, with flat cells, their new values as a 1-D array. Returns how
        many cells were passed."""
        h, w = self.shape
        new = np.asarray(new_cell_cost, dtype=np.float64)
        if cells is None:
            if new.shape != self.shape:
                raise ValueError(f"new_cell_cost has shape {new.shape}, expected {self.shape}")
            idx = np.flatnonzero(new != self.cost_array())
        else:
            arr = np.asarray(cells, dtype=np.int64)
            if arr.ndim == 2 and arr.shape[1] == 2:
                if ((arr < 0) | (arr >= (h, w))).any():
                    raise ValueError("cells lie outside the grid")
                idx = arr[:, 0] * w + arr[:, 1]
            elif arr.ndim <= 1:
                idx = arr.ravel()
            else:
                raise ValueError("cells must be flat indices or an (n, 2) array of (iy, ix)")
        if idx.size == 0:
            return 0
        if idx.min() < 0 or idx.max() >= h * w:
            raise ValueError("cells lie outside the grid")
        vals = new.ravel()[idx] if new.shape == self.shape else new.ravel()
        if vals.shape != idx.shape:
            raise ValueError(f"{idx.size} cells but values of shape {new.shape}")
        if np.isnan(vals).any() or (vals <= 0).any():
            raise ValueError("cell costs must be > 0 (inf = blocked)")
        padded, vals = self._changes(idx, vals)
        if padded.size:
            dstar.update_cells(*self.pool.state(), self.index, padded, vals,
                               self.pool._near(padded))
        return int(idx.size)

    # --- for tests and inspection (copies the pool's arrays: slow) ----------------

    def _row(self, arr) -> np.ndarray:
        h, w = self.shape
        return arr.to_numpy()[self.index, :self.pool.n].reshape(h + 2, w + 2)

    def cost_array(self) -> np.ndarray:
        """The planner's cell costs (H, W)."""
        return self._row(self.pool.cost)[1:-1, 1:-1].copy()

    @property
    def cell_cost(self) -> np.ndarray:
        return self.cost_array()

    def g_array(self) -> np.ndarray:
        """g of every cell (H, W)."""
        return self._row(self.pool.g)[1:-1, 1:-1].copy()

    def rhs_array(self) -> np.ndarray:
        return self._row(self.pool.rhs)[1:-1, 1:-1].copy()


class PlanSearch(NamedTuple):
    """A global search to run: the planner, the start cell, the flat cells whose cost
    changed since its last search and their new costs, the goal cell."""

    planner: PooledDStarLite
    start: tuple[int, int]
    cells: np.ndarray
    values: np.ndarray
    goal: tuple[int, int]


def plan_searches(searches: list[PlanSearch]) -> list[np.ndarray | None]:
    """Every search's path (or None), one launch per planner pool."""
    by_pool: dict[int, list[int]] = {}
    for k, s in enumerate(searches):
        by_pool.setdefault(id(s.planner.pool), []).append(k)
    out: list[np.ndarray | None] = [None] * len(searches)
    for ks in by_pool.values():
        pool = searches[ks[0]].planner.pool
        paths = pool.plan_many([(s.planner, s.start, s.cells, s.values)
                                for s in (searches[k] for k in ks)])
        for k, path in zip(ks, paths, strict=True):
            out[k] = path
    return out
