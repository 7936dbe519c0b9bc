"""D* Lite (Koenig & Likhachev 2002, the optimized version of Fig. 4) in plain Python, on
the graph of taiphero.robot.planner: the reference that the compiled planner pool
(taiphero.robot.planner_pool, taiphero.kernels.dstar) is tested against.

Names follow the paper: ``g``, ``rhs``, ``km``, ``U``, ``calculate_key``,
``update_vertex``, ``compute_shortest_path``, ``s_start``, ``s_goal``, ``s_last``.
Departures, none of which change the algorithm's results:

- ``U`` is a binary heap (heapq) with lazy deletion: a dict maps each vertex in U
  to its one live heap entry; U.Update / U.Insert push a new entry, U.Remove drops
  the dict entry, and stale entries are skipped when they reach the top (the heap
  is compacted when stale entries outnumber live ones).
- Edge-cost changes (``update_cells``) recompute rhs(u) = min over Succ(u) of
  c(u, s') + g(s') for every cell whose incident edges may have changed (each changed
  cell and its 8 neighbours, which covers diagonals whose corner cell changed) instead
  of the Fig. 4 case split on c_old: the same result, without the old costs.
- UpdateVertex is skipped for a neighbour whose g and rhs did not change (its place
  in U is right, and a stale key is a lower bound that ComputeShortestPath's
  k_old < k_new test handles, as after a km change).

Storage and speed. g, rhs and the costs are flat Python lists (several times faster
than numpy scalars) over a grid padded by one blocked cell on every side (index
``(iy + 1) * (W + 2) + ix + 1``), so a neighbour needs no bounds check.

Seeding. A first D* Lite search from scratch expands most of the grid in Python.
Instead ``g`` and ``rhs`` start as an exact backward Dijkstra distance field from the
goal (``scipy.sparse.csgraph.dijkstra``, each edge stored both ways, on the same graph
with the same float edge weights), with ``U`` empty and km = 0. That is a valid D* Lite
state: every vertex is consistent and rhs(s) = min over Succ(s) of c + g exactly,
because Dijkstra's float distances satisfy the Bellman equation exactly. So the first
``plan()`` is only path extraction, and later changes are repaired incrementally.

Bounded repairs. A change that raises g over a large area (an obstacle on the
path, seen from afar, or an inflated obstacle changing hundreds of cells by a few
percent) can cost D* Lite more than a fresh seed. plan() stops the repair after
``max_expansions`` expansions and reseeds instead, and update_cells() reseeds at once
when the changed cells x RESEED_CHANGE_RATIO exceed it. ``reseeds`` counts both.
"""

from __future__ import annotations

import heapq
import logging

import numpy as np

from taiphero.robot.planner import (
    H_SHRINK,
    INF,
    R2,
    RESEED_CHANGE_RATIO,
    SQRT2,
    Cell,
    as_cost,
    distance_field,
    line_offset,
    neighbours,
    padded_index,
)

log = logging.getLogger(__name__)


