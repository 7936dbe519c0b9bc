"""Simulated LDS-01 laser: grid raycasting (Amanatides-Woo DDA) with range noise.

Rays run in continuous cell coordinates of the occupancy grid (see taiphero.core.grid)
over an obstacle field (B, H, W) uint8, 1 = blocks the beam. A beam returns the
distance to the first blocking cell it enters or to the first other robot of
its world it meets, plus Gaussian noise from the counter-based hash (world seed,
scan counter, robot, beam): a world's scans are the same whether it runs alone
or in a batch. Readings follow REP 117: +inf for no return within range_max (or
a beam leaving the grid), -inf for a return closer than range_min. The DDA runs
in float64 with each boundary crossing in closed form, so that the numpy reference
finds the same cells, and so that a beam can jump over free cells: given the
walls' `clearance` (the free square around each cell), it takes that many steps
along its major axis at once and lands exactly where the cell-by-cell DDA would.

Robots are seen exactly, as oriented boxes (their footprint), not as cells. In
worlds of at most DIRECT_ROBOTS robots a beam tests every other robot directly
(its bounding circle, then its box). In bigger worlds two robot grids (B, H, W)
int32 hold, per cell, the largest and the smallest id (r + 1) of the robots whose
box (grown by half a cell diagonal) covers it; a beam that enters such a cell
tests those robots' boxes and stops once the DDA has passed the nearest box hit;
it jumps only by a clearance of walls and stamps together (RobotLayer's `clear`).
Only a cell touched by three robots' grown boxes at
once (three robots within 7 cm of one point) can hide the middle one there.
"""

import functools
import math

import cv2
import numpy as np
import taichi as ti

from taiphero.kernels import fields, rng
from taiphero.kernels.angles import beam_directions
from taiphero.kernels.launch import kernel, one_thread
from taiphero.kernels.rng import world_seeds

_BIG = 1e30
_NONE = 1 << 30  # 'no robot' in the smallest-id grid
_NO_ROBOTS, _DIRECT, _GRID = 0, 1, 2  # how a scan sees the other robots
# Up to this many robots a world, a beam tests every other robot's bounding circle
# (cheaper than reading two robot grids per cell, and the DDA may then skip free cells).
DIRECT_ROBOTS = 8
CLEARANCE_MAX = 255
# In worlds with a robot grid, the longest jump (cells): the clearance around each
# robot is lowered only this far out, so every jump must stay within it.
JUMP_NEAR_ROBOTS = 16
_HALF_DIAGONAL = 0.5 * math.sqrt(2.0)

# Beams per parallel task. Each beam's direction is the rotation of a precomputed
# unit vector by the robot's heading, whose cos/sin (as every robot's, for the box
# tests) come in computed once per scan: no trigonometry per ray.
CHUNK = 45
SERIAL_BELOW_RAYS = 4096


@ti.func
def _slab(t0, t1, hit, o, u, lo, hi):
    """Clip the ray's [t0, t1] to one axis' slab lo <= o + t u <= hi."""
    if u == 0:
        if o < lo or o > hi:
            hit = False
    else:
        a = (lo - o) / u
        b = (hi - o) / u
        t0 = ti.max(t0, ti.min(a, b))
        t1 = ti.min(t1, ti.max(a, b))
    return t0, t1, hit


@ti.func
def _box_hit(x, y, dx, dy, rx, ry, c, s, bx0, bx1, by0, by1):
    """Entry distance of the ray (x, y) + t (dx, dy) into the box [bx0, bx1] x [by0, by1]
    of a robot at (rx, ry) heading (cos, sin) = (c, s) (all in cells); _BIG when it
    misses."""
    t0, t1, hit = _slab(-ti.f64(_BIG), ti.f64(_BIG), True, c * (x - rx) + s * (y - ry),
                        c * dx + s * dy, bx0, bx1)
    t0, t1, hit = _slab(t0, t1, hit, -s * (x - rx) + c * (y - ry), -s * dx + c * dy, by0, by1)
    result = ti.f64(_BIG)
    if hit and t0 <= t1 and t1 >= 0:
        result = ti.max(t0, 0.0)
    return result


@ti.func
def _crossing(off, n, inv):
    """Distance along the ray to its n-th crossing of one axis' cell boundaries
    (closed form, so that a jump over free cells lands on the exact same values)."""
    return (off + ti.cast(n, ti.f64)) * inv


