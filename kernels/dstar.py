"""D* Lite compiled, on the graph of taiphero.robot.planner, for many planners whose state
lies side by side in arrays; `plan` runs the searches of many planners in one
parallel launch (each search itself is serial).

The algorithm, the graph, the heuristic and every float expression are those of
taiphero.robot.dstar_lite.DStarLite with ``seed=False`` (the paper's Initialize(), an
unbounded ComputeShortestPath), so a planner here expands the same vertices in the
same order and ends with bit-identical g and rhs (tested). Compiled, an expansion
costs well under a microsecond instead of ~10 us in Python, so neither the Dijkstra
seeding nor the repair budget of the Python planner is needed: the first search is
focused by the heuristic and a large repair is still cheap.

State of planner p (row p of each array; padded flat grid of ``n = (H + 2)(W + 2)``
vertices, border cells blocked; rows may be longer than n):
- ``cost`` f64: cell cost per cell length, inf = blocked;
- ``g``, ``rhs`` f64;
- the priority queue U, an indexed binary heap: ``key`` f64, two entries per heap
  place (k1 at 2 i, k2 at 2 i + 1; k2 = min(g, rhs) is current for a vertex in U,
  since every change of g or rhs of such a vertex is followed by its UpdateVertex,
  which stores it: heap comparisons then read only the heap's own arrays, not g and
  rhs at scattered vertices), ``node`` i32, ``pos`` i32 (each vertex's place in the
  heap, -1 when not in U). Ties break on the vertex index, as the Python planner's
  (k1, k2, s) tuples do;
- ``meta`` i32 (P, 5): s_start, s_last, s_goal, heap size, padded width;
- ``metaf`` f64 (P, 2): km, heuristic weight per cell length.
"""

import math

import taichi as ti

from taiphero.kernels import dstar_heap as heap
from taiphero.kernels.launch import kernel, one_thread

START, LAST, GOAL, SIZE, WIDTH = range(5)
assert SIZE == heap.SIZE
KM, HW = range(2)
# the pocket test (plan): a flood fill of at most POCKET cells within RADIUS of the start
POCKET = 4096
RADIUS = 64
SQRT2 = math.sqrt(2.0)
R2 = SQRT2 - 1.0
INF = math.inf
# Neighbour loops run k = 0..8 over (dy, dx) = (k // 3 - 1, k % 3 - 1), row by row, the
# Python planner's order; loops, not unrolled, keep the kernels quick to compile.

T = ti.template()  # a ti.func's array argument (a kernel's ndarray)
f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)


@ti.func
def _octile(dy: ti.i32, dx: ti.i32, hw: ti.f64) -> ti.f64:
    """The heuristic of two cells dy rows and dx columns apart."""
    dx, dy = ti.abs(dx), ti.abs(dy)
    return hw * (ti.max(dx, dy) + ti.f64(R2) * ti.min(dx, dy))


@ti.func
def _h(a: ti.i32, b: ti.i32, wp: ti.i32, hw: ti.f64) -> ti.f64:
    # vertices are never negative: C's division, not Python's floor division
    return _octile(ti.raw_div(a, wp) - ti.raw_div(b, wp), ti.raw_mod(a, wp) - ti.raw_mod(b, wp),
                   hw)


@ti.func
def _length(dy: ti.i32, dx: ti.i32) -> ti.f64:
    return ti.f64(SQRT2) if dx != 0 and dy != 0 else ti.f64(1.0)


@ti.func
def _edge_ok(cost: T, p: ti.i32, s: ti.i32, t: ti.i32, dy: ti.i32, dx: ti.i32,
             wp: ti.i32) -> ti.i32:
    """The edge s -> t = s + (dy, dx) exists: t unblocked and, for a diagonal, both
    cells it passes between (no corner cutting). s itself is not checked; (0, 0), the
    centre of a neighbour loop, is no edge."""
    ok = cost[p, t] < INF and (dx != 0 or dy != 0)
    if dx != 0 and dy != 0:
        ok = ok and cost[p, s + dx] < INF and cost[p, s + dy * wp] < INF
    return ok