class DStarLite:
    """Incremental shortest paths to a fixed goal cell as the start moves and costs change.

    ``cell_cost``: float (H, W), inf = blocked; ``goal``: (iy, ix). ``min_cell_cost``
    scales the heuristic (default: the minimum finite cost); ``seed=False`` uses the
    paper's Initialize() instead of the Dijkstra seeding. ``max_expansions`` bounds the
    incremental repair in plan(): past it the planner reseeds from a fresh Dijkstra
    field (default max(500, H * W / 32), about the reseed's own time; math.inf = never).
    ``straight_ties``: of successors within 1e-9 of the cheapest, plan() takes the one
    nearest the line from start to goal (planner.line_offset), not the first.
    """

    def __init__(self, cell_cost, goal: Cell, *, min_cell_cost: float | None = None,
                 seed: bool = True, max_expansions: int | None = None,
                 straight_ties: bool = False):
        cost, self.straight_ties = as_cost(cell_cost), bool(straight_ties)
        h, w = cost.shape
        self.shape = (h, w)
        self.cell_cost = cost
        self._Wp = wp = w + 2
        pad = np.full((h + 2, wp), INF)
        pad[1:-1, 1:-1] = cost
        self._cflat = pad.ravel()  # numpy mirror of _c, for the seeding
        self._c = self._cflat.tolist()
        # (offset, length, orthogonal offset a, orthogonal offset b); a = b = 0 when straight
        self._nb = neighbours(wp)
        finite = cost[np.isfinite(cost)]
        fmin = float(finite.min()) if finite.size else 1.0
        if min_cell_cost is None:
            self._hmin = fmin
        else:
            self._hmin = float(min_cell_cost)
            if not (self._hmin > 0 and self._hmin <= fmin):
                raise ValueError(f"min_cell_cost must lie in (0, {fmin}] (the smallest cell "
                                 f"cost), got {min_cell_cost!r}")
        self._hw = self._hmin * H_SHRINK  # the heuristic's weight per cell length
        self.s_goal = self._index(goal)
        self.s_start = self.s_last = self.s_goal
        if max_expansions is None:
            # an expansion costs ~10 us, reseeding ~0.2 us per cell
            max_expansions = max(500, h * w // 32)
        self.max_expansions = max_expansions
        self.expanded = 0  # vertices popped from U by the last compute_shortest_path
        self.reseeds = 0  # plans that gave up on the incremental repair and reseeded
        self.fallbacks = 0  # plans that found the state inconsistent (a bug) and reseeded
        if seed:
            self._seed()
        else:
            self._initialize()

    # --- indices -----------------------------------------------------------------

    def _index(self, cell: Cell) -> int:
        return padded_index(cell, self.shape)

    def _cell(self, s: int) -> Cell:
        iy, ix = divmod(s, self._Wp)
        return (iy - 1, ix - 1)

    def h(self, a: int, b: int) -> float:
        """Octile distance between vertices a and b x the minimum cell cost x (1 - 1e-7)."""
        ay, ax = divmod(a, self._Wp)
        by, bx = divmod(b, self._Wp)
        dx = abs(ax - bx)
        dy = abs(ay - by)
        if dx > dy:
            return self._hw * (dx + R2 * dy)
        return self._hw * (dy + R2 * dx)

    # --- initialization --------------------------------------------------------------

    def _initialize(self) -> None:
        """The paper's Initialize()."""
        n = len(self._c)
        self.U: list = []
        self._in_u: dict[int, tuple] = {}
        self.km = 0.0
        self.g = [INF] * n
        self.rhs = [INF] * n
        self.rhs[self.s_goal] = 0.0
        self._push(self.s_goal, self.h(self.s_start, self.s_goal), 0.0)

    def distance_field(self) -> np.ndarray:
        """Exact cost-to-goal of every padded vertex (flat), by scipy's Dijkstra."""
        return distance_field(self._cflat, self._nb, self.s_goal)

    def _seed(self) -> None:
        """g = rhs = exact distances to the goal; U empty (every vertex consistent)."""
        self.U = []
        self._in_u = {}
        self.km = 0.0
        self.g = self.distance_field().tolist()
        self.rhs = list(self.g)
        self.rhs[self.s_goal] = 0.0

    # --- the paper's procedures ----------------------------------------------------

    def calculate_key(self, s: int) -> tuple[float, float]:
        k2 = min(self.g[s], self.rhs[s])
        return (k2 + self.h(self.s_start, s) + self.km, k2)

    def _push(self, s: int, k1: float, k2: float) -> None:
        e = (k1, k2, s)
        self._in_u[s] = e
        heapq.heappush(self.U, e)

    def update_vertex(self, u: int) -> None:
        """Put u in U with its current key when inconsistent, else take it out."""
        if self.g[u] != self.rhs[u]:
            k1, k2 = self.calculate_key(u)
            self._push(u, k1, k2)
        else:
            self._in_u.pop(u, None)

    def _min_succ(self, s: int) -> float:
        """min over Succ(s) of c(s, s') + g(s')."""
        c = self._c
        cs = c[s]
        if cs == INF:
            return INF
        g = self.g
        best = INF
        for o, d, a, b in self._nb:
            n = s + o
            cn = c[n]
            if cn == INF or (a and (c[s + a] == INF or c[s + b] == INF)):
                continue
            v = d * (cs + cn) / 2 + g[n]
            if v < best:
                best = v
        return best

    def compute_shortest_path(self, max_expansions: float = INF) -> bool:
        """The paper's ComputeShortestPath(); False if it stopped after ``max_expansions``."""
        U, in_u, g, rhs, c, nb = self.U, self._in_u, self.g, self.rhs, self._c, self._nb
        goal, start, km, hmin, wp = self.s_goal, self.s_start, self.km, self._hw, self._Wp
        sy, sx = divmod(start, wp)
        pop, push = heapq.heappop, heapq.heappush
        expanded = 0
        while U:
            top = U[0]
            k1, k2, u = top
            if in_u.get(u) is not top:  # stale entry (lazy deletion)
                pop(U)
                continue
            gs, rs = g[start], rhs[start]
            ks2 = gs if gs < rs else rs
            ks1 = ks2 + km  # h(s_start, s_start) = 0
            if not (k1 < ks1 or (k1 == ks1 and k2 < ks2) or rs > gs):
                break
            if expanded >= max_expansions:
                self.expanded = expanded
                return False
            pop(U)
            expanded += 1
            gu, ru = g[u], rhs[u]
            uy, ux = divmod(u, wp)
            dx, dy = abs(ux - sx), abs(uy - sy)
            hu = hmin * (dx + R2 * dy) if dx > dy else hmin * (dy + R2 * dx)
            kn2 = gu if gu < ru else ru
            kn1 = kn2 + hu + km
            if k1 < kn1 or (k1 == kn1 and k2 < kn2):
                e = (kn1, kn2, u)
                in_u[u] = e
                push(U, e)
            elif gu > ru:
                g[u] = ru
                del in_u[u]
                cu = c[u]
                for o, d, a, b in nb:
                    s = u + o
                    cs = c[s]
                    if cs == INF or s == goal or (a and (c[u + a] == INF or c[u + b] == INF)):
                        continue
                    v = d * (cs + cu) / 2 + ru
                    if v < rhs[s]:
                        rhs[s] = v
                        gs_ = g[s]
                        if gs_ != v:
                            sy_, sx_ = divmod(s, wp)
                            dx, dy = abs(sx_ - sx), abs(sy_ - sy)
                            hs = hmin * (dx + R2 * dy) if dx > dy else hmin * (dy + R2 * dx)
                            k2s = gs_ if gs_ < v else v
                            e = (k2s + hs + km, k2s, s)
                            in_u[s] = e
                            push(U, e)
                        else:
                            in_u.pop(s, None)
            elif gu < ru:
                g_old = gu
                g[u] = INF
                cu = c[u]
                if cu != INF:
                    for o, d, a, b in nb:
                        s = u + o
                        cs = c[s]
                        if cs == INF or s == goal or (a and (c[u + a] == INF or c[u + b] == INF)):
                            continue
                        if rhs[s] == d * (cs + cu) / 2 + g_old:
                            rhs[s] = self._min_succ(s)
                            self.update_vertex(s)
                # rhs(u) does not depend on g(u): UpdateVertex(u) with g(u) = inf
                if ru != INF:
                    e = (ru + hu + km, ru, u)
                    in_u[u] = e
                    push(U, e)
                else:
                    del in_u[u]
            else:  # consistent (cannot happen while U is maintained)
                del in_u[u]
        self.expanded = expanded
        if len(U) > 2 * len(in_u) + 1024:  # compact the heap
            self.U = list(in_u.values())
            heapq.heapify(self.U)
        return True

    # --- public API ------------------------------------------------------------------

    def plan(self, start: Cell) -> list[Cell] | None:
        """Shortest path ``[start, ..., goal]`` of (iy, ix) cells, or None if there is none.

        Moving the start adds h(s_last, s_start) to km, as the paper requires.
        """
        s = self._index(start)
        if s != self.s_last:
            self.km += self.h(self.s_last, s)
            self.s_last = s
        self.s_start = s
        c, goal = self._c, self.s_goal
        if c[s] == INF or c[goal] == INF:
            return None
        if not self.compute_shortest_path(self.max_expansions):
            # a large repair: a fresh Dijkstra field is cheaper than finishing it
            self.reseeds += 1
            self._seed()
        if s != goal and self.rhs[s] == INF:
            return None
        path = self._extract(s)
        if path is None:
            # cannot happen while the invariants hold (the tests check that it does not);
            # recover rather than fail a long simulation
            log.warning("D* Lite state inconsistent at start %s; reseeding", self._cell(s))
            self.fallbacks += 1
            self._seed()
            path = self._extract(s)
            if path is None:
                raise RuntimeError("D* Lite path extraction failed after reseeding")
        return [self._cell(p) for p in path]

    def _extract(self, s: int) -> list[int] | None:
        """Greedy path from s by c(s, s') + g(s'); None if it does not cost rhs(s)."""
        c, g, goal, nb, wp = self._c, self.g, self.s_goal, self._nb, self._Wp
        path = [s]
        limit = len(c)
        total = 0.0
        cur = s
        while cur != goal:
            ccur = c[cur]
            best, step, nxt, off = INF, INF, -1, 0
            for o, d, a, b in nb:
                n = cur + o
                cn = c[n]
                if cn == INF or (a and (c[cur + a] == INF or c[cur + b] == INF)):
                    continue
                e = d * (ccur + cn) / 2
                v = e + g[n]
                tol = 1e-9 * max(1.0, best) if self.straight_ties else 0.0
                on = line_offset(n, s, goal, wp) if self.straight_ties else 0
                if v < INF and (nxt < 0 or v < best - tol or (
                        self.straight_ties and v <= best + tol and on < off)):
                    best, step, nxt, off = min(v, best), e, n, on
            if nxt < 0 or len(path) > limit:
                return None
            total += step
            path.append(nxt)
            cur = nxt
        want = 0.0 if s == goal else self.rhs[s]
        if abs(total - want) > 1e-9 * max(1.0, want):
            return None
        return path

    @property
    def reachable(self) -> bool:
        """Whether the goal is reachable from s_start (valid after plan())."""
        s = self.s_start
        if self._c[s] == INF or self._c[self.s_goal] == INF:
            return False
        return s == self.s_goal or self.rhs[s] < INF

    def cost_to_goal(self) -> float:
        """Cost of the shortest path from s_start (valid after plan()); inf if none."""
        if not self.reachable:
            return INF
        return 0.0 if self.s_start == self.s_goal else self.rhs[self.s_start]

    def update_cells(self, cells, new_cell_cost) -> int:
        """Apply cell-cost changes; the next plan() repairs the path incrementally.

        ``cells``: flat indices ``iy * W + ix`` (1-D, e.g. Costmap.update()'s result) or
        an (n, 2) array of (iy, ix); None compares ``new_cell_cost`` with the current
        costs. Only the listed cells' new values are read. Many changes, or a cost below
        the heuristic's scale, reseed instead (see the module docstring). Returns how
        many cells changed.
        """
        new = np.asarray(new_cell_cost, dtype=np.float64)
        h, w = self.shape
        if new.shape != self.shape:
            raise ValueError(f"new_cell_cost has shape {new.shape}, expected {self.shape}")
        if cells is None:
            ys, xs = np.nonzero(new != self.cell_cost)
        else:
            arr = np.asarray(cells, dtype=np.int64)
            if arr.ndim == 2 and arr.shape[1] == 2:
                ys, xs = arr[:, 0], arr[:, 1]
            elif arr.ndim <= 1:
                ys, xs = np.divmod(arr.ravel(), w)
            else:
                raise ValueError("cells must be flat indices or an (n, 2) array of (iy, ix)")
            if arr.size and ((ys < 0) | (ys >= h) | (xs < 0) | (xs >= w)).any():
                raise ValueError("cells lie outside the grid")
        vals = new[ys, xs]
        keep = vals != self.cell_cost[ys, xs]
        ys, xs, vals = ys[keep], xs[keep], vals[keep]
        if ys.size == 0:
            return 0
        if np.isnan(vals).any() or (vals <= 0).any():
            raise ValueError("cell costs must be > 0 (inf = blocked)")
        self.cell_cost[ys, xs] = vals
        idx = ((ys + 1) * self._Wp + xs + 1).tolist()
        c = self._c
        for s, v in zip(idx, vals.tolist(), strict=True):
            c[s] = v
        self._cflat[idx] = vals
        finite = vals[np.isfinite(vals)]
        if finite.size and float(finite.min()) < self._hmin:
            # the heuristic would overestimate: start afresh with a smaller scale
            self._hmin = float(finite.min())
            self._hw = self._hmin * H_SHRINK
            self._seed()
            return len(idx)
        if len(idx) * RESEED_CHANGE_RATIO > self.max_expansions:
            # so many changes (an inflated obstacle changes hundreds of cells) that the
            # repair would run past the budget anyway: reseed now
            self.reseeds += 1
            self._seed()
            return len(idx)
        affected = set()
        offs = (0,) + tuple(o for o, _, _, _ in self._nb)
        for s in idx:
            for o in offs:
                affected.add(s + o)
        goal, rhs = self.s_goal, self.rhs
        for s in affected:
            if s != goal:
                rhs[s] = self._min_succ(s)
            self.update_vertex(s)
        return len(idx)

    def path_cost(self, path) -> float:
        """Sum of the edge costs along a path of (iy, ix) cells; inf if a step is not an edge."""
        if not path:
            return INF
        c, wp = self._c, self._Wp
        prev = self._index(path[0])
        if c[prev] == INF:
            return INF
        total = 0.0
        for cell in path[1:]:
            s = self._index(cell)
            (py, px), (sy, sx) = divmod(prev, wp), divmod(s, wp)
            dy, dx = sy - py, sx - px
            if abs(dy) > 1 or abs(dx) > 1 or not (dx or dy) or c[s] == INF:
                return INF
            d = 1.0
            if dx and dy:
                if c[prev + dx] == INF or c[prev + dy * wp] == INF:
                    return INF
                d = SQRT2
            total += d * (c[prev] + c[s]) / 2
            prev = s
        return total


def plan_path(cell_cost, start: Cell, goal: Cell) -> list[Cell] | None:
    """One-shot shortest path from start to goal (both (iy, ix)), or None."""
    return DStarLite(cell_cost, goal).plan(start)
