"""Costmap: inflation values, laser marking and clearing, incremental updates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taiphero.core import robot
from taiphero.core.config import load_scenario
from taiphero.core.grid import GridFrame
from taiphero.core.maps import OccupancyMap, rasterize_walls
from taiphero.kernels.angles import beam_directions
from taiphero.robot import reference
from taiphero.robot.costmap import (
    INSCRIBED,
    INSCRIBED_RADIUS,
    LETHAL,
    NO_INFORMATION,
    Costmap,
    cost_of_distance,
    inflate,
    step_cost,
)
from taiphero.world.arena import scenario_map


def brute_inflate(lethal, res, r_in=0.041, r_inf=1.0, k=3.0):
    """Per-cell ROS computeCost from the nearest lethal cell centre, by exhaustive search."""
    h, w = lethal.shape
    ys, xs = np.nonzero(lethal)
    out = np.zeros((h, w), dtype=np.uint8)
    if ys.size == 0:
        return out
    for iy in range(h):
        for ix in range(w):
            d2 = int(((ys - iy) ** 2 + (xs - ix) ** 2).min())
            d = math.sqrt(d2) * res
            if d2 == 0:
                out[iy, ix] = 254
            elif d <= r_in:
                out[iy, ix] = 253
            elif d <= r_inf:
                out[iy, ix] = int(252 * math.exp(-k * (d - r_in)))
    return out


@pytest.mark.parametrize(
    "shape, res, density, params",
    [
        ((30, 40), 0.05, 0.03, {}),
        ((40, 50), 0.1, 0.01, {}),  # many cells beyond 1 m
        ((25, 20), 0.05, 0.1, {"inscribed_radius": 0.2, "inflation_radius": 0.5,
                               "cost_scaling": 10.0}),
    ],
)
def test_inflation_equals_brute_force(shape, res, density, params):
    rng = np.random.default_rng(3)
    lethal = rng.random(shape) < density
    lethal[0, 0] = True
    got = inflate(lethal, res, **params)
    assert got.dtype == np.uint8
    want = brute_inflate(
        lethal, res, params.get("inscribed_radius", 0.041), params.get("inflation_radius", 1.0),
        params.get("cost_scaling", 3.0),
    )
    np.testing.assert_array_equal(got, want)
    assert (got == 0).any() or shape[0] * res < 2.0
    assert (got == LETHAL).sum() == lethal.sum()


def test_inflation_without_obstacles_is_free():
    assert not inflate(np.zeros((5, 7), bool), 0.05).any()


def test_inflation_codes_and_formula():
    lethal = np.zeros((61, 61), bool)
    lethal[30, 30] = True
    c = inflate(lethal, 0.05)
    # (dx, dy) cells from the obstacle -> cost; 252 exp(-3 (d - 0.041)), truncated, with
    # costmap_2d's inscribed radius of the Burger's footprint (0.041 m, its front edge)
    expect = {
        (0, 0): 254,
        (1, 0): 245,  # 0.050 m: 245.3
        (1, 1): 230,  # 0.071 m: 230.5
        (2, 0): 211,  # 0.100 m: 211.1
        (2, 1): 203,  # 0.112 m: 203.8
        (3, 0): 181,  # 0.150 m: 181.7
        (10, 0): 63,  # 0.500 m: 63.59
        (20, 0): 14,  # 1.000 m: 14.19 (the inflation radius itself is inflated)
        (21, 0): 0,  # 1.050 m
        (15, 15): 0,  # 1.061 m
    }
    for (dx, dy), v in expect.items():
        assert c[30 + dy, 30 + dx] == v, (dx, dy)
        assert c[30 - dx, 30 - dy] == v, (dx, dy)
    # just past the inscribed radius: 252 * exp(-3e-7) = 251.9999 truncates to 251
    np.testing.assert_array_equal(
        cost_of_distance([0.0, 0.03, 0.041, 0.0410001, 1.0, 1.0000001]),
        [LETHAL, INSCRIBED, INSCRIBED, 251, 14, 0],
    )
    # the radius is the footprint's nearest edge (costmap_2d's calculateMinAndMaxDistances)
    assert INSCRIBED_RADIUS == pytest.approx(min(abs(robot.FOOTPRINT).min(axis=0)))


def test_step_cost():
    sc = step_cost(np.array([0, 100, 252, 253, 254, 255], dtype=np.uint8))
    np.testing.assert_allclose(sc[:3], [1.0, 1.0 + 0.016 * 100, 1.0 + 0.016 * 252])
    assert np.isinf(sc[3:]).all()


# --- laser marking and clearing ------------------------------------------------------------


@pytest.fixture
def room():
    """A 4 m x 4 m room (walls on the lines x, y = 0 and 4), origin (-0.25, -0.25)."""
    walls = [[0, 0, 4, 0], [4, 0, 4, 4], [4, 4, 0, 4], [0, 4, 0, 0]]
    return rasterize_walls(walls, resolution=0.05, thickness=0.05)


ANGLES = np.deg2rad(np.arange(360.0))


def cell(frame, x, y):
    ix, iy = frame.cell_of(x, y)
    return int(iy), int(ix)


def test_obstacle_marked_then_seen_through(room):
    cm = Costmap(room)
    fresh = cm.cost.copy()
    x, y = 1.01, 2.01
    ranges = np.full(360, np.inf)
    ranges[0] = 1.02  # a box 1.02 m ahead
    reference.mark_and_clear(cm, x, y, 0.0, ranges, ANGLES, range_max=3.5)
    hit = cell(cm.frame, x + 1.02, y)
    assert cm.sensed[hit] and cm.sensed.sum() == 1
    assert bool(cm.is_lethal_at(x + 1.02, y))  # the layer, before update()
    assert cm.cost[hit] == 0
    changed = cm.update()
    assert cm.cost[hit] == LETHAL
    assert cm.cost[hit[0], hit[1] - 1] == int(cost_of_distance(0.05))  # a cell away
    assert hit[0] * cm.frame.width + hit[1] in changed
    assert int(cm.cost_at(x + 1.02, y)) == LETHAL

    # the next scan sees through where the box was: every ray is a no-return
    reference.mark_and_clear(cm, x, y, 0.0, np.full(360, np.inf), ANGLES, range_max=3.5)
    assert not cm.sensed.any()
    changed = cm.update()
    assert hit[0] * cm.frame.width + hit[1] in changed
    # the 3.5 m rays crossed three walls: static cells are never cleared
    np.testing.assert_array_equal(cm.cost, fresh)
    assert (cm.cost[cm.static_lethal] == LETHAL).all()
    np.testing.assert_array_equal(cm.static_lethal, room.occupied_mask())


def test_returns_in_a_walls_inscribed_zone_are_not_marked(room):
    cm = Costmap(room)
    x, y = 2.01, 2.01
    ranges = np.full(360, np.inf)
    ranges[0] = 1.95  # the wall's inner face is at x = 4 - 0.025: lands 4 cm before it
    ranges[90] = 1.0  # a real obstacle in the open
    reference.mark_and_clear(cm, x, y, 0.0, ranges, ANGLES, range_max=3.5)
    near_wall = cell(cm.frame, x + 1.95, y)
    assert cm.cost[near_wall] >= INSCRIBED and not cm.sensed[near_wall]
    assert cm.sensed[cell(cm.frame, x, y + 1.0)] and cm.sensed.sum() == 1


def test_beam_rules(room):
    cm = Costmap(room)
    x, y = 1.01, 2.01
    four = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2])
    # -inf (too close) and NaN beams neither clear nor mark
    pre = [cell(cm.frame, x + 0.5, y), cell(cm.frame, x, y + 0.5)]
    for c in pre:
        cm.sensed[c] = True
    reference.mark_and_clear(cm, x, y, 0.0, [-np.inf, np.nan, np.inf, np.inf], four, range_max=3.5)
    assert all(cm.sensed[c] for c in pre)
    # a return beyond obstacle_range clears but does not mark; r >= range_max is no return
    reference.mark_and_clear(cm, x, y, 0.0, [2.5, 3.5, 0.5, 0.7], four, range_max=3.5,
                             obstacle_range=2.0)
    assert not cm.sensed[pre[0]] and not cm.sensed[pre[1]]
    assert not cm.sensed[cell(cm.frame, x + 2.5, y)]
    assert cm.sensed[cell(cm.frame, x - 0.5, y)] and cm.sensed[cell(cm.frame, x, y - 0.7)]
    assert cm.sensed.sum() == 2
    # the heading rotates the scan
    cm.clear_sensed()
    reference.mark_and_clear(cm, x, y, np.pi / 2, [0.8], [0.0], range_max=3.5)
    assert cm.sensed[cell(cm.frame, x, y + 0.8)] and cm.sensed.sum() == 1


def bresenham_ros(x0, y0, x1, y1):
    """costmap_2d's raytraceLine + bresenham2D (no length limit), as a list of cells."""
    dx, dy = x1 - x0, y1 - y0
    sx, sy = (dx > 0) - (dx < 0), (dy > 0) - (dy < 0)
    ax, ay = abs(dx), abs(dy)
    cells = []
    x, y = x0, y0
    if ax >= ay:
        err = ax // 2
        for _ in range(ax):
            cells.append((y, x))
            x += sx
            err += ay
            if err >= ax:
                y += sy
                err -= ax
    else:
        err = ay // 2
        for _ in range(ay):
            cells.append((y, x))
            y += sy
            err += ax
            if err >= ay:
                x += sx
                err -= ay
    cells.append((y, x))
    return cells