@ti.func
def _min_succ(cost: T, g: T, p: ti.i32, s: ti.i32, wp: ti.i32) -> ti.f64:
    """min over Succ(s) of c(s, s') + g(s')."""
    best = ti.f64(INF)
    cs = cost[p, s]
    if cs < INF:
        for k in range(9):
            dy, dx = k // 3 - 1, k % 3 - 1
            t = s + dy * wp + dx
            if _edge_ok(cost, p, s, t, dy, dx, wp):
                d = _length(dy, dx)
                v = d * (cs + cost[p, t]) / 2 + g[p, t]
                if v < best:
                    best = v
    return best


@ti.func
def _update_vertex(g: T, rhs: T, key: T, node: T, pos: T, meta: T, metaf: T, p: ti.i32, u: ti.i32):
    if g[p, u] != rhs[p, u]:
        k1 = ti.min(g[p, u], rhs[p, u]) + _h(meta[p, START], u, meta[p, WIDTH], metaf[p, HW]) \
            + metaf[p, KM]
        heap.upsert(g, rhs, key, node, pos, meta, p, u, k1)
    else:
        heap.remove(g, rhs, key, node, pos, meta, p, u)


@ti.func
def _compute_shortest_path(cost: T, g: T, rhs: T, key: T, node: T, pos: T, meta: T, metaf: T,
                           p: ti.i32) -> ti.i32:
    """The paper's ComputeShortestPath(); returns the number of expansions."""
    start, goal, wp = meta[p, START], meta[p, GOAL], meta[p, WIDTH]
    km, hw = metaf[p, KM], metaf[p, HW]
    sy, sx = ti.raw_div(start, wp), ti.raw_mod(start, wp)  # h from the start's cell
    expanded = 0
    while meta[p, SIZE] > 0:
        u = node[p, 0]
        k1 = key[p, 0]  # heap place 0: k1 at 0, k2 at 1
        gu, ru = g[p, u], rhs[p, u]
        k2 = ti.min(gu, ru)
        gs, rs = g[p, start], rhs[p, start]
        ks2 = ti.min(gs, rs)
        ks1 = ks2 + km
        if not (k1 < ks1 or (k1 == ks1 and k2 < ks2) or rs > gs):
            break
        expanded += 1
        uy, ux = ti.raw_div(u, wp), ti.raw_mod(u, wp)
        kn2 = k2
        kn1 = kn2 + _octile(sy - uy, sx - ux, hw) + km
        if k1 < kn1 or (k1 == kn1 and k2 < kn2):
            key[p, 0] = kn1
            heap.sift(g, rhs, key, node, pos, meta, p, 0)
        elif gu > ru:
            heap.remove(g, rhs, key, node, pos, meta, p, u)
            g[p, u] = ru
            cu = cost[p, u]
            for k in range(9):
                dy, dx = k // 3 - 1, k % 3 - 1
                s = u + dy * wp + dx
                # edges are symmetric: s -> u exists iff u -> s does (u is unblocked)
                if s != goal and _edge_ok(cost, p, u, s, dy, dx, wp):
                    d = _length(dy, dx)
                    v = d * (cost[p, s] + cu) / 2 + ru
                    if v < rhs[p, s]:
                        rhs[p, s] = v
                        if g[p, s] != v:
                            k1s = ti.min(g[p, s], v) + _octile(sy - uy - dy, sx - ux - dx,
                                                               hw) + km
                            heap.upsert(g, rhs, key, node, pos, meta, p, s, k1s)
                        else:
                            heap.remove(g, rhs, key, node, pos, meta, p, s)
        elif gu < ru:
            heap.remove(g, rhs, key, node, pos, meta, p, u)
            g_old = gu
            g[p, u] = INF
            cu = cost[p, u]
            if cu < INF:
                for k in range(9):
                    dy, dx = k // 3 - 1, k % 3 - 1
                    s = u + dy * wp + dx
                    if s != goal and _edge_ok(cost, p, u, s, dy, dx, wp):
                        d = _length(dy, dx)
                        if rhs[p, s] == d * (cost[p, s] + cu) / 2 + g_old:
                            rhs[p, s] = _min_succ(cost, g, p, s, wp)
                            _update_vertex(g, rhs, key, node, pos, meta, metaf, p, s)
            if ru < INF:  # rhs(u) does not depend on g(u): UpdateVertex(u)
                heap.upsert(g, rhs, key, node, pos, meta, p, u,
                        ru + _octile(sy - uy, sx - ux, hw) + km)
        else:
            heap.remove(g, rhs, key, node, pos, meta, p, u)
    return expanded


