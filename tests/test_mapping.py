"""Occupancy-grid mapping from scans, and the simulated gmapping tour (taiphero.robot.gmapping)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from taiphero.core.config import load_scenario
from taiphero.core.grid import GridFrame
from taiphero.core.maps import load_ros_map, save_ros_map
from taiphero.engine.tour import coverage_goals, mapping_tour
from taiphero.kernels import reference as ref
from taiphero.robot.gmapping import (
    _traversed,
    log_odds_from_scans,
    occupancy_from_scans,
)
from taiphero.world.arena import scenario_map


@pytest.fixture(scope="module")
def one():
    sc = load_scenario("one")
    return sc, scenario_map(sc)


def exact_scans(m, poses, beams=360, range_max=3.5):
    """Noise-free LDS scans (numpy reference laser) from world poses (T, 3)."""
    cx, cy = m.frame.world_to_cell(poses[:, 0], poses[:, 1])
    pc = np.stack([cx, cy, m.frame.heading_to_grid(poses[:, 2])], axis=-1)[None]
    occ = m.occupied_mask().astype(np.uint8)[None]
    return ref.scan(occ, pc.astype(np.float32), beams, m.frame.resolution,
                    range_max=range_max, sigma=0.0)[0]


def near(mask, k):
    return ndimage.binary_dilation(mask, np.ones((2 * k + 1, 2 * k + 1), bool))


def arena(m, home):
    """The true map's walls, and the wall cells that face the free space around home."""
    wall = m.occupied_mask()
    labels, _ = ndimage.label(m.free_mask())
    ix, iy = m.frame.cell_of(*home)
    free = labels == labels[iy, ix]
    return wall, wall & near(free, 1)


# --- the grid walk ---------------------------------------------------------------------


def test_traversal_is_exactly_the_cells_a_ray_enters():
    gen = np.random.default_rng(0)
    n = 300
    x0, y0 = gen.uniform(-5, 5, n), gen.uniform(-5, 5, n)
    phi = gen.uniform(-math.pi, math.pi, n)
    phi[:8] = np.arange(8) * math.pi / 4  # axis-parallel and diagonal rays too
    ux, uy = np.cos(phi), np.sin(phi)
    length = gen.uniform(0, 20, n)
    ray, ix, iy = _traversed(x0, y0, ux, uy, length)
    cx, cy = np.meshgrid(np.arange(-30, 30), np.arange(-30, 30))
    for i in range(n):
        # the part of [0, length) inside each cell, by the slab test
        with np.errstate(divide="ignore", invalid="ignore"):
            ax, bx = (cx - x0[i]) / ux[i], (cx + 1 - x0[i]) / ux[i]
            ay, by = (cy - y0[i]) / uy[i], (cy + 1 - y0[i]) / uy[i]
        if ux[i] == 0:
            inside = (cx <= x0[i]) & (x0[i] < cx + 1)
            ax, bx = np.where(inside, -np.inf, np.inf), np.full(cx.shape, np.inf)
        if uy[i] == 0:
            inside = (cy <= y0[i]) & (y0[i] < cy + 1)
            ay, by = np.where(inside, -np.inf, np.inf), np.full(cy.shape, np.inf)
        enter = np.maximum.reduce([np.minimum(ax, bx), np.minimum(ay, by), np.zeros_like(ax)])
        leave = np.minimum.reduce([np.maximum(ax, bx), np.maximum(ay, by),
                                   np.full(ax.shape, length[i])])
        chord = leave - enter
        got = set(zip(ix[ray == i].tolist(), iy[ray == i].tolist(), strict=True))
        must = set(zip(cx[chord > 1e-9].tolist(), cy[chord > 1e-9].tolist(), strict=True))
        may = set(zip(cx[chord >= -1e-9].tolist(), cy[chord >= -1e-9].tolist(), strict=True))
        assert must <= got <= may, i


# --- occupancy_from_scans --------------------------------------------------------------


