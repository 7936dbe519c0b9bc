"""path_smoothing: the any-angle path is straight where nothing is in the way, never
enters the inscribed zone and never costs more than D* Lite's grid path, measured by
integrating navfn's cell costs along it independently of the code under test."""

import math

import numpy as np
import pytest

from taiphero.robot.costmap import INSCRIBED, LETHAL, step_cost
from taiphero.robot.dstar_lite import DStarLite, plan_path
from taiphero.robot.path_smoothing import smooth_cells


def _line_cost(pts: np.ndarray, cost: np.ndarray, per_cell: int = 64) -> float:
    """The polyline's cost: navfn's cell cost integrated along it, finely sampled."""
    total = 0.0
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        length = math.hypot(*(b - a))
        n = max(int(math.ceil(length * per_cell)), 1)
        t = (np.arange(n) + 0.5) / n
        iy = np.rint(a[0] + t * (b[0] - a[0])).astype(int)
        ix = np.rint(a[1] + t * (b[1] - a[1])).astype(int)
        total += float(step_cost(cost[iy, ix]).sum()) * length / n
    return total


def _random_costmap(rng, shape=(60, 80)) -> np.ndarray:
    cost = np.zeros(shape, np.uint8)
    for _ in range(6):
        y, x = rng.integers(5, shape[0] - 5), rng.integers(5, shape[1] - 5)
        h, w = rng.integers(2, 8, size=2)
        cost[max(y - h - 3, 0):y + h + 3, max(x - w - 3, 0):x + w + 3] = np.maximum(
            cost[max(y - h - 3, 0):y + h + 3, max(x - w - 3, 0):x + w + 3], rng.integers(20, 200))
        cost[max(y - h - 1, 0):y + h + 1, max(x - w - 1, 0):x + w + 1] = INSCRIBED
        cost[y - h:y + h, x - w:x + w] = LETHAL
    return cost


def test_free_map_gives_the_straight_line():
    cost = np.zeros((40, 60), np.uint8)
    cells = np.array(plan_path(step_cost(cost), (3, 4), (31, 55)))
    assert len(np.unique(np.diff(cells, axis=0), axis=0)) == 2  # a diagonal and a straight run
    fine = smooth_cells(cells, cost)
    assert np.array_equal(fine[0], [3, 4]) and np.array_equal(fine[-1], [31, 55])
    # every point on the segment from start to goal
    d = np.array([28.0, 51.0])
    rel = fine - [3, 4]
    off = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / np.hypot(*d)
    assert off.max() < 1e-9
    assert np.hypot(*np.diff(fine, axis=0).T).max() <= 1.0 + 1e-12
    assert _line_cost(fine, cost) == pytest.approx(math.hypot(28, 51), rel=1e-6)
    assert _line_cost(fine, cost) < DStarLite(step_cost(cost), (31, 55)).path_cost(
        [tuple(c) for c in cells]) * 0.97  # octile overshoots by 6 % at this angle


@pytest.mark.parametrize("seed", range(8))
def test_never_costlier_and_never_inscribed(seed):
    rng = np.random.default_rng(seed)
    cost = _random_costmap(rng)
    free = np.argwhere(cost == 0)
    for _ in range(5):
        a, b = free[rng.integers(len(free), size=2)]
        path = plan_path(step_cost(cost), tuple(a), tuple(b))
        if path is None or len(path) < 3:
            continue
        cells = np.array(path)
        fine = smooth_cells(cells, cost)
        assert np.array_equal(fine[0], a) and np.array_equal(fine[-1], b)
        assert np.hypot(*np.diff(fine, axis=0).T).max() <= 1.0 + 1e-12
        # every point, and the line between them, stays out of the inscribed zone
        dense = np.concatenate([fine[:-1] + (fine[1:] - fine[:-1]) * t
                                for t in np.linspace(0, 1, 9)])
        iy, ix = np.rint(dense).astype(int).T
        assert (cost[iy, ix] < INSCRIBED).all()
        grid = DStarLite(step_cost(cost), tuple(b)).path_cost([tuple(c) for c in cells])
        # the smoother's own quarter-cell sampling may differ from the fine one by a
        # sliver of a cell at each crossing: allow 1 %
        assert _line_cost(fine, cost) <= grid * 1.01


def test_short_paths_are_kept():
    cost = np.zeros((5, 5), np.uint8)
    cells = np.array([[1, 1], [2, 2]])
    assert np.array_equal(smooth_cells(cells, cost), cells.astype(float))


def test_a_wall_between_keeps_the_detour():
    cost = np.zeros((30, 30), np.uint8)
    cost[0:22, 14:16] = LETHAL
    cost[0:23, 13:17] = np.maximum(cost[0:23, 13:17], INSCRIBED)
    cells = np.array(plan_path(step_cost(cost), (5, 5), (5, 25)))
    fine = smooth_cells(cells, cost)
    assert fine[:, 0].max() >= 23  # it still goes round the wall's end
    iy, ix = np.rint(fine).astype(int).T
    assert (cost[iy, ix] < INSCRIBED).all()


def test_a_start_in_the_inscribed_zone_is_left_but_the_rest_smoothed():
    cost = np.zeros((30, 40), np.uint8)
    cost[0:3, :] = INSCRIBED  # the robot stands pressed to the lower wall
    cells = [(2, 3), (3, 4)] + [(3 + k, 4 + k) for k in range(1, 20)] + \
        [(22, 23 + k) for k in range(1, 12)]
    fine = smooth_cells(np.array(cells), cost)
    assert np.array_equal(fine[0], [2, 3])
    assert (fine == [3, 4]).all(axis=1).any()  # the first step off the wall is kept
    assert not (fine == [22, 23]).all(axis=1).any()  # the corner at (22, 23) is cut
    assert fine[3:, 0].min() > 3  # and the rest is one straight line off the wall
    assert np.array_equal(fine[-1], [22, 34])


def test_the_scenario_key_reaches_move_base():
    from taiphero.core.scenario import NavigationConfig
    from taiphero.robot.nav_params import NavParams

    assert NavParams.from_config(NavigationConfig()).path_smoothing == "none"
    on = NavParams.from_config(NavigationConfig(path_smoothing="line_of_sight"))
    assert on.path_smoothing == "line_of_sight"