@ti.func
def _initialize(cost: T, g: T, rhs: T, key: T, node: T, pos: T, meta: T, metaf: T,
                p: ti.i32, cell_cost: T, goal: ti.i32, hw: ti.f64, costmap: ti.template(),
                steps: T):
    h, w = cell_cost.shape[0], cell_cost.shape[1]
    wp = w + 2
    ti.loop_config(serialize=ti.static(one_thread()))
    for yp in range(h + 2):  # by rows: a parallel loop's body costs a call per index
        y = yp - 1
        for xp in range(wp):
            i, x = yp * wp + xp, xp - 1
            c = ti.f64(INF)
            if 0 <= y < h and 0 <= x < w:
                if ti.static(costmap):  # a cost's step cost, from the table
                    c = steps[ti.cast(cell_cost[y, x], ti.i32)]
                else:
                    c = cell_cost[y, x]
            cost[p, i] = c
            g[p, i] = INF
            rhs[p, i] = INF
            pos[p, i] = -1
    ti.loop_config(serialize=True)
    for _ in range(1):
        meta[p, START] = goal
        meta[p, LAST] = goal
        meta[p, GOAL] = goal
        meta[p, SIZE] = 0
        meta[p, WIDTH] = wp
        metaf[p, KM] = ti.f64(0.0)
        metaf[p, HW] = hw
        rhs[p, goal] = ti.f64(0.0)
        heap.upsert(g, rhs, key, node, pos, meta, p, goal, ti.f64(0.0))


@kernel
def initialize(cost: f64_2, g: f64_2, rhs: f64_2, key: f64_2, node: i32_2, pos: i32_2,
               meta: i32_2, metaf: f64_2, p: ti.i32, cell_cost: f64_2, goal: ti.i32,
               hw: ti.f64):
    """Planner p on a new graph (cell_cost (H, W), padded here) and goal (a padded
    vertex): the paper's Initialize() with s_start = s_last = s_goal."""
    _initialize(cost, g, rhs, key, node, pos, meta, metaf, p, cell_cost, goal, hw, False,
                cell_cost)


@kernel
def initialize_costmap(cost: f64_2, g: f64_2, rhs: f64_2, key: f64_2, node: i32_2,
                       pos: i32_2, meta: i32_2, metaf: f64_2, p: ti.i32,
                       costmap: ti.types.ndarray(dtype=ti.u8, ndim=2), goal: ti.i32,
                       hw: ti.f64, steps: f64_1):
    """initialize on a costmap's costs (uint8 (H, W)), turned into cell costs here:
    steps[c] is cost c's (taiphero.robot.costmap.step_cost of 0..255)."""
    _initialize(cost, g, rhs, key, node, pos, meta, metaf, p, costmap, goal, hw, True,
                steps)


