"""D* Lite against a from-scratch Dijkstra, after every change of a random sequence."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from taiphero.core.config import load_scenario
from taiphero.core.errors import InputError
from taiphero.robot.costmap import Costmap
from taiphero.robot.dstar_lite import DStarLite, plan_path
from taiphero.robot.nav_params import NavParams
from taiphero.robot.planner_pool import PlannerPool
from taiphero.world.arena import scenario_map

# --- an independent reference (shares no code with taiphero.robot.planner) -----------------


def edge_cost(cost, a, b):
    """Cost of the move a -> b between 8-neighbours, inf when not allowed."""
    (ay, ax), (by, bx) = a, b
    h, w = cost.shape
    if not (0 <= by < h and 0 <= bx < w):
        return math.inf
    if not (math.isfinite(cost[ay, ax]) and math.isfinite(cost[by, bx])):
        return math.inf
    dy, dx = by - ay, bx - ax
    if dy and dx:
        # no corner cutting: both cells beside the diagonal must be free
        if not (math.isfinite(cost[ay, bx]) and math.isfinite(cost[by, ax])):
            return math.inf
        return math.sqrt(2.0) * (cost[ay, ax] + cost[by, bx]) / 2
    return 1.0 * (cost[ay, ax] + cost[by, bx]) / 2


def dijkstra_cost(cell_cost, start, goal) -> float:
    """Cheapest cost from start to goal, inf if none (heapq Dijkstra from the start)."""
    cost = np.asarray(cell_cost, dtype=float)
    start, goal = tuple(start), tuple(goal)
    if not (math.isfinite(cost[start]) and math.isfinite(cost[goal])):
        return math.inf
    dist = {start: 0.0}
    heap = [(0.0, start)]
    done = set()
    while heap:
        du, u = heapq.heappop(heap)
        if u in done:
            continue
        if u == goal:
            return du
        done.add(u)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if not (dy or dx):
                    continue
                v = (u[0] + dy, u[1] + dx)
                c = edge_cost(cost, u, v)
                if c == math.inf:
                    continue
                if du + c < dist.get(v, math.inf):
                    dist[v] = du + c
                    heapq.heappush(heap, (du + c, v))
    return math.inf


def check_path(cost, path, start, goal) -> float:
    """Assert the path is a valid 8-connected walk start -> goal; return its cost."""
    assert path[0] == tuple(start) and path[-1] == tuple(goal)
    total = 0.0
    for a, b in zip(path, path[1:], strict=False):
        assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1, (a, b)
        c = edge_cost(cost, a, b)
        assert c < math.inf, f"blocked cell or corner cut between {a} and {b}"
        total += c
    assert all(math.isfinite(cost[p]) for p in path)
    return total


def assert_matches_reference(planner, cost, start, goal):
    ref = dijkstra_cost(cost, start, goal)
    path = planner.plan(start)
    if isinstance(path, np.ndarray):  # the compiled planner's (L, 2) cells
        path = [(int(y), int(x)) for y, x in path]
    assert getattr(planner, "fallbacks", 0) == 0, "plan() had to recover from an inconsistent state"
    if ref == math.inf:
        assert path is None
        assert not planner.reachable
        assert planner.cost_to_goal() == math.inf
        return None
    assert path is not None, "D* Lite found no path where Dijkstra did"
    got = check_path(cost, path, start, goal)
    assert got == pytest.approx(ref, rel=1e-9, abs=1e-12)
    if isinstance(planner, DStarLite):
        assert planner.path_cost(path) == pytest.approx(got, rel=1e-12, abs=1e-12)
    assert planner.cost_to_goal() == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert planner.reachable
    return path


# --- small deterministic cases ----------------------------------------------------------


def test_open_grid_octile():
    cost = np.ones((10, 10))
    path = plan_path(cost, (0, 0), (9, 9))
    assert path == [(i, i) for i in range(10)]
    d = DStarLite(cost, (9, 9))
    assert d.path_cost(d.plan((0, 0))) == pytest.approx(9 * math.sqrt(2))
    assert d.plan((9, 9)) == [(9, 9)]
    assert d.cost_to_goal() == 0.0
    assert d.path_cost(d.plan((0, 9))) == pytest.approx(9.0)


def test_edge_cost_is_mean_of_the_two_cells():
    cost = np.array([[1.0, 3.0, 1.0]])
    d = DStarLite(cost, (0, 2))
    path = d.plan((0, 0))
    assert path == [(0, 0), (0, 1), (0, 2)]
    assert d.cost_to_goal() == pytest.approx((1 + 3) / 2 + (3 + 1) / 2)


def test_no_corner_cutting():
    inf = math.inf
    cost = np.ones((3, 3))
    cost[0, 1] = inf
    cost[1, 0] = inf
    # (0, 0)'s only way out would be the diagonal to (1, 1), between two blocked cells
    assert plan_path(cost, (0, 0), (2, 2)) is None
    cost[1, 0] = 1.0
    path = plan_path(cost, (0, 0), (2, 2))
    assert path is not None and path[1] == (1, 0)


def test_blocked_start_or_goal_and_recovery():
    cost = np.ones((5, 5))
    cost[:, 2] = math.inf  # a wall splits the grid
    d = DStarLite(cost, (2, 4))
    assert d.plan((2, 0)) is None
    assert not d.reachable
    opened = cost.copy()
    opened[4, 2] = 1.0
    assert d.update_cells([(4, 2)], opened) == 1
    assert check_path(opened, d.plan((2, 0)), (2, 0), (2, 4)) == pytest.approx(
        dijkstra_cost(opened, (2, 0), (2, 4))
    )
    blocked_goal = opened.copy()
    blocked_goal[2, 4] = math.inf
    d.update_cells(None, blocked_goal)
    assert d.plan((2, 0)) is None
    assert d.plan((2, 4)) is None


def test_bad_input():
    with pytest.raises(ValueError):
        DStarLite(np.full((3, 3), np.nan), (0, 0))
    with pytest.raises(ValueError):
        DStarLite(-np.ones((3, 3)), (0, 0))
    with pytest.raises(ValueError):
        DStarLite(np.ones((3, 3)), (3, 0))
    d = DStarLite(np.ones((3, 3)), (0, 0))
    with pytest.raises(ValueError):
        d.plan((0, -1))
    with pytest.raises(ValueError):
        d.update_cells([(0, 5)], np.ones((3, 3)))
    with pytest.raises(ValueError):
        DStarLite(np.ones((3, 3)), (0, 0), min_cell_cost=2.0)


def test_path_cost_rejects_invalid_steps():
    cost = np.ones((3, 3))
    cost[0, 1] = math.inf
    d = DStarLite(cost, (2, 2))
    assert d.path_cost([(0, 0), (0, 2)]) == math.inf  # not adjacent
    assert d.path_cost([(0, 0), (0, 1)]) == math.inf  # blocked
    assert d.path_cost([(1, 0), (0, 1)]) == math.inf  # into a blocked cell
    assert d.path_cost([(0, 0), (1, 1)]) == math.inf  # corner cut past (0, 1)
    assert d.path_cost([(1, 0), (2, 1)]) == pytest.approx(math.sqrt(2))


def test_float_ties_between_heuristic_and_path_costs():
    """Unit costs: h(s_start, s) equals the cost of the path to s in exact arithmetic.

    Rounding can then order a stale vertex after s_start in U (found by a random
    search; without the heuristic's safety margin D* Lite returned a wrong g here).
    """
    rows = """
        #.#####.#######
        ##.######.#####
        #.#...####.####
        ##..####.######
        ######.########
        #######.####.##
        ###############
        ###############
        ###.##.########
        #########.####.
        #######.#######
        #.###.#########
    """.split()
    free = np.array([[ch == "#" for ch in row] for row in rows])
    cost = np.where(free, 1.0, math.inf)  # after the change
    goal, start = (0, 3), (9, 1)
    cells = [(1, 2), (2, 1), (2, 3), (3, 2), (3, 3)]
    for c in cells:
        cost[c] = 1.0  # before it
    for p in planners(cost, goal).values():
        assert_matches_reference(p, cost, start, goal)
        new = cost.copy()
        for c in cells:
            new[c] = math.inf
        p.update_cells(cells, new)
        assert_matches_reference(p, new, start, goal)


# --- the property test --------------------------------------------------------------------


def random_values(rng, size=None, ties=False):
    """Cell costs in [1, 4]; with ``ties`` only 1 and 2, so that many paths cost the same
    and heuristic values equal path costs exactly (the hard case for key comparisons)."""
    if ties:
        return rng.choice([1.0, 1.0, 1.0, 2.0], size=size)
    return rng.uniform(1.0, 4.0, size)


def random_cost(rng, h, w, ties=False):
    cost = random_values(rng, (h, w), ties)
    cost[rng.random((h, w)) < rng.uniform(0.05, 0.15 if ties else 0.3)] = math.inf
    return cost


def random_cell(rng, shape, cost=None):
    """A random cell; a free one (when there is one) 9 times in 10 if ``cost`` is given."""
    if cost is not None and rng.random() < 0.9:
        free = np.argwhere(np.isfinite(cost))
        if len(free):
            return tuple(int(v) for v in free[rng.integers(len(free))])
    return (int(rng.integers(shape[0])), int(rng.integers(shape[1])))


def planners(cost, goal):
    # the compiled planner in the second row of a pool: rows must not mix
    pool = PlannerPool(3, cost.shape)
    return {
        "seeded": DStarLite(cost, goal),
        "paper-init": DStarLite(cost, goal, seed=False, max_expansions=math.inf),
        "tiny-budget": DStarLite(cost, goal, max_expansions=40),
        "compiled": pool.planner(1, cost, goal),
    }


def mutate(rng, cost, path, ties):
    """One random change: (cells as (iy, ix) list, new cost array)."""
    h, w = cost.shape
    new = cost.copy()
    op = rng.choice(["block", "unblock", "recost", "block-path"])
    k = int(rng.integers(1, 8))
    if op == "block-path" and path is not None and len(path) > 2:
        cy, cx = path[int(rng.integers(1, len(path) - 1))]
        cells = [(y, x) for y in range(cy - 1, cy + 2) for x in range(cx - 1, cx + 2)
                 if 0 <= y < h and 0 <= x < w and rng.random() < 0.6]
        for c in cells:
            new[c] = math.inf
        return cells, new
    if op == "unblock":
        blocked = np.argwhere(~np.isfinite(cost))
        if len(blocked):
            cells = [tuple(int(v) for v in blocked[i])
                     for i in rng.choice(len(blocked), size=min(k, len(blocked)), replace=False)]
            for c in cells:
                new[c] = random_values(rng, ties=ties)
            return cells, new
    cells = [random_cell(rng, (h, w)) for _ in range(k)]
    for c in cells:
        if op == "recost":
            # now and then cheaper than anything so far: the heuristic must shrink
            new[c] = rng.uniform(0.5, 1.0) if rng.random() < 0.1 else random_values(rng, ties=ties)
        else:
            new[c] = math.inf
    return cells, new


@pytest.mark.parametrize("seq", range(30))
def test_dstar_lite_matches_dijkstra(seq):
    rng = np.random.default_rng(1000 + seq)
    shape = (12, 15) if seq % 2 == 0 else (25, 30)
    ties = seq % 3 == 0
    cost = random_cost(rng, *shape, ties)
    goal = random_cell(rng, shape, cost)
    start = random_cell(rng, shape, cost)
    ps = planners(cost, goal)
    paths = {name: assert_matches_reference(p, cost, start, goal) for name, p in ps.items()}
    for step in range(25):
        if rng.random() < 0.4:  # the robot moves along its path (or jumps when it has none)
            path = paths["seeded"]
            if path is not None and len(path) > 1:
                far = len(path) if rng.random() < 0.3 else min(len(path), 6)
                start = path[int(rng.integers(1, far))]
            else:
                start = random_cell(rng, shape, cost)
        else:
            cells, cost = mutate(rng, cost, paths["seeded"], ties)
            for i, p in enumerate(ps.values()):
                form = (step + i) % 3
                if form == 0:
                    p.update_cells(cells, cost)
                elif form == 1:
                    flat = [y * shape[1] + x for y, x in cells]
                    p.update_cells(np.array(flat, dtype=np.int64), cost)
                else:
                    p.update_cells(None, cost)
        for name, p in ps.items():
            paths[name] = assert_matches_reference(p, cost, start, goal)
            np.testing.assert_array_equal(p.cell_cost, cost)


def test_budget_fallback_and_reseed_on_many_changes():
    cost = np.ones((25, 30))
    goal, start = (24, 29), (0, 0)
    d = DStarLite(cost, goal, max_expansions=5)
    path = assert_matches_reference(d, cost, start, goal)
    # one cell on the path: a small change, but its repair needs more than 5 expansions
    new = cost.copy()
    new[path[12]] = math.inf
    d.update_cells([path[12]], new)
    assert d.reseeds == 0 and d.U
    assert_matches_reference(d, new, start, goal)
    assert d.reseeds == 1
    # a wall of 15 cells: 15 x RESEED_CHANGE_RATIO > 5, so update_cells reseeds at once
    wall = new.copy()
    wall[5:20, 10] = math.inf
    d.update_cells(None, wall)
    assert d.reseeds == 2 and not d._in_u
    assert_matches_reference(d, wall, start, goal)


def test_heuristic_shrinks_when_costs_drop_below_its_scale():
    """A cheap detour far from the straight line: an overestimating h would miss it."""
    cost = np.full((5, 40), 4.0)
    start, goal = (0, 0), (0, 39)
    d = DStarLite(cost, goal)
    assert_matches_reference(d, cost, start, goal)
    cheap = cost.copy()
    cheap[4, :] = 0.25
    cheap[:, 0] = 0.25
    cheap[:, 39] = 0.25
    cells = np.argwhere(cheap != cost)
    d.update_cells(cells, cheap)
    path = assert_matches_reference(d, cheap, start, goal)
    assert (4, 20) in path


# --- the real arena ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def arena_two():
    occ = scenario_map(load_scenario("two"))
    cm = Costmap(occ)
    f = occ.frame
    hx, hy = f.cell_of(0.6, 0.6)
    sc = load_scenario("two")
    bx, by = f.cell_of(sc.resources[0].x, sc.resources[0].y)
    return cm, (int(hy), int(hx)), (int(by), int(bx))


def test_scenario_two_home_to_resource(arena_two):
    cm, start, goal = arena_two
    cost = cm.traversal_cost()
    d = DStarLite(cost, goal)
    path = assert_matches_reference(d, cost, start, goal)
    assert path is not None
    xs, ys = cm.frame.cell_center(np.array([p[1] for p in path]), np.array([p[0] for p in path]))
    # it goes through the corridor (x in 2.8..3.8, y in 2.9..4.8), the only way up
    in_corridor = (xs > 2.8) & (xs < 3.8) & (ys > 3.1) & (ys < 4.3)
    assert in_corridor.sum() >= 20
    # it never enters the inscribed zone of a wall
    assert max(int(cm.cost[p]) for p in path) < 253


@pytest.mark.parametrize("where", [0.2, 0.45, 0.7, 0.9])
def test_scenario_two_replan_after_sensed_obstacle(arena_two, where):
    """20 sensed cells across the path, seen from 30 cells (1.5 m) before them."""
    _, start, goal = arena_two
    cm = Costmap(scenario_map(load_scenario("two")))
    d = DStarLite(cm.traversal_cost(), goal)
    path = d.plan(start)
    i = int(where * len(path))
    cy, cx = path[i]
    cm.sensed[cy - 2 : cy + 2, cx - 2 : cx + 3] = True
    changed = cm.update()
    assert changed.size > 20
    cost = cm.traversal_cost()
    d.update_cells(changed, cost)
    new_path = assert_matches_reference(d, cost, path[i - 30], goal)
    assert (cy, cx) not in new_path
    # and once more from further on, without new changes
    assert_matches_reference(d, cost, new_path[10], goal)


# --- the compiled planner (taiphero.robot.planner_pool) ---------------------------------------


@pytest.mark.parametrize("seq", range(6))
def test_compiled_planner_is_the_python_planner_bit_for_bit(seq):
    """Without the pocket test, the compiled D* Lite expands the same vertices as the
    Python one with the paper's Initialize(), and ends with the same g and paths."""
    rng = np.random.default_rng(2000 + seq)
    shape = (20, 26)
    cost = random_cost(rng, *shape, ties=seq % 2 == 0)
    cost[0, 0] = 1.0  # the heuristic's scale from the start (no cost goes below it: a
    # cost below it restarts the Python planner from a Dijkstra seed, this one afresh)
    goal, start = random_cell(rng, shape, cost), random_cell(rng, shape, cost)
    ref = DStarLite(cost, goal, seed=False, max_expansions=math.inf)
    pool = PlannerPool(2, shape, pockets=False)
    other = pool.planner(0, random_cost(rng, *shape), random_cell(rng, shape))
    ours = pool.planner(1, cost, goal)
    for _ in range(15):
        a, b = ref.plan(start), ours.plan(start)
        other.plan(random_cell(rng, shape))  # the neighbouring row is left alone
        assert (a is None) == (b is None)
        if a is not None:
            assert [tuple(c) for c in b.tolist()] == a
        if np.isfinite(cost[start]) and np.isfinite(cost[goal]):  # else neither searched
            assert ours.expanded == ref.expanded
        g = np.array(ref.g).reshape(shape[0] + 2, shape[1] + 2)[1:-1, 1:-1]
        np.testing.assert_array_equal(ours.g_array(), g)
        if rng.random() < 0.5 and a is not None and len(a) > 2:
            start = a[int(rng.integers(1, len(a)))]
        else:
            cost = change_both(rng, cost, a, ref, ours, ties=False)


def change_both(rng, cost, path, ref, ours, ties):
    """One random change of cost (none below 1) given to both planners; the new cost."""
    cells, cost = mutate(rng, cost, path, ties=ties)
    cost = np.maximum(cost, 1.0)
    cells = np.unique(np.array(cells, dtype=np.int64).reshape(-1, 2), axis=0)
    ref.update_cells(cells, cost)
    ours.update_cells(cells, cost)
    return cost


def test_compiled_planner_answers_a_boxed_in_start_without_a_search():
    """A start enclosed by blocked cells (a robot among others) has no path, found by
    the pocket test with no expansion; once the box opens the path is optimal again."""
    cost = np.ones((40, 60))
    start, goal = (20, 10), (20, 50)
    box = np.zeros_like(cost, dtype=bool)
    box[17:24, 7:14] = True
    box[18:23, 8:13] = False
    pool = PlannerPool(1, cost.shape)
    p = pool.planner(0, cost, goal)
    assert_matches_reference(p, cost, start, goal)
    boxed = np.where(box, math.inf, cost)
    p.update_cells(np.flatnonzero(box), boxed)
    assert p.plan(start) is None and p.expanded == 0 and not p.reachable
    assert p.cost_to_goal() == math.inf
    opened = boxed.copy()
    opened[20, 7] = 1.0  # a way out on the far side: the path changes
    p.update_cells([(20, 7)], opened)
    assert p.expanded == 0
    assert_matches_reference(p, opened, start, goal)
    assert p.expanded > 0


def test_many_searches_in_one_launch_equal_one_at_a_time():
    """plan_many (all robots' searches in one parallel launch, with their cost
    changes) gives each planner what update_cells + plan give it alone, including a
    path longer than a row of the batch's path buffer (a serpentine)."""
    rng = np.random.default_rng(7)
    shape = (21, 21)
    snake = np.ones(shape)
    for k, row in enumerate(range(1, 20, 2)):
        snake[row, :] = math.inf
        snake[row, 0 if k % 2 else 20] = 1.0  # a gap at alternating ends
    grids = [random_cost(rng, *shape) for _ in range(3)] + [snake]
    goals = [random_cell(rng, shape, c) for c in grids[:3]] + [(20, 20)]
    starts = [random_cell(rng, shape, c) for c in grids[:3]] + [(0, 0)]
    batch, alone = PlannerPool(4, shape), PlannerPool(4, shape)
    ps = [batch.planner(i, c, g) for i, (c, g) in enumerate(zip(grids, goals, strict=True))]
    qs = [alone.planner(i, c, g) for i, (c, g) in enumerate(zip(grids, goals, strict=True))]
    for _ in range(6):
        jobs = []
        for i, q in enumerate(qs):
            cells, new = mutate(rng, grids[i], None, ties=False) if i < 3 else ([], grids[i])
            flat = np.unique([y * shape[1] + x for y, x in cells]).astype(np.int64)
            grids[i] = np.maximum(new, 1.0) if i < 3 else new
            vals = grids[i].ravel()[flat]
            q.update_cells(flat, vals)
            jobs.append((ps[i], starts[i], flat, vals))
        got = batch.plan_many(jobs[::-1])[::-1]  # any order
        for i, q in enumerate(qs):
            want = q.plan(starts[i])
            assert (got[i] is None) == (want is None)
            if want is not None:
                np.testing.assert_array_equal(got[i], want)
                assert_matches_reference(qs[i], grids[i], starts[i], goals[i])
            np.testing.assert_array_equal(ps[i].g_array(), q.g_array())
    assert len(got[3]) > batch._path.shape[1]  # the serpentine needed the long extraction


def test_a_planner_on_a_costmap_is_the_planner_on_its_traversal_costs():
    """planner_on_costmap turns uint8 costs into cell costs in the kernel: the same
    floats as step_cost, for every cost value, hence the same searches and paths."""
    from taiphero.robot.costmap import step_cost

    gen = np.random.default_rng(8)
    costs = gen.integers(0, 253, (40, 50)).astype(np.uint8)
    costs.ravel()[:256] = np.arange(256)  # every value, blocked ones (253-255) included
    costs[20, 5:45] = 254  # a wall to plan around
    pool = PlannerPool(2, costs.shape)
    goal, start = (35, 45), (5, 3)
    ours = pool.planner_on_costmap(0, costs, goal)
    theirs = pool.planner(1, step_cost(costs), goal)
    np.testing.assert_array_equal(ours.cost_array(), step_cost(costs))
    assert ours._hmin == theirs._hmin
    np.testing.assert_array_equal(ours.plan(start), theirs.plan(start))
    np.testing.assert_array_equal(ours.g_array(), theirs.g_array())
    with pytest.raises(ValueError, match="shape"):
        pool.planner_on_costmap(0, costs[:-1], goal)


# --- the `straight` tie-break ([navigation] path_ties) ---------------------------------------


def line_distance(path, start, goal) -> np.ndarray:
    """Each cell's distance in cells from the straight line through start and goal."""
    (sy, sx), (gy, gx) = start, goal
    p = np.asarray(path, float)
    return np.abs((p[:, 0] - sy) * (gx - sx) - (p[:, 1] - sx) * (gy - sy)) / math.hypot(
        gy - sy, gx - sx)


def test_straight_ties_keep_an_open_room_path_on_the_line_at_the_same_cost():
    cost = np.ones((40, 60))
    start, goal = (35, 55), (4, 3)  # as scenario one's trips home: up and to the left
    first = DStarLite(cost, goal).plan(start)
    straight = DStarLite(cost, goal, straight_ties=True).plan(start)
    want = dijkstra_cost(cost, start, goal)
    assert check_path(cost, first, start, goal) == pytest.approx(want, rel=1e-12)
    assert check_path(cost, straight, start, goal) == pytest.approx(want, rel=1e-12)
    # the first-in-order path runs diagonally, then straight: far off the line
    assert line_distance(first, start, goal).max() > 8
    assert line_distance(straight, start, goal).max() <= 1.0
    pool = PlannerPool(1, cost.shape, straight=True)
    got = pool.planner(0, cost, goal).plan(start)
    assert [tuple(c) for c in got.tolist()] == straight


@pytest.mark.parametrize("seq", range(4))
def test_compiled_straight_ties_are_the_python_planners_bit_for_bit(seq):
    """With the tie-break, the compiled planner still extracts the Python planner's paths
    (same g, same ties within 1e-9, the same choice among them), through repairs."""
    rng = np.random.default_rng(3000 + seq)
    shape = (22, 30)
    cost = random_cost(rng, *shape, ties=True)
    cost[0, 0] = 1.0
    goal, start = random_cell(rng, shape, cost), random_cell(rng, shape, cost)
    ref = DStarLite(cost, goal, seed=False, max_expansions=math.inf, straight_ties=True)
    ours = PlannerPool(1, shape, pockets=False, straight=True).planner(0, cost, goal)
    for _ in range(12):
        a, b = ref.plan(start), ours.plan(start)
        assert (a is None) == (b is None)
        if a is not None:
            assert [tuple(c) for c in b.tolist()] == a
            assert check_path(cost, a, start, goal) == pytest.approx(
                dijkstra_cost(cost, start, goal), rel=1e-9)
        cost = change_both(rng, cost, a, ref, ours, ties=True)


def test_path_ties_is_a_navigation_key():
    scenario = load_scenario("one", ['navigation.path_ties="straight"'])
    nav = NavParams.from_config(scenario.navigation)
    assert nav.path_ties == "straight"
    assert NavParams.from_config(load_scenario("one").navigation).path_ties == "first"
    with pytest.raises(InputError, match="path_ties"):
        load_scenario("one", ['navigation.path_ties="round"'])