def test_clearing_matches_scalar_bresenham():
    frame = GridFrame(90, 70, 0.05, (-1.0, -0.5, 0.3))  # a rotated grid
    cm = Costmap(OccupancyMap(np.zeros(frame.shape, np.int8), frame))
    rng = np.random.default_rng(11)
    for _ in range(5):
        x, y = rng.uniform(-0.5, 1.5), rng.uniform(0.0, 2.5)
        theta = rng.uniform(-np.pi, np.pi)
        ranges = rng.uniform(0.05, 4.0, 360)
        ranges[rng.random(360) < 0.2] = np.inf
        ranges[rng.random(360) < 0.05] = -np.inf
        cm.sensed[:] = True
        reference.mark_and_clear(cm, x, y, theta, ranges, ANGLES, range_max=3.8, obstacle_range=3.0,
                          raytrace_range=3.5)
        want = np.ones(frame.shape, bool)
        cx0, cy0 = frame.world_to_cell(x, y)
        o = (math.floor(cx0), math.floor(cy0))
        marks = []
        for r, a in zip(ranges, ANGLES, strict=True):
            if r == -np.inf:
                continue
            length = 3.5 if (r == np.inf or r >= 3.8) else min(r, 3.5)
            ex, ey = frame.world_to_cell(x + length * math.cos(theta + a),
                                         y + length * math.sin(theta + a))
            for cy, cx in bresenham_ros(*o, math.floor(ex), math.floor(ey)):
                if 0 <= cy < frame.height and 0 <= cx < frame.width:
                    want[cy, cx] = False
            if r != np.inf and r <= 3.0:
                marks.append(cell(frame, x + r * math.cos(theta + a), y + r * math.sin(theta + a)))
        for c in marks:
            if 0 <= c[0] < frame.height and 0 <= c[1] < frame.width:
                want[c] = True
        np.testing.assert_array_equal(cm.sensed, want)