@ti.func
def _first_after(off, inv, guess, lo, hi, t, strict: ti.template()):
    """The first n in [lo, hi] whose crossing is later than t (strict) or not earlier
    than t: from a guess, settled by the exact crossings."""
    n = ti.cast(ti.min(ti.max(guess, ti.cast(lo, ti.f64)), ti.cast(hi, ti.f64)), ti.i32)
    if ti.static(strict):
        while n > lo and _crossing(off, n - 1, inv) > t:
            n -= 1
        while n < hi and _crossing(off, n, inv) <= t:
            n += 1
    else:
        while n > lo and _crossing(off, n - 1, inv) >= t:
            n -= 1
        while n < hi and _crossing(off, n, inv) < t:
            n += 1
    return n


@ti.func
def _robots_direct(pose: ti.template(), rot: ti.template(), box: ti.template(), b, r, x, y,
                   dx, dy, reach):
    """Entry distance into the nearest other robot of world b: each robot's bounding
    circle first, its box only when the beam meets the circle."""
    t_robot = ti.f64(_BIG)
    for o in range(pose.shape[1]):
        if o != r:
            rx = ti.cast(pose[b, o, 0], ti.f64)
            ry = ti.cast(pose[b, o, 1], ti.f64)
            qx, qy = rx - x, ry - y
            along = qx * dx + qy * dy
            perp = qx * dy - qy * dx
            if ti.abs(perp) <= reach and along >= -reach:
                t_robot = ti.min(t_robot, _box_hit(x, y, dx, dy, rx, ry, rot[b, o, 0],
                                                   rot[b, o, 1], box[0], box[1], box[2],
                                                   box[3]))
    return t_robot


@ti.func
def _ray(occ: ti.template(), hi: ti.template(), lo: ti.template(), pose: ti.template(),
         rot: ti.template(), box: ti.template(), robots: ti.template(),
         skip: ti.template(), b, r, H, W, x, y, dx, dy, max_cells, reach):
    """(distance in cells, hit) of one beam. With skip, occ is a clearance grid
    (see `clearance`) and the DDA jumps over each cell's free square at once."""
    ix0 = ti.cast(ti.floor(x), ti.i32)
    iy0 = ti.cast(ti.floor(y), ti.i32)
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    adx, ady = ti.abs(dx), ti.abs(dy)
    xmajor = adx >= ady
    invx = ti.f64(_BIG) if dx == 0 else 1.0 / adx
    invy = ti.f64(_BIG) if dy == 0 else 1.0 / ady
    offx = ti.f64(1.0)
    if dx > 0:
        offx = ix0 + 1 - x
    elif dx < 0:
        offx = x - ix0
    offy = ti.f64(1.0)
    if dy > 0:
        offy = iy0 + 1 - y
    elif dy < 0:
        offy = y - iy0
    nx, ny = 0, 0
    ix, iy = ix0, iy0
    tx = _crossing(offx, 0, invx)
    ty = _crossing(offy, 0, invy)
    t = ti.f64(0.0)
    t_robot = ti.f64(_BIG)
    if ti.static(robots == _DIRECT):
        t_robot = _robots_direct(pose, rot, box, b, r, x, y, dx, dy, reach)
    hit = False
    while t <= max_cells and 0 <= ix < W and 0 <= iy < H:
        if t > t_robot:
            break
        free = 0
        if ti.static(skip):
            c = ti.cast(occ[b, iy, ix], ti.i32)
            if c == 0:
                hit = True
                break
            free = c - 1
        elif occ[b, iy, ix] != 0:
            hit = True
            break
        if ti.static(robots == _GRID):
            for other in ti.static(range(2)):
                o = hi[b, iy, ix] - 1 if other == 0 else lo[b, iy, ix] - 1
                if 0 <= o < _NONE - 1 and o != r:
                    t_robot = ti.min(t_robot, _box_hit(
                        x, y, dx, dy, ti.cast(pose[b, o, 0], ti.f64),
                        ti.cast(pose[b, o, 1], ti.f64), rot[b, o, 0], rot[b, o, 1],
                        box[0], box[1], box[2], box[3]))
        if free > 0:
            # every cell within `free` rows and columns is free: take `free` steps
            # along the major axis at once (the minor one moves less), then count the
            # minor axis' crossings up to there (ties step rows first, as below)
            if xmajor:
                nx += free
                t = _crossing(offx, nx - 1, invx)
                ny = _first_after(offy, invy, ti.floor(t * ady - offy) + 1.0, ny,
                                  ny + free, t, True)
            else:
                ny += free
                t = _crossing(offy, ny - 1, invy)
                nx = _first_after(offx, invx, ti.ceil(t * adx - offx), nx, nx + free, t,
                                  False)
            ix = ix0 + sx * nx
            iy = iy0 + sy * ny
            tx = _crossing(offx, nx, invx)
            ty = _crossing(offy, ny, invy)
        elif tx < ty:
            t = tx
            nx += 1
            ix += sx
            tx = _crossing(offx, nx, invx)
        else:
            t = ty
            ny += 1
            iy += sy
            ty = _crossing(offy, ny, invy)
    if t_robot < ti.f64(_BIG) and (not hit or t_robot < t):
        t = t_robot
        hit = True
    return t, hit


