"""Finding (b)'s trail measure and the small-multiple paths figures on hand-made maps."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from taiphero.core.grid import GridFrame
from taiphero.core.maps import OccupancyMap
from taiphero.reports.density import Place
from taiphero.reports.trails import (
    WEDGE_DIRECTIONS,
    disc,
    joined,
    joined_share,
    sensed_level,
    trail_cells,
    wedge_kernels,
)

HOME = Place("home", 0.5, 0.5, 0.3)
RES = Place("R", 3.5, 2.5, 0.3, 100.0)
CONFIG = {"scenario": {"sensor": {"radius_m": 0.5, "angle_deg": 180.0, "sectors": 5},
                       "behaviour": {"detection_threshold": 100.0}}}


def _map(wall=False) -> OccupancyMap:
    data = np.zeros((30, 40), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    if wall:
        data[:25, 20] = 100
    return OccupancyMap(data, GridFrame(40, 30, 0.1, (0.0, 0.0, 0.0)))


def _line(maps, value=60, gap=None):
    """A 3-cell-wide line of `value` from home to the resource, less the cells whose
    position along it lies in gap (a, b)."""
    for s in np.linspace(0, 1, 200):
        if gap and gap[0] < s < gap[1]:
            continue
        ix = int((HOME.x + s * (RES.x - HOME.x)) / 0.1)
        iy = int((HOME.y + s * (RES.y - HOME.y)) / 0.1)
        maps[iy - 1:iy + 2, ix - 1:ix + 2] = value
    return maps


def test_sensed_level_is_the_best_sensor_sector_of_the_reference_kernel():
    from taiphero.kernels.reference import sector_sums

    rng = np.random.default_rng(1)
    m = ((rng.random((14, 18)) < 0.3) * rng.integers(0, 100, (14, 18))).astype(np.float32)
    kernels = wedge_kernels(0.25, 0.05, 180.0, 5)
    level = sensed_level(m, kernels)[0]
    ys, xs = np.meshgrid(np.arange(14), np.arange(18), indexing="ij")
    best = np.zeros(m.shape)
    for k in range(WEDGE_DIRECTIONS):
        # a robot on each cell's centre heading 2 pi k / n: its middle sector (2 of 5)
        # is centred on the heading
        pose = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5,
                         np.full(xs.size, 2 * math.pi * k / WEDGE_DIRECTIONS)], 1)
        sums = sector_sums(m[None, None], pose[None].astype(np.float32), 5, 0.25, 0.05)
        best = np.maximum(best, sums[0, :, 2].reshape(m.shape))
    np.testing.assert_array_equal(level, best)


def _wedge_sums_by_cell(maps: np.ndarray, kernels: np.ndarray) -> np.ndarray:
    """The best wedge sum of every cell, adding each wedge's cells one by one."""
    s, h, w = maps.shape
    r = kernels.shape[1] // 2
    best = np.zeros((s, h, w))
    for k in kernels:
        total = np.zeros((s, h, w))
        for i, j in zip(*np.nonzero(k), strict=True):
            dy, dx = i - r, j - r
            y0, y1 = max(0, -dy), min(h, h - dy)  # the cells whose neighbour is on the map
            x0, x1 = max(0, -dx), min(w, w - dx)
            if y0 < y1 and x0 < x1:
                total[:, y0:y1, x0:x1] += maps[:, y0 + dy:y1 + dy, x0 + dx:x1 + dx]
        best = np.maximum(best, total)
    return best


@pytest.mark.parametrize("radius, top, dtype", [
    (0.5, 100, np.uint8),  # the maps' own range: summed in uint16, wrapping prefix sums
    (0.5, 255, np.uint8),
    (1.5, 255, np.uint8),  # wedges of over 257 cells: int64
    (0.5, 100, np.int32),
    (0.5, 100, np.float32),  # integer values in floats
])
def test_sensed_level_adds_every_cell_of_the_best_wedge(radius, top, dtype):
    rng = np.random.default_rng(7)
    maps = ((rng.random((3, 37, 29)) < 0.4) * rng.integers(0, top + 1, (3, 37, 29)))
    maps[0, 18, :] = top  # a full row: every prefix sum as large as it gets
    kernels = wedge_kernels(radius, 0.05, 180.0, 5)
    np.testing.assert_array_equal(sensed_level(maps.astype(dtype), kernels),
                                  _wedge_sums_by_cell(maps.astype(np.float64), kernels))


def test_a_cell_is_trail_when_a_sector_next_to_it_reaches_the_threshold():
    m = np.zeros((30, 40))
    m[15, 20] = 100
    cells = trail_cells(m, CONFIG, _map())[0]
    assert not cells[15, 20]  # the robot's own cell is no part of its sectors
    assert cells[15, 21] and cells[15, 25] and cells[19, 23]  # within 0.5 m
    assert cells[20, 20] and not cells[15, 26] and not cells[21, 20]  # 0.5 m inclusive
    high = {"scenario": {**CONFIG["scenario"], "behaviour": {"detection_threshold": 101.0}}}
    assert not trail_cells(m, high, _map()).any()
    assert cells.sum() == sum(np.hypot(dx, dy) <= 5 for dx in range(-5, 6)
                              for dy in range(-5, 6)) - 1


