"""The pheromone sensor (thesis 2.3.1, eq. 2.1-2.4): per-robot sector sums.

For robot r of world b with cell (i_r, j_r) and heading phi_r (grid frame), a
cell (i, j) belongs to sector l when c*|(i, j) - (i_r, j_r)| <= r (eq. 2.1) and
its bearing lies within [phi_r - phi/2 + l*phi/n, phi_r - phi/2 + (l+1)*phi/n]
(eq. 2.2, both ends inclusive, so a cell on a boundary counts for both sectors).
Sector 0 is the rightmost (clockwise-most), n-1 the leftmost. Bearings use the
usual atan2(dy, dx) from the x axis (the thesis's printed atan2(i - i_r, j - j_r)
swaps the axes of its own i = x, j = y); the robot's own cell has no bearing and
is left out. Distances and angles are float64 so that the numpy reference agrees
exactly, boundaries included.
"""

import functools
import math

import numpy as np
import taichi as ti

from taiphero.kernels.launch import kernel, one_thread

# Inclusive boundaries with a little slack, so a cell whose bearing equals a
# boundary in exact arithmetic is not lost to float rounding.
ANGLE_EPS = 1e-9


@kernel
def _sector_sums(maps: ti.template(), pose: ti.types.ndarray(ndim=3),
                 out: ti.types.ndarray(ndim=3), bearing: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 reach: ti.i32, reach2: ti.f64, view: ti.f64, per_robot: ti.template(),
                 serial: ti.template()):
    H, W = maps.shape[2], maps.shape[3]
    n = out.shape[2]
    width = view / n
    # the view's bounds as the sector loop below writes them for its first sector
    # (-0.5 view + 0 width is -0.5 view exactly) and its last
    first, last = -0.5 * view, -0.5 * view + (n - 1) * width
    two_pi = ti.f64(2.0 * math.pi)  # a bare Python float would be an f32 constant here
    ti.loop_config(serialize=ti.static(serial or one_thread()))
    for b, r in ti.ndrange(out.shape[0], out.shape[1]):
        for l in range(n):
            out[b, r, l] = 0.0
        m = 0
        if ti.static(per_robot):
            m = r
        ix = ti.cast(ti.floor(pose[b, r, 0]), ti.i32)
        iy = ti.cast(ti.floor(pose[b, r, 1]), ti.i32)
        heading = ti.cast(pose[b, r, 2], ti.f64)
        for dy in range(-reach, reach + 1):  # nested, not ndrange: no division per cell
            for dx in range(-reach, reach + 1):
                y = iy + dy
                x = ix + dx
                d2 = ti.cast(dx * dx + dy * dy, ti.f64)
                if (dx != 0 or dy != 0) and d2 <= reach2 and 0 <= y < H and 0 <= x < W:
                    rel = bearing[dy + reach, dx + reach] - heading
                    rel = rel - two_pi * ti.floor((rel + 0.5 * two_pi) / two_pi)
                    # outside the view (behind a 180-degree sensor: half the disc) no
                    # sector takes the cell
                    if first - ANGLE_EPS <= rel <= last + width + ANGLE_EPS:
                        p = maps[b, m, y, x]
                        for l in range(n):
                            lo = -0.5 * view + l * width
                            if lo - ANGLE_EPS <= rel <= lo + width + ANGLE_EPS:
                                out[b, r, l] += p


@functools.lru_cache(maxsize=8)
def _bearings(reach: int) -> np.ndarray:
    """atan2(dy, dx) of every cell offset within reach, float64 (2 reach + 1)^2: one
    table instead of an atan2 per cell and robot, and numpy's values, as the reference."""
    d = np.arange(-reach, reach + 1, dtype=np.float64)
    table = np.arctan2(d[:, None], d[None, :])
    table.flags.writeable = False
    return table


def sector_params(radius_m: float, resolution: float, angle_deg: float):
    """(reach in cells, squared radius in cells, viewing angle in rad) for the kernel."""
    reach2 = (radius_m / resolution) ** 2 + 1e-9  # eq. 2.1 is inclusive
    return int(math.floor(math.sqrt(reach2))), reach2, math.radians(angle_deg)


def sector_sums(maps, pose, out, radius_m: float, resolution: float,
                angle_deg: float = 180.0, per_robot: bool = False) -> None:
    """Fill out[b, r, l] with the pheromone sum of sector l ahead of robot r.

    maps: pheromone field (B, M, H, W); robots read maps[b, 0] (the broadcast
    central map) or, with per_robot, their own copy maps[b, r].
    pose: float32 (B, R, 3) continuous cell coordinates and grid-frame heading.
    out: float32 (B, R, n_sectors), overwritten.
    """
    if not 0 < angle_deg <= 360:
        raise ValueError(f"viewing angle must be in (0, 360] degrees, not {angle_deg}")
    reach, reach2, view = sector_params(radius_m, resolution, angle_deg)
    B, R = out.shape[0], out.shape[1]
    serial = B * R * (2 * reach + 1) ** 2 < 200_000
    _sector_sums(maps, pose, out, _bearings(reach), reach, reach2, view, bool(per_robot),
                 serial)


def sector_bounds(n: int, angle_deg: float) -> np.ndarray:
    """(n, 2) start and end bearings of each sector relative to the heading, rad."""
    view = math.radians(angle_deg)
    lo = -0.5 * view + np.arange(n) * view / n
    return np.stack([lo, lo + view / n], axis=1)
