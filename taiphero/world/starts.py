"""Start poses: robots on a lattice around home, as many as fit with clearance,
and the check that points are clear of walls."""

from __future__ import annotations

import math

import numpy as np

from taiphero.core.maps import OccupancyMap


def clear_of_walls(occ_map: OccupancyMap, points, clearance: float) -> bool:
    """Whether every point (k, 2) lies in a free cell at least ``clearance`` m from
    any wall or unknown cell."""
    frame = occ_map.frame
    points = np.asarray(points, np.float64)
    ix, iy = frame.cell_of(points[:, 0], points[:, 1])
    if not frame.inside(ix, iy).all():
        return False
    return bool(_clear(occ_map, ix, iy, clearance).all())


def _clear(occ_map: OccupancyMap, ix, iy, clearance: float) -> np.ndarray:
    """Whether cells (ix, iy) are free and at least clearance m (plus a cell, for the
    cell's own extent) from any wall or unknown cell."""
    from scipy import ndimage

    res = occ_map.frame.resolution
    dist = ndimage.distance_transform_edt(occ_map.free_mask()) * res
    return dist[iy, ix] >= clearance + res


def grid_start_poses(
    occ_map: OccupancyMap,
    n: int,
    near: tuple[float, float],
    spacing: float = 0.35,
    clearance: float = 0.2,
    theta: float = 0.0,
) -> np.ndarray:
    """``n`` start poses (n, 3) on a square lattice of ``spacing`` metres in free
    space, at least ``clearance`` from any wall or unknown cell, nearest to
    ``near`` first (deterministic). Raises ValueError if the map has too few."""
    frame = occ_map.frame
    x0, y0, x1, y1 = frame.bounds()
    xs = np.arange(near[0] - math.floor((near[0] - x0) / spacing) * spacing, x1, spacing)
    ys = np.arange(near[1] - math.floor((near[1] - y0) / spacing) * spacing, y1, spacing)
    gx, gy = np.meshgrid(xs, ys)
    gx, gy = gx.ravel(), gy.ravel()
    ix, iy = frame.cell_of(gx, gy)
    ok = frame.inside(ix, iy)
    gx, gy, ix, iy = gx[ok], gy[ok], ix[ok], iy[ok]
    ok = _clear(occ_map, ix, iy, clearance)
    gx, gy = gx[ok], gy[ok]
    order = np.lexsort((gx, gy, np.hypot(gx - near[0], gy - near[1])))
    if len(order) < n:
        raise ValueError(f"only {len(order)} lattice points with {clearance} m clearance "
                         f"for {n} robots")
    sel = order[:n]
    return np.stack([gx[sel], gy[sel], np.full(n, float(theta))], axis=1)