def test_joined_tells_a_whole_trail_from_a_broken_one():
    occ = _map()
    a, b = disc(occ, HOME), disc(occ, RES)
    whole = trail_cells(_line(np.zeros((30, 40))), CONFIG, occ)[0]
    broken = trail_cells(_line(np.zeros((30, 40)), gap=(0.3, 0.7)), CONFIG, occ)[0]
    assert joined(whole, a, b) and not joined(broken, a, b)
    # a gap shorter than the sensor's reach is bridged: a robot there still sees both ends
    bridged = trail_cells(_line(np.zeros((30, 40)), gap=(0.45, 0.55)), CONFIG, occ)[0]
    assert joined(bridged, a, b)
    # too weak to be sensed: 1 per cell, a sector holds about 30 cells
    assert not joined(trail_cells(_line(np.zeros((30, 40)), value=1), CONFIG, occ)[0], a, b)
    # a wall across the line cuts it (trail cells are free cells)
    walled = _map(wall=True)
    assert not joined(trail_cells(_line(np.zeros((30, 40))), CONFIG, walled)[0],
                      disc(walled, HOME), disc(walled, RES))


def test_joined_share_counts_the_snapshots_after_the_first_detection():
    occ = _map()
    whole, broken = _line(np.zeros((30, 40))), _line(np.zeros((30, 40)), gap=(0.3, 0.7))
    maps = np.stack([whole, np.zeros((30, 40)), whole, broken, whole, whole]).astype(np.uint8)
    t = np.arange(6) * 10.0
    # after 15 s: 20 (whole), 30 (broken), 40 (whole), 50 (whole, but past the 45 s run)
    assert joined_share(t, maps, CONFIG, occ, HOME, RES, 15.0, 45.0) == (2 / 3, 3)
    assert joined_share(t, maps, CONFIG, occ, HOME, RES, 10.0, 60.0) == (3 / 5, 5)
    assert joined_share(t, maps, CONFIG, occ, HOME, RES, None, 60.0) == (None, 0)
    assert joined_share(t, maps, CONFIG, occ, HOME, RES, 55.0, 60.0) == (None, 0)


def test_paths_grid_draws_each_run_in_its_own_block_by_quarter(tmp_path):
    from taiphero.reports.paths import (
        BLOCKS_WIDE_MAX,
        GAP_PX,
        LABEL_PX,
        TOP_PX,
        _panel_px,
        layout,
        paths_grid,
        paths_size,
    )

    assert layout(31) == (6, 6) and layout(3) == (2, 2) and layout(1) == (1, 1)
    assert layout(100)[0] == BLOCKS_WIDE_MAX
    occ = _map()
    t = np.arange(0.0, 41.0)
    x = 0.5 + 0.075 * t
    early = pd.DataFrame({"t": t[t <= 10], "robot": 0, "x": x[t <= 10], "y": 1.5})
    late = pd.DataFrame({"t": t[t >= 30], "robot": 0, "x": x[t >= 30], "y": 1.5})
    runs = [(0, early), (1, late), (2, early)]
    path = paths_grid("4.8", "one", occ, HOME, [RES], runs, 40.0, tmp_path / "p.png")
    img = cv2.imread(str(path))
    w, h = paths_size(occ, len(runs))
    assert img.shape == (h, w, 3)
    pw, ph = _panel_px(occ, len(runs))
    wide, _ = layout(len(runs))

    def has_path(k, q):
        bx, by = k % wide, k // wide
        left = GAP_PX + bx * (2 * pw + GAP_PX) + (q % 2) * pw
        top = TOP_PX + by * (2 * ph + LABEL_PX + GAP_PX) + LABEL_PX + (q // 2) * ph
        panel = img[int(top) + 2:int(top + ph) - 2, int(left) + 2:int(left + pw) - 2]
        b, g, r = (panel[..., i].astype(int) for i in range(3))  # BGR
        return bool(((b - r > 50) & (b - g > 20)).any())  # tab10's blue, anti-aliased

    assert [has_path(0, q) for q in range(4)] == [True, False, False, False]
    assert [has_path(1, q) for q in range(4)] == [False, False, False, True]
    assert [has_path(2, q) for q in range(4)] == [True, False, False, False]


@pytest.mark.parametrize("directions", [8, 24])
def test_wedges_cover_the_sensor_disc(directions):
    k = wedge_kernels(0.5, 0.05, 180.0, 5, directions)
    union = k.any(axis=0)
    d = np.arange(-10, 11)
    dy, dx = np.meshgrid(d, d, indexing="ij")
    disc_cells = (dx * dx + dy * dy <= 100) & ((dx != 0) | (dy != 0))
    assert not (union & ~disc_cells).any()
    # 36-degree wedges every 45 degrees leave gaps; every 15 degrees none
    assert union[disc_cells].all() == (directions == 24)