def test_bresenham_reference_is_8_connected():
    cells = bresenham_ros(0, 0, 7, -3)
    assert cells[0] == (0, 0) and cells[-1] == (-3, 7) and len(cells) == 8
    assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1
               for a, b in zip(cells, cells[1:], strict=False))


# --- incremental update ---------------------------------------------------------------------


def full_cost(cm, occ, unknown_is_lethal):
    static = occ.occupied_mask() | (occ.unknown_mask() if unknown_is_lethal else False)
    lethal = static | cm.sensed
    cost = inflate(lethal, occ.frame.resolution)
    if not unknown_is_lethal:
        cost[occ.unknown_mask() & ~static & (cost < INSCRIBED)] = NO_INFORMATION
    return cost


@pytest.mark.parametrize("unknown_is_lethal", [True, False])
def test_update_returns_exactly_the_changed_cells(unknown_is_lethal):
    occ = scenario_map(load_scenario("one"))
    cm = Costmap(occ, unknown_is_lethal=unknown_is_lethal)
    np.testing.assert_array_equal(cm.cost, full_cost(cm, occ, unknown_is_lethal))
    if not unknown_is_lethal:
        assert (cm.cost == NO_INFORMATION).any()
    rng = np.random.default_rng(5)
    h, w = cm.shape
    free = np.argwhere(occ.free_mask())
    total = 0
    for step in range(25):
        op = step % 5
        if op in (0, 1):  # a scan with a few random returns from a random free cell
            iy, ix = free[rng.integers(len(free))]
            x, y = occ.frame.cell_center(ix, iy)
            ranges = np.full(360, np.inf)
            some = rng.choice(360, size=12, replace=False)
            ranges[some] = rng.uniform(0.2, 3.4, 12)
            reference.mark_and_clear(cm, float(x), float(y), rng.uniform(-3, 3), ranges,
                                     ANGLES, 3.5)
        elif op == 2:  # a blob of sensed cells
            iy, ix = rng.integers(h), rng.integers(w)
            cm.sensed[max(iy - 3, 0) : iy + 3, max(ix - 2, 0) : ix + 4] = True
        elif op == 3:  # forget a few
            ys, xs = np.nonzero(cm.sensed)
            if ys.size:
                pick = rng.choice(ys.size, size=min(5, ys.size), replace=False)
                cm.sensed[ys[pick], xs[pick]] = False
        elif rng.random() < 0.5:
            cm.clear_sensed()
        before = cm.cost.copy()
        changed = cm.update()
        want = full_cost(cm, occ, unknown_is_lethal)
        np.testing.assert_array_equal(cm.cost, want)
        np.testing.assert_array_equal(changed, np.flatnonzero(before != want))
        total += changed.size
        assert cm.update().size == 0  # nothing new since
    assert total > 500