def test_exact_scans_reproduce_the_true_walls(one):
    sc, m = one
    home = (sc.home.x, sc.home.y)
    goals = coverage_goals(m, home, 6)
    poses = np.concatenate([[home], goals])
    poses = np.repeat(poses, 4, axis=0)  # 4 scans per place, turning by 90 deg
    theta = np.tile(np.arange(4) * math.pi / 2 + 0.1, len(poses) // 4)
    poses = np.column_stack([poses, theta])
    scans = exact_scans(m, poses)
    rec = occupancy_from_scans(m.frame, poses, scans, 3.5)
    assert rec.frame == m.frame
    wall, facing = arena(m, home)
    known = rec.data >= 0
    agree = ((rec.data == 100) & wall) | ((rec.data == 0) & m.free_mask())
    assert agree[known].mean() > 0.97
    assert not ((rec.data == 0) & wall).any()  # an exact scan never clears a wall
    assert ((rec.data == 100) & ~wall).sum() <= 0.01 * (rec.data == 100).sum()
    assert (rec.data[facing] == 100).mean() > 0.9
    assert (m.free_mask() & (rec.data == 0)).sum() > 0.95 * m.free_mask().sum()

    # one free cell seen through, one wall cell hit, one cell nobody saw
    ix, iy = m.frame.cell_of(*home)
    assert rec.data[iy, ix] == 0
    k = 180  # the first scan's beam 180, from home towards the left wall
    r, a = float(scans[0, k]), 0.1 + k * 2 * math.pi / 360
    hx, hy = m.frame.cell_of(home[0] + (r + 0.025) * math.cos(a),
                             home[1] + (r + 0.025) * math.sin(a))
    assert wall[hy, hx] and rec.data[hy, hx] == 100
    assert rec.data[0, 0] == -1  # outside the room
    behind = wall & ~facing  # the outer layer of the 2-cell walls
    assert behind.any() and (rec.data[behind] == -1).mean() > 0.9


def test_sensor_model_details():
    frame = GridFrame(40, 20, 0.05)
    pose = np.array([[0.525, 0.525, 0.0]])  # centre of cell (10, 10), facing +x
    one = lambda r: log_odds_from_scans(frame, pose, [[r]], 3.5, l_min=-9, l_max=9)  # noqa: E731
    lo = one(0.49)  # a return in cell 20: cells 10..19 free, cell 20 occupied
    np.testing.assert_allclose(lo[10, 10:20], -0.4)
    assert lo[10, 20] == pytest.approx(0.85)
    assert np.count_nonzero(lo) == 11
    lo = one(np.inf)  # no return: clears to range_max, off the grid past cell 39
    np.testing.assert_allclose(lo[10, 10:], -0.4)
    assert np.count_nonzero(lo) == 30
    assert np.count_nonzero(one(3.5)) == 30  # a range >= range_max counts as no return
    assert not one(-np.inf).any() and not one(np.nan).any()
    lo = log_odds_from_scans(frame, pose, [[np.inf]], 3.5, max_clear_range=0.2)
    assert np.count_nonzero(lo) == 5
    # clamping, and occupied wins over free within one scan
    lo = log_odds_from_scans(frame, np.repeat(pose, 10, 0), np.full((10, 1), 0.49), 3.5)
    assert lo[10, 12] == pytest.approx(-2.0) and lo[10, 20] == pytest.approx(3.5)
    two = log_odds_from_scans(frame, pose, [[0.49, 0.49]], 3.5,
                              angles=[0.0, 0.0])
    assert two[10, 20] == pytest.approx(0.85) and two[10, 15] == pytest.approx(-0.4)
    # a rotated grid: the world pose and heading are converted into it
    rot = GridFrame(40, 20, 0.05, (1.0, 1.0, math.pi / 2))
    x, y = rot.cell_center(10, 10)
    lo = log_odds_from_scans(rot, [[x, y, math.pi / 2]], [[0.49]], 3.5)
    assert lo[10, 20] == pytest.approx(0.85) and lo[10, 15] == pytest.approx(-0.4)


def test_chunks_and_trinary_thresholds():
    frame = GridFrame(60, 60, 0.05)
    gen = np.random.default_rng(1)
    poses = np.column_stack([gen.uniform(0.5, 2.5, (50, 2)), gen.uniform(-4, 4, 50)])
    scans = gen.uniform(0.1, 2.0, (50, 90))
    scans[gen.random(scans.shape) < 0.1] = np.inf
    scans[gen.random(scans.shape) < 0.05] = -np.inf
    a = log_odds_from_scans(frame, poses, scans, 3.5, chunk=1)
    b = log_odds_from_scans(frame, poses, scans, 3.5, chunk=7)
    np.testing.assert_array_equal(a, b)
    m = occupancy_from_scans(frame, poses, scans, 3.5)
    p = 1 / (1 + np.exp(-a))
    np.testing.assert_array_equal(m.data == 100, p > 0.65)
    np.testing.assert_array_equal(m.data == 0, p < 0.196)
    assert set(np.unique(m.data)) <= {-1, 0, 100}


# --- the tour --------------------------------------------------------------------------


def test_coverage_goals_are_far_apart_reachable_and_clear(one):
    sc, m = one
    goals = coverage_goals(m, (sc.home.x, sc.home.y), 8)
    assert goals.shape == (8, 2)
    assert m.is_free_at(goals[:, 0], goals[:, 1]).all()
    d = np.hypot(*(goals[:, None] - goals[None]).transpose(2, 0, 1))
    assert d[~np.eye(8, dtype=bool)].min() > 1.0
    np.testing.assert_array_equal(goals, coverage_goals(m, (sc.home.x, sc.home.y), 8))


@pytest.fixture(scope="module")
def tours(one):
    sc, m = one
    home = (sc.home.x, sc.home.y)
    gt = mapping_tour(m, home, seed=0, localization="ground_truth")
    odo = mapping_tour(m, home, seed=0, localization="odometry")
    return gt, odo


@pytest.mark.slow
def test_ground_truth_tour_recovers_the_walls(one, tours):
    sc, m = one
    (rec, info), _ = tours
    wall, facing = arena(m, (sc.home.x, sc.home.y))
    occ = rec.data == 100
    assert rec.frame == m.frame
    assert info["goals_reached"] == info["goals"] == 9
    assert info["scans"] > 400 and info["tour_length_m"] > 15
    assert info["sim_time_s"] < 300 and info["drift_end_m"] == 0.0
    assert (occ & near(wall, 1)).sum() >= 0.95 * occ.sum()
    assert (rec.data[facing] == 100).mean() > 0.9
    assert (facing & near(occ, 1)).sum() >= 0.98 * facing.sum()
    for x, y in [(sc.home.x, sc.home.y)] + [(r.x, r.y) for r in sc.resources]:
        assert rec.is_free_at(x, y)
    assert (rec.free_mask() & m.free_mask()).sum() > 0.95 * m.free_mask().sum()


@pytest.mark.slow
def test_odometry_tour_is_usable_but_not_exact(one, tours):
    sc, m = one
    (gt, _), (rec, info) = tours
    wall, facing = arena(m, (sc.home.x, sc.home.y))
    occ = rec.data == 100
    assert info["localization"] == "odometry" and info["alphas"] == (1e-4,) * 4
    assert 0.0 < info["drift_end_m"] < 0.15
    assert rec.is_free_at(sc.home.x, sc.home.y)
    assert (occ & near(wall, 2)).sum() >= 0.9 * occ.sum()
    assert (occ & near(wall, 3)).sum() >= 0.97 * occ.sum()
    assert (facing & near(occ, 2)).sum() >= 0.9 * facing.sum()
    assert (rec.data != gt.data).sum() > 10


@pytest.mark.slow
def test_same_seed_same_map_and_it_round_trips(one, tours, tmp_path):
    sc, m = one
    _, (rec, info) = tours
    again, info2 = mapping_tour(m, (sc.home.x, sc.home.y), seed=0, localization="odometry")
    np.testing.assert_array_equal(again.data, rec.data)
    assert info2["drift_end_m"] == info["drift_end_m"]
    path = save_ros_map(rec, tmp_path / "recorded.yaml")
    back = load_ros_map(path)
    np.testing.assert_array_equal(back.data, rec.data)
    assert back.frame == rec.frame


def test_bad_arguments(one):
    sc, m = one
    with pytest.raises(ValueError):
        mapping_tour(m, (sc.home.x, sc.home.y), drift=-1.0)
    with pytest.raises(ValueError):
        mapping_tour(m, (0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        mapping_tour(m, (sc.home.x, sc.home.y), localization="amcl")
    with pytest.raises(ValueError):
        log_odds_from_scans(m.frame, np.zeros((2, 3)), np.zeros((3, 4)), 3.5)
    with pytest.raises(ValueError):
        coverage_goals(m, (-0.2, -0.2), 3)  # outside the room


@pytest.fixture(scope="module")
def doorway(tmp_path_factory):
    """Scenario two's rooms joined by a 0.75 m-wide corridor: no cell in it is the
    coverage goals' 0.4 m from both walls, yet a Burger passes."""
    walls = [[0.0, 0.0, 4.2, 0.0], [4.2, 0.0, 4.2, 2.9], [4.2, 2.9, 3.7, 2.9],
             [2.9, 2.9, 0.0, 2.9], [0.0, 2.9, 0.0, 0.0], [2.9, 2.9, 2.9, 4.5],
             [3.7, 2.9, 3.7, 4.5], [0.8, 4.5, 2.9, 4.5], [3.7, 4.5, 5.9, 4.5],
             [5.9, 4.5, 5.9, 7.7], [5.9, 7.7, 0.8, 7.7], [0.8, 7.7, 0.8, 4.5]]
    path = tmp_path_factory.mktemp("doorway") / "doorway.toml"
    path.write_text(f'name = "doorway"\nduration_s = 60\n[map]\nwalls = {walls}\n'
                    '[home]\nx = 0.6\ny = 0.6\nradius = 0.3\n'
                    '[[resources]]\nname = "B"\nx = 5.3\ny = 7.1\nradius = 0.4\nquality = 100\n')
    sc = load_scenario(path)
    return sc, scenario_map(sc)


def test_coverage_goals_pass_a_doorway_narrower_than_their_clearance(doorway):
    sc, m = doorway
    goals = coverage_goals(m, (sc.home.x, sc.home.y), 8)
    upper = goals[:, 1] > 4.5
    assert 2 <= upper.sum() < 8  # both rooms are covered
    assert m.is_free_at(goals[:, 0], goals[:, 1]).all()
    np.testing.assert_array_equal(goals, coverage_goals(m, (sc.home.x, sc.home.y), 8))


@pytest.mark.slow
def test_the_tour_maps_the_room_beyond_a_doorway(doorway):
    sc, m = doorway
    rec, info = mapping_tour(m, (sc.home.x, sc.home.y), seed=0, localization="ground_truth")
    assert info["goals_reached"] == info["goals"]
    resource = sc.resources[0]
    assert rec.is_free_at(resource.x, resource.y)


def test_a_recorded_map_that_misses_a_resource_is_refused(monkeypatch):
    """Robots plan on the recorded map only: a resource it leaves unmapped would make a
    run that silently collects nothing, so the scenario is refused, naming the key."""
    from taiphero.core.errors import InputError
    from taiphero.core.maps import UNKNOWN, OccupancyMap
    from taiphero.engine import tour

    sc = load_scenario("two")
    true_map = scenario_map(sc)

    def half_tour(occ_map, start, seed=0):  # a tour that never passed the corridor
        data = occ_map.data.copy()
        _, iy = occ_map.frame.cell_of(0.0, 3.2)
        data[iy:] = UNKNOWN
        return OccupancyMap(data, occ_map.frame), {}

    monkeypatch.setattr(tour, "mapping_tour", half_tour)
    monkeypatch.setattr(tour, "_RECORDED", {})
    with pytest.raises(InputError) as info:
        tour.robots_map(sc, true_map)
    assert info.value.field == "localization.recorded_map"
    assert "resource B" in info.value.message and "recorded" in info.value.message
    # a map without home: the same key, the recorded map named at the end
    monkeypatch.setattr(tour, "mapping_tour", lambda occ_map, start, seed=0: (
        OccupancyMap(np.full_like(occ_map.data, UNKNOWN), occ_map.frame), {}))
    with pytest.raises(InputError) as info:
        tour.robots_map(sc, true_map)
    assert info.value.field == "localization.recorded_map"
    assert info.value.message.startswith("(0.6, 0.6) is too close to a wall for a robot")
    assert info.value.message.endswith("to plan on the true map)")
