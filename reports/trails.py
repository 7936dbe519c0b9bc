"""Finding (b): does a sensed pheromone trail join home and the resource?

The thesis judges trail formation by eye on the density maps (4.4, 4.6). Here it is
measured on every central-map snapshot (pheromone.npz, every 10 s) after a run's
first detection. A cell is a *trail cell* when a robot standing on it would detect
pheromone: the pheromone summed over one sensor sector centred on the cell (the
cells within sensor.radius_m whose bearing lies within the sector's width,
sensor.angle_deg / sensor.sectors, of a direction; the best of WEDGE_DIRECTIONS
directions, the sensor's eq. 2.1-2.2 as taiphero.kernels.sectors reads them) reaches
behaviour.detection_threshold, and the cell is free. Home and a resource are
*joined* in a snapshot when one 8-connected set of trail cells and the two discs
(home's and the resource's radius) holds both discs. A run's figure is the share of
its post-detection snapshots (equally spaced, so the share of the time) in which
home and the resource are joined.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from taiphero.core.maps import OccupancyMap
from taiphero.reports.density import Place

WEDGE_DIRECTIONS = 24  # sector directions tried per cell (every 15 degrees)
TRAIL_SHARE = 0.5  # (b) holds: joined for at least half the post-detection time (median run)
ANGLE_EPS = 1e-9  # as the sensor kernel: sector boundaries are inclusive
EIGHT = np.ones((3, 3), bool)


def wedge_kernels(radius_m: float, resolution: float, angle_deg: float, sectors: int,
                  directions: int = WEDGE_DIRECTIONS) -> np.ndarray:
    """(directions, 2 reach + 1, 2 reach + 1) bool masks of one sensor sector pointing
    at 0, 360/directions, ... degrees; index [reach + dy, reach + dx]."""
    reach2 = (radius_m / resolution) ** 2 + 1e-9
    reach = int(math.floor(math.sqrt(reach2)))
    d = np.arange(-reach, reach + 1, dtype=np.float64)
    dy, dx = np.meshgrid(d, d, indexing="ij")
    inside = (dx * dx + dy * dy <= reach2) & ((dx != 0) | (dy != 0))
    bearing = np.arctan2(dy, dx)
    half = 0.5 * math.radians(angle_deg) / sectors
    out = np.zeros((directions, 2 * reach + 1, 2 * reach + 1), bool)
    for k in range(directions):
        rel = bearing - 2 * math.pi * k / directions
        rel = rel - 2.0 * math.pi * np.floor((rel + math.pi) / (2.0 * math.pi))
        out[k] = inside & (rel >= -half - ANGLE_EPS) & (rel <= half + ANGLE_EPS)
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int, int]]:
    """The runs of True cells along each row of a 2D mask: (row, first, last)."""
    out = []
    for i, row in enumerate(mask):
        d = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
        out += [(i, int(a), int(b) - 1)
                for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)]
    return out


def sensed_level(maps: np.ndarray, kernels: np.ndarray) -> np.ndarray:
    """(S, H, W): per cell, the largest pheromone sum of any wedge centred on it (cells
    off the map count 0), exact for integer maps.

    A wedge's sum is the sum over its runs of cells along a row (or a column, whichever
    gives fewer runs), each the difference of two prefix sums. Integer maps are summed
    in integers: uint16 when every wedge's sum stays below 2**16, where the prefix sums
    may wrap (a difference modulo 2**16 is still the run's sum), else int64.
    """
    maps = np.asarray(maps)
    if maps.ndim == 2:
        maps = maps[None]
    s, h, w = maps.shape
    r = kernels.shape[1] // 2
    if maps.dtype.kind in "iub":
        cells = int(kernels.reshape(len(kernels), -1).sum(axis=1).max(initial=0))
        small = maps.min(initial=0) >= 0 and cells * int(maps.max(initial=0)) < 2 ** 16
        dt = np.uint16 if small else np.int64
    else:
        dt = np.float64
    pad = np.zeros((s, h + 2 * r, w + 2 * r), dt)
    pad[:, r:r + h, r:r + w] = maps
    along_x = np.zeros((s, h + 2 * r, w + 2 * r + 1), dt)  # [.., j]: the sum left of j
    np.cumsum(pad, axis=2, dtype=dt, out=along_x[:, :, 1:])
    along_y = np.zeros((s, h + 2 * r + 1, w + 2 * r), dt)
    np.cumsum(pad, axis=1, dtype=dt, out=along_y[:, 1:, :])
    best = np.zeros((s, h, w), dt)
    acc = np.empty((s, h, w), dt)
    for k in kernels:
        rows, cols = _runs(k), _runs(k.T)
        acc[...] = 0
        # kernel index [i, j] is the offset (i - r, j - r) from the cell
        if len(rows) <= len(cols):
            for i, a, b in rows:
                np.add(acc, along_x[:, i:i + h, b + 1:b + 1 + w], out=acc)
                np.subtract(acc, along_x[:, i:i + h, a:a + w], out=acc)
        else:
            for j, a, b in cols:
                np.add(acc, along_y[:, b + 1:b + 1 + h, j:j + w], out=acc)
                np.subtract(acc, along_y[:, a:a + h, j:j + w], out=acc)
        np.maximum(best, acc, out=best)
    return np.rint(best.astype(np.float64))


def disc(occ: OccupancyMap, place: Place) -> np.ndarray:
    """Cells whose centre lies within the place's radius (at least its own cell)."""
    f = occ.frame
    cx, cy = np.meshgrid(np.arange(f.width) + 0.5, np.arange(f.height) + 0.5)
    x, y = f.cell_to_world(cx, cy)
    out = np.hypot(x - place.x, y - place.y) <= place.radius
    ix, iy = f.cell_of(place.x, place.y)
    if 0 <= iy < f.height and 0 <= ix < f.width:
        out[iy, ix] = True
    return out


def joined(trail: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether one 8-connected set of trail cells and the discs a and b holds both."""
    labels, _ = ndimage.label(trail | a | b, structure=EIGHT)
    return bool(np.intersect1d(labels[a], labels[b]).size)


def sensor(config: dict) -> tuple[float, float, int, float]:
    """(radius_m, angle_deg, sectors, detection_threshold) of a run's config.json, the
    simulator's defaults (taiphero.core.config) for what it lacks."""
    from taiphero.core.config import BehaviourConfig, SensorConfig

    s = config["scenario"]
    sen, bh = s.get("sensor", {}), s.get("behaviour", {})
    d, b = SensorConfig(), BehaviourConfig()
    return (float(sen.get("radius_m", d.radius_m)), float(sen.get("angle_deg", d.angle_deg)),
            int(sen.get("sectors", d.sectors)),
            float(bh.get("detection_threshold", b.detection_threshold)))


def trail_cells(maps: np.ndarray, config: dict, occ: OccupancyMap) -> np.ndarray:
    """(S, H, W) trail cells of snapshots under a run's config.json."""
    radius, angle, sectors, threshold = sensor(config)
    level = sensed_level(maps, wedge_kernels(radius, occ.frame.resolution, angle, sectors))
    return (level >= threshold) & occ.free_mask()[None]


def joined_share(t: np.ndarray, maps: np.ndarray, config: dict, occ: OccupancyMap,
                 home: Place, resource: Place, first: float | None, length: float
                 ) -> tuple[float | None, int]:
    """(share of snapshots with first <= t <= length in which home and resource are
    joined, snapshots counted); (None, 0) without a detection or snapshots after it."""
    if first is None:
        return None, 0
    keep = (t >= first - 1e-9) & (t <= length + 1e-9)
    if not keep.any():
        return None, 0
    a, b = disc(occ, home), disc(occ, resource)
    chunk = 64  # snapshots transformed at once
    picked = np.flatnonzero(keep)
    hits = 0
    for i in range(0, len(picked), chunk):
        part = maps[picked[i:i + chunk]]
        live = part.reshape(len(part), -1).max(axis=1) > 0
        if not live.any():
            continue
        cells = trail_cells(part[live], config, occ)
        hits += sum(joined(c, a, b) for c in cells)
    return hits / len(picked), len(picked)


DEFINITION = ("a cell is trail when a robot on it would detect pheromone: the sum over one "
              "sensor sector centred on it (radius {radius:g} m, {width:g} degrees wide, the "
              "best of {dirs} directions) reaches the detection threshold {thr:g}; home and "
              "a resource are joined when one 8-connected set of trail cells touches both "
              "discs; share of the snapshots (every 10 s) after the first detection")


def definition(config: dict) -> str:
    radius, angle, sectors, threshold = sensor(config)
    return DEFINITION.format(radius=radius, width=angle / sectors, dirs=WEDGE_DIRECTIONS,
                             thr=threshold)