def test_clear_sensed(room):
    cm = Costmap(room)
    fresh = cm.cost.copy()
    cm.sensed[30:33, 40:45] = True
    first = cm.update()
    assert first.size > 15
    cm.clear_sensed()
    assert not cm.sensed.any()
    back = cm.update()
    np.testing.assert_array_equal(cm.cost, fresh)
    np.testing.assert_array_equal(np.sort(back), np.sort(first))


def test_changed_since_serves_consumers_that_miss_updates(room):
    cm = Costmap(room)
    fresh = cm.cost.copy()
    v0 = cm.version
    cm.sensed[30:33, 40:45] = True
    a = cm.update()
    v1 = cm.version
    cm.sensed[60:62, 20:22] = True
    b = cm.update()
    assert cm.version == v1 + 1
    assert cm.update().size == 0 and cm.version == v1 + 1
    np.testing.assert_array_equal(cm.changed_since(v1), b)
    np.testing.assert_array_equal(cm.changed_since(v0), np.union1d(a, b))
    np.testing.assert_array_equal(cm.changed_since(v0), np.flatnonzero(cm.cost != fresh))
    assert cm.changed_since(cm.version).size == 0


def test_changed_since_searches_windows_that_hold_every_change(room):
    """changed_since looks only inside the windows of the versions asked about, merged
    once there are more than MAX_WINDOWS of them: after each of many updates, at every
    older version, the same cells as a search of the whole grid."""
    from taiphero.robot.costmap import MAX_WINDOWS

    cm = Costmap(room)
    h, w = cm.shape
    gen = np.random.default_rng(5)
    for _ in range(3 * MAX_WINDOWS):
        iy, ix = gen.integers(2, h - 2), gen.integers(2, w - 2)
        cm.sensed[iy - 2:iy + 2, ix - 2:ix + 2] ^= True
        cm.update((iy - 2, iy + 1, ix - 2, ix + 1))
        assert len(cm._windows) <= MAX_WINDOWS
        for v in range(cm.version + 1):
            np.testing.assert_array_equal(cm.changed_since(v),
                                          np.flatnonzero(cm._changed_at > v))
    assert cm.version > MAX_WINDOWS  # the merging ran