@kernel
def _scan(occ: ti.template(), hi: ti.template(), lo: ti.template(),
          box: ti.types.ndarray(ndim=1),
          pose: ti.types.ndarray(ndim=3),
          rot: ti.types.ndarray(dtype=ti.f64, ndim=3),
          dirs: ti.types.ndarray(dtype=ti.f64, ndim=2),
          out: ti.types.ndarray(dtype=ti.f32, ndim=3),
          resolution: ti.f64, range_min: ti.f64, range_max: ti.f64, sigma: ti.f64,
          seeds: ti.types.ndarray(dtype=ti.u32, ndim=1), counter: ti.u32, reach: ti.f64,
          robots: ti.template(), skip: ti.template(), serial: ti.template()):
    H, W = occ.shape[1], occ.shape[2]
    n = out.shape[2]
    max_cells = range_max / resolution
    ti.loop_config(serialize=ti.static(serial or one_thread()))
    for b, r, c in ti.ndrange(out.shape[0], out.shape[1], (n + CHUNK - 1) // CHUNK):
        x = ti.cast(pose[b, r, 0], ti.f64)
        y = ti.cast(pose[b, r, 1], ti.f64)
        ch, sh = rot[b, r, 0], rot[b, r, 1]
        prefix = rng.key3(seeds[b], counter, r)
        for k in range(c * CHUNK, ti.min(c * CHUNK + CHUNK, n)):
            dx = ch * dirs[k, 0] - sh * dirs[k, 1]
            dy = sh * dirs[k, 0] + ch * dirs[k, 1]
            t, hit = _ray(occ, hi, lo, pose, rot, box, robots, skip, b, r, H, W, x, y, dx, dy,
                          max_cells, reach)
            reading = ti.f64(ti.math.inf)
            d = t * resolution
            if hit and d <= range_max:
                if sigma > 0:
                    d += sigma * rng.normal(rng.key_at(prefix, k))
                reading = d
                if d < range_min:
                    reading = -ti.f64(ti.math.inf)
                elif d > range_max:
                    reading = ti.f64(ti.math.inf)
            out[b, r, k] = ti.cast(reading, ti.f32)


@ti.func
def _stamp_square(pose: ti.template(), b, r, reach):
    """The cells [x0, x1] x [y0, y1] that `_stamp` may stamp for robot r of world b."""
    x = ti.cast(pose[b, r, 0], ti.f64)
    y = ti.cast(pose[b, r, 1], ti.f64)
    return (ti.cast(ti.floor(x - reach), ti.i32), ti.cast(ti.floor(x + reach), ti.i32),
            ti.cast(ti.floor(y - reach), ti.i32), ti.cast(ti.floor(y + reach), ti.i32))


@ti.func
def _around_square(pose: ti.template(), b, r, reach, cap, H, W):
    """The cells within `cap` of robot r's stamping square, clipped to the grid, as
    (y_lo, y_hi, x_lo, x_hi) ranges (hi exclusive), and the square itself."""
    x0, x1, y0, y1 = _stamp_square(pose, b, r, reach)
    return (ti.max(y0 - cap, 0), ti.min(y1 + cap + 1, H), ti.max(x0 - cap, 0),
            ti.min(x1 + cap + 1, W), x0, x1, y0, y1)


@kernel
def _stamp(hi: ti.template(), lo: ti.template(), pose: ti.types.ndarray(ndim=3),
           box: ti.types.ndarray(ndim=1), reach: ti.f64, clear: ti.template()):
    H, W = hi.shape[1], hi.shape[2]
    grow = ti.f64(_HALF_DIAGONAL)  # a cell whose square meets the box has its centre
    ti.loop_config(serialize=ti.static(one_thread()))
    for b, r in ti.ndrange(pose.shape[0], pose.shape[1]):  # within half a diagonal of it
        x = ti.cast(pose[b, r, 0], ti.f64)
        y = ti.cast(pose[b, r, 1], ti.f64)
        c = ti.cos(ti.cast(pose[b, r, 2], ti.f64))
        s = ti.sin(ti.cast(pose[b, r, 2], ti.f64))
        x0, x1, y0, y1 = _stamp_square(pose, b, r, reach)
        for iy in range(ti.max(y0, 0), ti.min(y1, H - 1) + 1):
            for ix in range(ti.max(x0, 0), ti.min(x1, W - 1) + 1):
                u = c * (ix + 0.5 - x) + s * (iy + 0.5 - y)
                v = -s * (ix + 0.5 - x) + c * (iy + 0.5 - y)
                if box[0] - grow <= u <= box[1] + grow and box[2] - grow <= v <= box[3] + grow:
                    if ti.static(clear):
                        if hi[b, iy, ix] == r + 1:
                            hi[b, iy, ix] = 0
                        if lo[b, iy, ix] == r + 1:
                            lo[b, iy, ix] = _NONE
                    else:  # atomics keep the result independent of thread order
                        ti.atomic_max(hi[b, iy, ix], r + 1)
                        ti.atomic_min(lo[b, iy, ix], r + 1)


@kernel
def _clear_around(walls: ti.types.ndarray(dtype=ti.u8, ndim=3), clear: ti.template(),
                  old: ti.types.ndarray(ndim=3),
                  pose: ti.types.ndarray(ndim=3), reach: ti.f64, cap: ti.i32,
                  first: ti.template()):
    """clear = the walls' clearance capped at `cap`, lowered within `cap` of each robot
    to the Chebyshev distance from its stamping square (a cell inside reads 1: no jump
    from there, the beam tests the robots stamped in it). Conservative: every cell
    within clear - 1 rows and columns holds no wall and no stamp. Only the squares
    around the robots' old poses are restored (first: the whole grid is set)."""
    B, H, W = clear.shape[0], clear.shape[1], clear.shape[2]
    if ti.static(first):
        ti.loop_config(serialize=ti.static(one_thread()))
        for b, y, x in ti.ndrange(B, H, W):
            clear[b, y, x] = ti.min(ti.cast(walls[b, y, x], ti.i32), cap)
    else:
        ti.loop_config(serialize=ti.static(one_thread()))
        for b, r in ti.ndrange(old.shape[0], old.shape[1]):
            ya, yb, xa, xb, _, _, _, _ = _around_square(old, b, r, reach, cap, H, W)
            for iy in range(ya, yb):
                for ix in range(xa, xb):
                    clear[b, iy, ix] = ti.min(ti.cast(walls[b, iy, ix], ti.i32), cap)
    ti.loop_config(serialize=ti.static(one_thread()))
    for b, r in ti.ndrange(pose.shape[0], pose.shape[1]):
        ya, yb, xa, xb, x0, x1, y0, y1 = _around_square(pose, b, r, reach, cap, H, W)
        for iy in range(ya, yb):
            for ix in range(xa, xb):
                d = ti.max(ti.max(x0 - ix, ix - x1), ti.max(y0 - iy, iy - y1))
                ti.atomic_min(clear[b, iy, ix], ti.max(d, 1))


class RobotLayer:
    """The robots of every world as the laser sees them, stamped into a robot grid.

    Owns the Taichi fields `hi` and `lo` (B, H, W) int32 (see the module docstring),
    made at the first update that stamps.
    The robots' boxes are their footprint [x0, x1, y0, y1] in the robot frame. Call
    `update(pose)` with the same pose array (B, R, 3, cell coordinates) that `scan`
    then gets: the scanning robots are the robots seen. Worlds of at most
    DIRECT_ROBOTS robots are not stamped: each beam tests the others directly.
    Given `walls` (the walls' `clearance`, (B, H, W)), each update of stamped worlds
    also makes `clear` (int32), a clearance of the walls and the stamps together
    (see _clear_around), so that their beams jump over free cells too.
    """

    def __init__(self, n_worlds: int, shape: tuple[int, int],
                 footprint_m: tuple[float, float, float, float], resolution: float,
                 walls: np.ndarray | None = None):
        # the grids are made at the first stamped update: Taichi never frees a field,
        # and a process may hold only so many (worlds of few robots need none)
        self._grid_shape = (n_worlds, *shape)
        self.hi = self.lo = self.clear = None
        self.box = np.asarray(footprint_m, np.float64) / resolution
        x0, x1, y0, y1 = footprint_m
        corner = max(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1))
        # the bounding circle plus one cell, so every cell the box touches is stamped
        self.reach = corner / resolution + 1.0
        self._last: np.ndarray | None = None
        self.direct = True
        self._walls = None if walls is None else np.ascontiguousarray(walls, np.uint8)

    def update(self, pose: np.ndarray) -> None:
        old = self._last
        if old is not None:
            _stamp(self.hi, self.lo, old, self.box, self.reach, True)
            self._last = None
        self.direct = pose.shape[1] <= DIRECT_ROBOTS
        if self.direct:
            return
        if self.hi is None:
            self.hi = fields.field(self, ti.i32, self._grid_shape)
            self.lo = fields.field(self, ti.i32, self._grid_shape)
            self.lo.fill(_NONE)
            if self._walls is not None:
                self.clear = fields.field(self, ti.i32, self._grid_shape)
        self._last = np.array(pose, dtype=np.float32)
        _stamp(self.hi, self.lo, self._last, self.box, self.reach, False)
        if self.clear is not None:
            _clear_around(self._walls, self.clear, self._last if old is None else old,
                          self._last, self.reach, JUMP_NEAR_ROBOTS, old is None)


