"""Log-odds occupancy-grid mapping: the gmapping node's map, from scans at believed poses.

In the thesis the robots run AMCL on a map that gmapping recorded while one robot
was driven around the arena, so the robots' map is slightly wrong while the world
(physics, laser) has the true walls. This module is the mapper;
taiphero.engine.tour drives the tour that feeds it.

- :func:`occupancy_from_scans` is classic log-odds occupancy-grid mapping (Thrun,
  Burgard and Fox, *Probabilistic Robotics*, table 9.1 and the inverse sensor
  model of table 9.2), on the grid of a given :class:`~taiphero.core.grid.GridFrame`.

Inverse sensor model (per scan, each cell updated at most once per scan):

- the cells a beam passes through up to its return are *free*: ``l_free = -0.4``;
  the traversal is exact (every cell the ray's segment enters, as the laser's own
  DDA walks them), not a Bresenham approximation, so an exact scan never clears a
  cell it did not cross;
- the return cell is the cell holding the point ``hit_depth`` (default half a
  cell) beyond the return, so a return on a wall's face (where the laser's DDA
  puts it) lands in the wall from whichever side the beam comes: *occupied*,
  ``l_occ = +0.85``; within one scan occupied wins over free (as costmap_2d);
- a beam without return (+inf, or a range >= range_max) clears up to
  ``max_clear_range`` (default range_max); -inf (too close) and NaN are skipped;
- log-odds start at 0 (p = 0.5) and are clamped to [-2.0, 3.5] (OctoMap's
  clamping thresholds p = 0.12 / 0.97), so a cell flips after a few contrary
  scans instead of never;
- output as nav2 map_saver's trinary map: p > 0.65 -> 100, p < 0.196 -> 0, else
  (including never observed) -> -1. With these values a cell needs 1 hit to be
  occupied and 4 free crossings (more if it was also hit) to be free.
"""

from __future__ import annotations

import math

import numpy as np

from taiphero.core.grid import GridFrame
from taiphero.core.laser import beam_kinds
from taiphero.core.maps import FREE, OCCUPIED, UNKNOWN, OccupancyMap

L_FREE = -0.4
L_OCC = 0.85
L_MIN = -2.0  # OctoMap clamping_thres_min 0.1192
L_MAX = 3.5  # OctoMap clamping_thres_max 0.971
OCCUPIED_THRESH = 0.65  # map_saver
FREE_THRESH = 0.196  # map_saver


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


# --- beams -> cells ----------------------------------------------------------------


def _traversed(x0, y0, ux, uy, length):
    """Cells each ray's segment [0, length) enters (a vectorized, exact grid walk).

    x0, y0: (N,) start in continuous cell coordinates; ux, uy: (N,) unit direction;
    length: (N,) in cells. Returns (ray index, ix, iy) of the start cell of every ray
    and of the cell entered at every crossing of a cell boundary before ``length``
    (a cell may repeat only where a ray passes exactly through a cell corner).
    """
    n = len(x0)
    ix0, iy0 = np.floor(x0).astype(np.int64), np.floor(y0).astype(np.int64)
    rays, xs, ys = [np.arange(n)], [ix0], [iy0]
    if n == 0:
        return rays[0], ix0, iy0
    for a0, b0, ua, ub, ia0, across in ((x0, y0, ux, uy, ix0, True),
                                        (y0, x0, uy, ux, iy0, False)):
        a1 = a0 + ua * length
        na = np.abs(np.floor(a1).astype(np.int64) - ia0)
        kmax = int(na.max())
        if kmax == 0:
            continue
        k = np.arange(kmax)[None, :]
        pos = ua[:, None] > 0
        bound = np.where(pos, ia0[:, None] + 1 + k, ia0[:, None] - k)  # boundary crossed
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (bound - a0[:, None]) / ua[:, None]
        keep = (k < na[:, None]) & (t < length[:, None])
        ray = np.broadcast_to(np.arange(n)[:, None], keep.shape)[keep]
        entered = np.where(pos, bound, bound - 1)[keep]
        other = np.floor(b0[ray] + ub[ray] * t[keep]).astype(np.int64)
        rays.append(ray)
        xs.append(entered if across else other)
        ys.append(other if across else entered)
    return np.concatenate(rays), np.concatenate(xs), np.concatenate(ys)