def test_queries_off_grid_and_on_walls(room):
    cm = Costmap(room)
    assert int(cm.cost_at(-5.0, 0.0)) == NO_INFORMATION
    assert bool(cm.is_lethal_at(-5.0, 0.0))
    assert int(cm.cost_at(0.0, 2.0)) == LETHAL and bool(cm.is_lethal_at(0.0, 2.0))
    assert int(cm.cost_at(2.0, 2.0)) == 0 and not bool(cm.is_lethal_at(2.0, 2.0))
    np.testing.assert_array_equal(cm.cost_at([2.0, 0.0], [2.0, 2.0]), [0, LETHAL])
    assert np.isinf(cm.traversal_cost()[cm.static_lethal]).all()


@pytest.mark.parametrize("marks", ["everywhere", "patches"])
def test_obstacle_layer_kernel_marks_and_clears_as_the_numpy_costmap(marks):
    """kernels.costmap.mark_and_clear (all robots at once) = Costmap.mark_and_clear per robot,
    with marks all over each layer and with a few small patches of marks (the beams are
    then walked only across the patches' box), one layer without any."""
    from taiphero.core import backend
    from taiphero.kernels import costmap as obstacle_layer

    backend.init()
    occ = scenario_map(load_scenario("two"))
    frame = occ.frame
    gen = np.random.default_rng(3)
    B, R, beams = 2, 3, 360
    angles = np.arange(beams) * (2 * math.pi / beams)
    free_y, free_x = np.nonzero(occ.free_mask())
    pick = gen.choice(len(free_y), B * R, replace=False)
    x, y = frame.cell_center(free_x[pick], free_y[pick])
    poses = np.stack([x, y, gen.uniform(-math.pi, math.pi, B * R)], axis=1).reshape(B, R, 3)
    ranges = gen.uniform(0.05, 4.5, (B, R, beams)).astype(np.float32)
    ranges[..., ::13] = np.inf
    ranges[..., ::17] = -np.inf
    ranges[..., ::19] = np.nan
    ranges[..., ::23] = 0.0
    sensed = gen.random((B, R, *frame.shape)) < 0.05
    if marks == "patches":
        spots = sensed.copy()
        sensed[...] = False
        for b in range(B):
            for r in range(R - (b == 0)):  # robot R-1 of world 0 has no marks
                for _ in range(2):  # within a metre or so of the robot, where beams pass
                    cx0, cy0 = frame.world_to_cell(poses[b, r, 0], poses[b, r, 1])
                    y0 = int(np.clip(cy0 + gen.integers(-24, 16), 0, frame.shape[0] - 8))
                    x0 = int(np.clip(cx0 + gen.integers(-24, 16), 0, frame.shape[1] - 8))
                    sensed[b, r, y0:y0 + 8, x0:x0 + 8] = spots[b, r, y0:y0 + 8, x0:x0 + 8] | (
                        gen.random((8, 8)) < 0.4)
    marked = obstacle_layer.marked_boxes(sensed.view(np.uint8))
    for b in range(B):
        for r in range(R):
            assert tuple(marked[b, r]) == _least_box(sensed[b, r])
    ref = [[Costmap(occ) for _ in range(R)] for _ in range(B)]
    for b in range(B):
        for r in range(R):
            ref[b][r].sensed[...] = sensed[b, r]
    before = sensed.copy()
    blind = np.stack([ref[b][0].mark_blind for b in range(B)]).astype(np.uint8)
    cx, cy = frame.world_to_cell(poses[..., 0], poses[..., 1])
    sensor = obstacle_layer.sensor_rows(cx, cy, frame.heading_to_grid(poses[..., 2]))
    dirs = beam_directions(beams)
    box = obstacle_layer.empty_boxes(B, R, frame.shape)
    obstacle_layer.mark_and_clear(sensed.view(np.uint8), blind, ranges, sensor, dirs,
                                  box, marked, frame.resolution, 3.5, 3.0, 3.5)
    cleared = 0
    for b in range(B):
        for r in range(R):
            cm = ref[b][r]
            reference.mark_and_clear(cm, *poses[b, r], ranges[b, r], angles, 3.5)
            cleared += (before[b, r] & ~cm.sensed).sum()
            np.testing.assert_array_equal(sensed[b, r], cm.sensed)
            ys, xs = np.nonzero(before[b, r] != cm.sensed)
            y0, y1, x0, x1 = box[b, r]
            assert ys.size and y0 <= ys.min() and ys.max() <= y1  # the box holds them
            assert x0 <= xs.min() and xs.max() <= x1
    assert cleared > 20
    # the same scan again: the layer stays, though a mark cleared by another beam and
    # marked again is reported (update() then finds no cost change)
    again = sensed.copy()
    obstacle_layer.mark_and_clear(sensed.view(np.uint8), blind, ranges, sensor, dirs,
                                  obstacle_layer.empty_boxes(B, R, frame.shape),
                                  obstacle_layer.marked_boxes(sensed.view(np.uint8)),
                                  frame.resolution, 3.5, 3.0, 3.5)
    np.testing.assert_array_equal(sensed, again)
    # nothing sensed, no returns: no change reported
    sensed[...] = False
    box = obstacle_layer.empty_boxes(B, R, frame.shape)
    obstacle_layer.mark_and_clear(sensed.view(np.uint8), blind, np.full_like(ranges, np.inf),
                                  sensor, dirs, box, obstacle_layer.marked_boxes(
                                      sensed.view(np.uint8)), frame.resolution, 3.5, 3.0, 3.5)
    assert (box[..., 1] == -1).all() and not sensed.any()