_NO_BOX = np.zeros(4)


@functools.cache
def _no_robots():
    """Placeholder grids for scans that read no robot grid."""
    return ti.field(ti.i32, (1, 1, 1)), ti.field(ti.i32, (1, 1, 1))


def clearance(occ: np.ndarray) -> np.ndarray:
    """(B, H, W) uint8 grid for `scan`'s skipping DDA: 0 where occ blocks the beam,
    else 1 + the largest k such that every cell within k rows and k columns is free
    (cells off the grid count as free: a beam that leaves the grid ends anyway),
    capped at CLEARANCE_MAX."""
    occ = np.asarray(occ)
    out = np.empty(occ.shape, np.uint8)
    for b in range(occ.shape[0]):
        free = (occ[b] == 0).astype(np.uint8)
        if free.all():
            out[b] = CLEARANCE_MAX
            continue
        # chessboard distance to the nearest blocking cell: 1 next to it
        d = cv2.distanceTransform(free, cv2.DIST_C, 3)
        out[b] = np.minimum(d, CLEARANCE_MAX).astype(np.uint8)
    return out


def scan(occ, pose, out, resolution: float, range_min: float = 0.12, range_max: float = 3.5,
         sigma: float = 0.01, seeds=None, counter: int = 0, angle0: float = 0.0,
         robots: RobotLayer | None = None, clear=None) -> None:
    """Cast out.shape[2] beams per robot, evenly over 360 deg from heading + angle0.

    pose: float32 (B, R, 3) continuous cell coordinates and grid-frame heading;
    out: float32 (B, R, beams), metres (REP 117 infinities), overwritten.
    seeds: uint32 (B,), one noise seed per world (default zeros); counter numbers
    the scan (e.g. the scan index) so each scan draws fresh noise.
    robots: the other robots to see (a RobotLayer already updated to their poses).
    clear: occ's `clearance` as a Taichi field: the same readings, faster (free cells
    are jumped over). Worlds with stamped robots jump by the RobotLayer's own `clear`
    (walls and robots), where it has one, and walk cell by cell where not. occ may
    be None where every scan jumps (clear given, and a RobotLayer made with walls).
    """
    if not 0 <= range_min < range_max:
        raise ValueError("need 0 <= range_min < range_max")
    seeds = world_seeds(out.shape[0], seeds)
    # the thread pool's hand-off costs more than a few robots' scans (measured)
    serial = out.shape[0] * out.shape[1] * out.shape[2] < SERIAL_BELOW_RAYS
    mode = _NO_ROBOTS if robots is None else _DIRECT if robots.direct else _GRID
    hi, lo = (robots.hi, robots.lo) if mode == _GRID else _no_robots()
    box = robots.box if robots else _NO_BOX
    reach = robots.reach if robots else 0.0
    if mode == _GRID:
        clear = robots.clear
    skip = clear is not None
    if not skip and occ is None:
        raise ValueError("a scan without a clearance to jump by needs occ")
    heading = np.asarray(pose)[..., 2].astype(np.float64)
    rot = np.ascontiguousarray(np.stack([np.cos(heading), np.sin(heading)], axis=-1))
    _scan(clear if skip else occ, hi, lo, box, pose, rot, beam_directions(out.shape[2], angle0),
          out, resolution, range_min, range_max, sigma, seeds, counter & 0xFFFFFFFF, reach,
          mode, skip, serial)