@ti.func
def _apply_changes(cost: T, g: T, rhs: T, key: T, node: T, pos: T, meta: T, metaf: T,
                   p: ti.i32, cells: T, values: T, lo: ti.i32, hi: ti.i32, near: T,
                   nlo: ti.i32, nhi: ti.i32):
    """New costs of the padded vertices cells[lo:hi], then rhs and U of every vertex
    whose incident edges may have changed: near[nlo:nhi], the cells and their 8
    neighbours, each once (adjacent changed cells share most neighbours; g does not
    change here, so one recomputation gives what repeated ones would, and U ends
    with the same entries, hence pops them in the same order)."""
    for k in range(lo, hi):
        cost[p, cells[k]] = values[k]
    wp, goal = meta[p, WIDTH], meta[p, GOAL]
    for k in range(nlo, nhi):
        s = near[k]
        if s != goal:
            rhs[p, s] = _min_succ(cost, g, p, s, wp)
        _update_vertex(g, rhs, key, node, pos, meta, metaf, p, s)


@kernel
def update_cells(cost: f64_2, g: f64_2, rhs: f64_2, key: f64_2, node: i32_2, pos: i32_2,
                 meta: i32_2, metaf: f64_2, p: ti.i32, cells: i32_1, values: f64_1,
                 near: i32_1):
    """Cost changes of padded vertices of planner p (see _apply_changes)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        _apply_changes(cost, g, rhs, key, node, pos, meta, metaf, p, cells, values, 0,
                       cells.shape[0], near, 0, near.shape[0])


@ti.func
def _cut_off(cost: T, p: ti.i32, start: ti.i32, goal: ti.i32, wp: ti.i32, q: ti.i32,
             seen: T, queue: T, stamp: ti.i32) -> ti.i32:
    """Whether the start lies in a pocket of the graph that does not hold the goal: a
    flood fill from the start that ends within POCKET cells, all within RADIUS cells
    of it (`seen` row q is a window of (2 RADIUS + 1)^2 cells around the start that
    holds `stamp` where the fill reached; `queue` row q has POCKET entries)."""
    side = 2 * RADIUS + 1
    sy, sx = start // wp, start % wp
    seen[q, RADIUS * side + RADIUS] = stamp
    queue[q, 0] = start
    head, tail = 0, 1
    escaped = start == goal
    while head < tail and not escaped:
        u = queue[q, head]
        head += 1
        for k in range(9):
            dy, dx = k // 3 - 1, k % 3 - 1
            t = u + dy * wp + dx
            if _edge_ok(cost, p, u, t, dy, dx, wp):
                wy, wx = t // wp - sy + RADIUS, t % wp - sx + RADIUS
                if t == goal or wy < 0 or wy >= side or wx < 0 or wx >= side:
                    escaped = True  # the goal, or out of the window: not a small pocket
                elif seen[q, wy * side + wx] != stamp:
                    seen[q, wy * side + wx] = stamp
                    if tail >= POCKET:
                        escaped = True
                    else:
                        queue[q, tail] = t
                        tail += 1
    return not escaped


@kernel
def plan(cost: f64_2, g: f64_2, rhs: f64_2, key: f64_2, node: i32_2, pos: i32_2,
         meta: i32_2, metaf: f64_2, request: i32_2, offsets: i32_1, cells: i32_1,
         values: f64_1, near_offsets: i32_1, near: i32_1, path: i32_2, info: f64_2,
         seen: i32_2, queue: i32_2, stamp: ti.i32, pockets: ti.i32, straight: ti.i32):
    """One search for each request q, all in parallel: planner p = request[q, 0] takes
    its cost changes cells/values[offsets[q]:offsets[q + 1]] (and the vertices they
    affect, near[near_offsets[q]:near_offsets[q + 1]]), moves its start to
    request[q, 1] (km += h(s_last, s_start)), runs ComputeShortestPath and extracts
    the path greedily into path row q. info row q: [path length (0: no path, -1:
    extraction failed, -2: longer than a path row), rhs(s_start) (inf without a
    path), expansions]. A planner appears at most once per launch.

    With `pockets`, a start cut off from the goal in a small pocket (a robot boxed in
    by others, see _cut_off) has no path, and ComputeShortestPath is skipped: with an
    unreachable start it would process every vertex the changes affect, often most
    of the grid, to prove it. The changes stay in U for the next search. `straight`:
    the extraction's ties as _extract's."""
    ti.loop_config(serialize=ti.static(one_thread()))
    for q in range(request.shape[0]):
        p, start = request[q, 0], request[q, 1]
        _apply_changes(cost, g, rhs, key, node, pos, meta, metaf, p, cells, values,
                       offsets[q], offsets[q + 1], near, near_offsets[q],
                       near_offsets[q + 1])
        wp, goal = meta[p, WIDTH], meta[p, GOAL]
        if start != meta[p, LAST]:
            metaf[p, KM] += _h(meta[p, LAST], start, wp, metaf[p, HW])
            meta[p, LAST] = start
        meta[p, START] = start
        length = 0
        expanded = 0
        to_go = ti.f64(INF)
        if cost[p, start] < INF and cost[p, goal] < INF:
            if pockets == 0 or not _cut_off(cost, p, start, goal, wp, q, seen, queue, stamp):
                expanded = _compute_shortest_path(cost, g, rhs, key, node, pos, meta, metaf, p)
                to_go = rhs[p, start]
                if start == goal or rhs[p, start] < INF:
                    length = _extract(cost, g, rhs, p, start, goal, wp, path, q, straight)
        info[q, 0] = length
        info[q, 1] = to_go
        info[q, 2] = expanded


@ti.func
def _line_offset(t: ti.i32, sy: ti.i32, sx: ti.i32, ly: ti.i32, lx: ti.i32, wp: ti.i32) -> ti.i32:
    """Vertex t's offset from the line through (sy, sx) along (ly, lx), in units of its
    length (taiphero.robot.planner.line_offset)."""
    return ti.abs((ti.raw_div(t, wp) - sy) * lx - (ti.raw_mod(t, wp) - sx) * ly)


@ti.func
def _extract(cost: T, g: T, rhs: T, p: ti.i32, s: ti.i32, goal: ti.i32, wp: ti.i32,
             path: T, q: ti.i32, straight: ti.i32) -> ti.i32:
    """Greedy descent by c(s, s') + g(s') from s into path row q; its length, or -1 if
    it does not cost rhs(s), -2 if it does not fit the row. Of equal successors the
    first in the neighbour order; with `straight`, of those within 1e-9 of the least,
    the one nearest the line from s to the goal (taiphero.robot.planner.line_offset)."""
    limit = path.shape[1]
    path[q, 0] = s
    length = 1
    total = ti.f64(0.0)
    cur = s
    sy, sx = ti.raw_div(s, wp), ti.raw_mod(s, wp)
    ly, lx = ti.raw_div(goal, wp) - sy, ti.raw_mod(goal, wp) - sx
    while cur != goal and length > 0:
        ccur = cost[p, cur]
        best, step, nxt, off = ti.f64(INF), ti.f64(INF), -1, 0
        for k in range(9):
            dy, dx = k // 3 - 1, k % 3 - 1
            t = cur + dy * wp + dx
            if _edge_ok(cost, p, cur, t, dy, dx, wp):
                d = _length(dy, dx)
                e = d * (ccur + cost[p, t]) / 2
                v = e + g[p, t]
                if v < INF:
                    tol = ti.f64(0.0)
                    if straight != 0:
                        tol = ti.f64(1e-9) * ti.max(ti.f64(1.0), best)
                    take = nxt < 0 or v < best - tol
                    ot = 0
                    if straight != 0:
                        ot = _line_offset(t, sy, sx, ly, lx, wp)
                        take = take or (v <= best + tol and ot < off)
                    if take:
                        best, step, nxt, off = ti.min(v, best), e, t, ot
        if nxt < 0:
            length = -1
        elif length >= limit:
            length = -2
        else:
            total += step
            path[q, length] = nxt
            length += 1
            cur = nxt
    if length > 0:
        want = ti.f64(0.0)
        if s != goal:
            want = rhs[p, s]
        if ti.abs(total - want) > ti.f64(1e-9) * ti.max(ti.f64(1.0), want):
            length = -1
    return length