def log_odds_from_scans(frame: GridFrame, poses, scans, range_max: float, *,
                        angles=None, l_free: float = L_FREE, l_occ: float = L_OCC,
                        l_min: float = L_MIN, l_max: float = L_MAX,
                        max_clear_range: float | None = None, hit_depth: float | None = None,
                        chunk: int = 32) -> np.ndarray:
    """Log-odds occupancy (float64 (H, W), 0 = never observed) of scans from world poses.

    poses: (T, 3) world (x, y, theta) the robot believed it had at each scan;
    scans: (T, beams) ranges in metres (REP 117: +inf no return, -inf too close);
    angles: beam directions relative to the heading (default k * 2 pi / beams).
    See the module docstring for the sensor model. Scans are applied in order,
    ``chunk`` of them traced at once.
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    scans = np.asarray(scans, dtype=np.float64)
    if scans.ndim == 1:
        scans = scans[None]
    if scans.shape[0] != poses.shape[0]:
        raise ValueError(f"{poses.shape[0]} poses but {scans.shape[0]} scans")
    beams = scans.shape[1]
    if angles is None:
        angles = np.arange(beams) * (2.0 * math.pi / beams)
    angles = np.broadcast_to(np.asarray(angles, dtype=np.float64).ravel(), (beams,))
    if not range_max > 0:
        raise ValueError(f"range_max must be > 0, got {range_max!r}")
    if not (l_free < 0 < l_occ and l_min < 0 < l_max):
        raise ValueError("need l_free < 0 < l_occ and l_min < 0 < l_max")
    clear = float(range_max if max_clear_range is None else max_clear_range)
    res = frame.resolution
    depth = 0.5 * res if hit_depth is None else float(hit_depth)
    h, w = frame.shape
    logodds = np.zeros((h, w), dtype=np.float64)

    for c0 in range(0, len(poses), chunk):
        p = poses[c0:c0 + chunk]
        r = scans[c0:c0 + chunk]
        nt = len(p)
        noreturn, ret = beam_kinds(r, range_max)
        use = noreturn | ret
        if not use.any():
            continue
        scan_id = np.broadcast_to(np.arange(nt)[:, None], r.shape)[use]
        cx, cy = frame.world_to_cell(p[:, 0], p[:, 1])
        phi = frame.heading_to_grid(p[:, 2])[:, None] + angles[None, :]
        ux, uy = np.cos(phi)[use], np.sin(phi)[use]
        x0, y0 = cx[scan_id], cy[scan_id]
        is_ret = ret[use]
        length = np.where(is_ret, r[use], clear) / res
        # the window of the grid these rays can reach
        reach = float(length.max()) + depth / res + 2.0
        wx0 = max(int(math.floor(cx.min() - reach)), 0)
        wy0 = max(int(math.floor(cy.min() - reach)), 0)
        wx1 = min(int(math.ceil(cx.max() + reach)) + 1, w)
        wy1 = min(int(math.ceil(cy.max() + reach)) + 1, h)
        if wx1 <= wx0 or wy1 <= wy0:
            continue
        ww, wh = wx1 - wx0, wy1 - wy0

        def cells(ids, ix, iy, ww=ww, wh=wh, wx0=wx0, wy0=wy0):
            ix, iy = ix - wx0, iy - wy0
            ok = (ix >= 0) & (ix < ww) & (iy >= 0) & (iy < wh)
            return ids[ok], iy[ok] * ww + ix[ok]

        # free: every cell entered before the return (or up to the clearing range)
        ray, fx, fy = _traversed(x0, y0, ux, uy, length)
        free = np.zeros((nt, wh * ww), dtype=bool)
        free[cells(scan_id[ray], fx, fy)] = True
        # occupied: the cell hit_depth beyond each return; wins over free in a scan
        lh = length[is_ret] + depth / res
        ox = np.floor(x0[is_ret] + ux[is_ret] * lh).astype(np.int64)
        oy = np.floor(y0[is_ret] + uy[is_ret] * lh).astype(np.int64)
        occ = np.zeros((nt, wh * ww), dtype=bool)
        occ[cells(scan_id[is_ret], ox, oy)] = True
        delta = np.where(occ, l_occ, np.where(free, l_free, 0.0)).reshape(nt, wh, ww)
        win = logodds[wy0:wy1, wx0:wx1]
        for s in range(nt):
            np.clip(win + delta[s], l_min, l_max, out=win)
    return logodds


def occupancy_from_log_odds(frame: GridFrame, logodds, occupied_thresh: float = OCCUPIED_THRESH,
                            free_thresh: float = FREE_THRESH,
                            source: str | None = None) -> OccupancyMap:
    """Trinary map as map_saver writes it: p > occupied_thresh -> 100, p < free_thresh -> 0,
    else -1 (never-observed cells have log-odds 0, p = 0.5, and come out -1)."""
    lo = np.asarray(logodds, dtype=np.float64)
    data = np.full(lo.shape, UNKNOWN, dtype=np.int8)
    data[lo < _logit(free_thresh)] = FREE
    data[lo > _logit(occupied_thresh)] = OCCUPIED
    return OccupancyMap(data, frame, source)


def occupancy_from_scans(frame: GridFrame, poses, scans, range_max: float, *,
                         angles=None, l_free: float = L_FREE, l_occ: float = L_OCC,
                         l_min: float = L_MIN, l_max: float = L_MAX,
                         max_clear_range: float | None = None, hit_depth: float | None = None,
                         occupied_thresh: float = OCCUPIED_THRESH,
                         free_thresh: float = FREE_THRESH) -> OccupancyMap:
    """Occupancy-grid mapping of scans taken at known (believed) poses: a trinary
    OccupancyMap on ``frame`` (see :func:`log_odds_from_scans` and the module docstring)."""
    lo = log_odds_from_scans(frame, poses, scans, range_max, angles=angles, l_free=l_free,
                             l_occ=l_occ, l_min=l_min, l_max=l_max,
                             max_clear_range=max_clear_range, hit_depth=hit_depth)
    return occupancy_from_log_odds(frame, lo, occupied_thresh, free_thresh, source="mapping")