def _least_box(layer: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(layer)
    if not ys.size:
        return (layer.shape[0], -1, layer.shape[1], -1)
    return (int(ys.min()), int(ys.max()), int(xs.min()), int(xs.max()))


def test_shrink_boxes_finds_the_least_box_of_the_marks():
    """kernels.costmap.shrink_boxes: from any box that holds a robot's marks (the whole
    grid, a loose one, the least one itself) to the least one, and to (H, -1, W, -1)
    for a robot without marks; a box given for no marks at all may be empty."""
    from taiphero.core import backend
    from taiphero.kernels import costmap as obstacle_layer

    backend.init()
    gen = np.random.default_rng(3)
    B, R, H, W = 3, 4, 40, 57
    sensed = np.zeros((B, R, H, W), np.uint8)
    for b in range(B):
        for r in range(R):
            k = int(gen.integers(0, 4))  # 0: none; 1: a lone cell; more: patches
            for _ in range(k):
                y, x = int(gen.integers(0, H)), int(gen.integers(0, W))
                sensed[b, r, y:y + int(gen.integers(1, 6)), x:x + int(gen.integers(1, 6))] = 1
    sensed[0, 0] = 0
    sensed[0, 1, H - 1, W - 1] = 1  # a corner
    sensed[0, 2, 0, 0] = 1
    want = np.array([[_least_box(sensed[b, r]) for r in range(R)] for b in range(B)])
    for how in ("grid", "loose", "least"):
        box = np.empty((B, R, 4), np.int32)
        for b in range(B):
            for r in range(R):
                y0, y1, x0, x1 = want[b, r]
                if how == "grid":
                    box[b, r] = (0, H - 1, 0, W - 1)
                elif y1 < 0:  # no marks: any box, the empty one too
                    box[b, r] = (H, -1, W, -1)
                elif how == "loose":
                    box[b, r] = (max(y0 - int(gen.integers(0, 9)), -3),
                                 min(y1 + int(gen.integers(0, 9)), H + 2),
                                 max(x0 - int(gen.integers(0, 9)), -3),
                                 min(x1 + int(gen.integers(0, 9)), W + 2))
                else:
                    box[b, r] = want[b, r]
        obstacle_layer.shrink_boxes(sensed, box)
        np.testing.assert_array_equal(box, want, err_msg=how)
    np.testing.assert_array_equal(obstacle_layer.marked_boxes(sensed), want)


@pytest.mark.slow
def test_a_simulation_tracks_its_marks_as_reading_every_layer_would():
    """DriveSim keeps a box of each robot's marks from scan to scan (shrink_boxes)
    instead of reading every layer whole: in a crowd whose robots mark each other and
    reset their costmaps in recoveries, the layers, costs and poses are those of the
    same simulation given each layer's box read whole at every step, and the box it
    keeps always holds the marks."""
    from taiphero.engine.drive import DriveSim
    from taiphero.kernels import costmap as obstacle_layer
    from taiphero.robot.move_base import Status
    from taiphero.robot.nav_params import NavParams

    m = scenario_map(load_scenario("one"))
    start = [[(0.4 + 0.3 * i, 0.45 + 0.1 * (i % 2), 0.3 * i) for i in range(4)],
             [(3.0 + 0.3 * i, 1.2, math.pi / 2) for i in range(4)]]
    nav = NavParams(patience_s=1.0, max_recoveries=2, oscillation_timeout_s=4.0)
    kept, read = (DriveSim(m, start, seeds=[4, 5], nav=nav) for _ in range(2))
    rng = np.random.default_rng(4)
    x0, y0, x1, y1 = m.frame.bounds()
    recovered = 0
    for _ in range(300):
        goals = [(rng.random(), rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(3, 30))
                 for _ in range(8)]
        for sim in (kept, read):
            for nv, (u, gx, gy, timeout) in zip(sim._navs_flat, goals, strict=True):
                if nv.status is not Status.ACTIVE and u < 0.3:
                    nv.set_goal(gx, gy, sim.t, timeout_s=timeout)
        read._marked = obstacle_layer.marked_boxes(read.layers.sensed.view(np.uint8))
        kept.step()
        read.step()
        np.testing.assert_array_equal(kept.layers.sensed, read.layers.sensed)
        np.testing.assert_array_equal(kept.layers.cost, read.layers.cost)
        np.testing.assert_array_equal(kept.poses(), read.poses())
        least = obstacle_layer.marked_boxes(kept.layers.sensed.view(np.uint8))
        some = least[..., 1] >= 0
        assert (kept._marked[..., 0::2][some] <= least[..., 0::2][some]).all()
        assert (kept._marked[..., 1::2][some] >= least[..., 1::2][some]).all()
        recovered += int((kept.nav_state.n_phases > 0).sum())
    assert kept.layers.sensed.any() and recovered > 10


@pytest.mark.parametrize("unknown_is_lethal", [True, False])
def test_inflation_kernel_updates_every_costmap_as_update_does(unknown_is_lethal):
    """update_stack (kernels.inflation, all robots at once) = Costmap.update per robot:
    the same costs, changed cells and versions, for exact and loose boxes, for marks
    that change no lethal cell (on walls), and when a costmap is once updated by
    itself (its kernel's column distances then go stale)."""
    from taiphero.core import backend
    from taiphero.robot.costmap import CostmapStack, update_stack

    backend.init()
    occ = scenario_map(load_scenario("one"))
    h, w = occ.frame.shape
    B, R = 2, 3
    stack = CostmapStack(B, R, (h, w))
    ours = []
    for b in range(B):
        first = None
        for r in range(R):
            cm = Costmap(occ, unknown_is_lethal=unknown_is_lethal, stack=stack, at=(b, r),
                         like=first)
            first = first or cm
            ours.append(cm)
    ref = [Costmap(occ, unknown_is_lethal=unknown_is_lethal) for _ in range(B * R)]
    gen = np.random.default_rng(11)
    changed_total = 0
    for step in range(12):
        box = np.empty((B, R, 4), np.int32)
        box[...] = (h, -1, w, -1)
        for k, (cm, rc) in enumerate(zip(ours, ref, strict=True)):
            before = cm.sensed.copy()
            op = gen.integers(4)
            if op == 0:  # a blob (another robot)
                iy, ix = gen.integers(h), gen.integers(w)
                cm.sensed[max(iy - 3, 0):iy + 3, max(ix - 2, 0):ix + 4] = True
            elif op == 1:  # forget some
                ys, xs = np.nonzero(cm.sensed)
                if ys.size:
                    pick = gen.choice(ys.size, size=min(7, ys.size), replace=False)
                    cm.sensed[ys[pick], xs[pick]] = False
            elif op == 2:  # scattered marks
                cm.sensed[gen.integers(h, size=5), gen.integers(w, size=5)] = True
            else:  # marks on walls: the layer changes, no lethal cell does
                ys, xs = np.nonzero(cm.static_lethal & ~cm.sensed)
                pick = gen.choice(ys.size, size=4, replace=False)
                cm.sensed[ys[pick], xs[pick]] = True
            if step == 11 and k == 1:  # a blob in open space, by Costmap.update below
                cm.sensed[h // 2 - 3:h // 2 + 3, w // 2 - 3:w // 2 + 3] ^= True
            rc.sensed[...] = cm.sensed
            ys, xs = np.nonzero(before != cm.sensed)
            if ys.size:
                loose = int(gen.integers(0, 4))  # a box may hold unchanged cells too
                window = (ys.min() - loose, ys.max() + loose, xs.min() - loose,
                          xs.max() + loose)
                if step == 11 and k == 1:
                    cm.update(window)
                else:
                    box[k // R, k % R] = window
                rc.update(window)
        versions = [cm.version for cm in ours]
        changes = update_stack(stack, ours, box, slots=4)  # slots 0, 1 take two robots
        for k, (cm, rc) in enumerate(zip(ours, ref, strict=True)):
            np.testing.assert_array_equal(cm.cost, rc.cost)
            assert cm.version == rc.version
            np.testing.assert_array_equal(cm.changed_since(versions[k]),
                                          rc.changed_since(versions[k]))
            assert changes.flat[k] == cm.changed_since(versions[k]).size
            for v in range(0, cm.version + 1, 3):  # against every cell, not its windows
                np.testing.assert_array_equal(cm.changed_since(v),
                                              np.flatnonzero(cm._changed_at > v))
        changed_total += int(changes.sum())
    assert changed_total > 1000
    for cm in ours:  # and the full recomputation agrees
        np.testing.assert_array_equal(cm.cost, full_cost(cm, occ, unknown_is_lethal))
    far = stack.pad + 1  # the kept column distances are those of each lethal mask
    for k, cm in enumerate(ours):
        lethal = cm.lethal()
        want = np.full(lethal.shape, far)
        for d in range(far - 1, -1, -1):
            near = lethal.copy()
            near[d:] |= lethal[:h - d]
            near[:h - d] |= lethal[d:]
            want[near] = d
        assert stack.column_ok[k] == 1
        np.testing.assert_array_equal(stack.column[k // R, k % R], want)


@pytest.mark.parametrize("yaw", [0.0, 0.3])
def test_cost_at_point_is_cost_at(yaw):
    """The controller's scalar lookup = the vectorized one, on and off the grid."""
    frame = GridFrame(90, 70, 0.05, (-1.0, -0.5, yaw))
    data = np.zeros(frame.shape, np.int8)
    data[20:30, 40:50] = 100
    data[50:52, :] = -1
    cm = Costmap(OccupancyMap(data, frame), unknown_is_lethal=False)
    gen = np.random.default_rng(2)
    xs, ys = gen.uniform(-2.5, 4.5, 3000), gen.uniform(-2.0, 4.5, 3000)
    want = cm.cost_at(xs, ys)
    got = [cm.cost_at_point(x, y) for x, y in zip(xs, ys, strict=True)]
    assert got == want.tolist()
    assert {LETHAL, NO_INFORMATION, 0} <= set(got)
