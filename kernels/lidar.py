"""Simulated LDS-01 laser: grid raycasting (Amanatides-Woo DDA) with range noise.

Rays run in continuous cell coordinates of the occupancy grid (see taiphero.grid)
over an obstacle field (B, H, W) uint8, 1 = blocks the beam. A beam returns the
distance to the first blocking cell it enters, plus Gaussian noise from the
counter-based hash (world seed, scan counter, robot, beam): a world's scans
are the same whether it runs alone or in a batch. Readings follow REP 117: +inf for no return within
range_max (or a beam leaving the grid), -inf for a return closer than range_min.
The DDA runs in float64 so that the numpy reference finds the same cells.
"""

import functools
import math

import numpy as np
import taichi as ti
from taiphero.kernels import rng

_BIG = 1e30


# Beams per parallel task: the heading's cos/sin are computed once per chunk and
# each beam's direction is the chunk's rotation of a precomputed unit vector,
# which saves two float64 trig calls per ray.
CHUNK = 45
SERIAL_BELOW_RAYS = 4096


@ti.kernel
def _scan(occ: ti.template(), pose: ti.types.ndarray(ndim=3),
          dirs: ti.types.ndarray(dtype=ti.f64, ndim=2),
          out: ti.types.ndarray(dtype=ti.f32, ndim=3),
          resolution: ti.f64, range_min: ti.f64, range_max: ti.f64, sigma: ti.f64,
          seeds: ti.types.ndarray(dtype=ti.u32, ndim=1), counter: ti.u32,
          serial: ti.template()):
    H, W = occ.shape[1], occ.shape[2]
    n = out.shape[2]
    max_cells = range_max / resolution
    ti.loop_config(serialize=serial)
    for b, r, c in ti.ndrange(out.shape[0], out.shape[1], (n + CHUNK - 1) // CHUNK):
        x = ti.cast(pose[b, r, 0], ti.f64)
        y = ti.cast(pose[b, r, 1], ti.f64)
        h = ti.cast(pose[b, r, 2], ti.f64)
        ch = ti.cos(h)
        sh = ti.sin(h)
        for k in range(c * CHUNK, ti.min(c * CHUNK + CHUNK, n)):
            dx = ch * dirs[k, 0] - sh * dirs[k, 1]
            dy = sh * dirs[k, 0] + ch * dirs[k, 1]
            out[b, r, k] = ti.cast(_ray(occ, b, H, W, x, y, dx, dy, max_cells, resolution,
                                        range_min, range_max, sigma, seeds[b], counter, r, k),
                                   ti.f32)


@ti.func
def _ray(occ: ti.template(), b, H, W, x, y, dx, dy, max_cells, resolution, range_min, range_max,
         sigma, seed, counter, r, k):
    ix = ti.cast(ti.floor(x), ti.i32)
    iy = ti.cast(ti.floor(y), ti.i32)
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    tdx = ti.f64(_BIG) if dx == 0 else ti.abs(1.0 / dx)
    tdy = ti.f64(_BIG) if dy == 0 else ti.abs(1.0 / dy)
    tx = ti.f64(_BIG)
    if dx > 0:
        tx = (ix + 1 - x) / dx
    elif dx < 0:
        tx = (x - ix) / -dx
    ty = ti.f64(_BIG)
    if dy > 0:
        ty = (iy + 1 - y) / dy
    elif dy < 0:
        ty = (y - iy) / -dy
    t = ti.f64(0.0)
    hit = False
    while t <= max_cells and 0 <= ix < W and 0 <= iy < H:
        if occ[b, iy, ix] != 0:
            hit = True
            break
        if tx < ty:
            t = tx
            tx += tdx
            ix += sx
        else:
            t = ty
            ty += tdy
            iy += sy
    reading = ti.f64(ti.math.inf)
    d = t * resolution
    if hit and d <= range_max:
        if sigma > 0:
            d += sigma * rng.normal(rng.key4(seed, counter, r, k))
        reading = d
        if d < range_min:
            reading = -ti.f64(ti.math.inf)
        elif d > range_max:
            reading = ti.f64(ti.math.inf)
    return reading


def scan(occ, pose, out, resolution: float, range_min: float = 0.12, range_max: float = 3.5,
         sigma: float = 0.01, seeds=None, counter: int = 0, angle0: float = 0.0) -> None:
    """Cast out.shape[2] beams per robot, evenly over 360 deg from heading + angle0.

    pose: float32 (B, R, 3) continuous cell coordinates and grid-frame heading;
    out: float32 (B, R, beams), metres (REP 117 infinities), overwritten.
    seeds: uint32 (B,), one noise seed per world (default zeros); counter numbers
    the scan (e.g. the scan index) so each scan draws fresh noise.
    """
    if not 0 <= range_min < range_max:
        raise ValueError("need 0 <= range_min < range_max")
    seeds = world_seeds(out.shape[0], seeds)
    # the thread pool's hand-off costs more than a few robots' scans (measured)
    serial = out.shape[0] * out.shape[1] * out.shape[2] < SERIAL_BELOW_RAYS
    _scan(occ, pose, beam_directions(out.shape[2], angle0), out, resolution, range_min,
          range_max, sigma, seeds, counter & 0xFFFFFFFF, serial)


@functools.lru_cache(maxsize=16)
def _directions(n: int, angle0: float) -> np.ndarray:
    a = angle0 + np.arange(n) * (2.0 * math.pi / n)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    d.flags.writeable = False
    return d


def beam_directions(n: int, angle0: float = 0.0) -> np.ndarray:
    """(n, 2) float64 unit vectors of the beams relative to the heading."""
    return _directions(int(n), float(angle0))


def world_seeds(n_worlds: int, seeds=None) -> np.ndarray:
    """uint32 (n_worlds,) seeds: zeros by default, else the given ones (masked to 32 bits)."""
    if seeds is None:
        return np.zeros(n_worlds, np.uint32)
    seeds = np.asarray(seeds, dtype=np.uint64) & np.uint64(0xFFFFFFFF)
    if seeds.shape != (n_worlds,):
        raise ValueError(f"need one seed per world: shape ({n_worlds},), not {seeds.shape}")
    return seeds.astype(np.uint32)
