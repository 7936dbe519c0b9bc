"""The costmaps' obstacle layer: every robot's laser scan marked and cleared at once.

The same cells as taiphero.robot.costmap.Costmap.mark_and_clear (costmap_2d's
ObstacleLayer with raytraceLine / bresenham2D), for all robots of all worlds in
one launch instead of one numpy pass per robot. `sensed` is (B, R, H, W) uint8,
one obstacle layer per robot (the Costmaps' own `sensed` arrays are views of it);
`blind` (B, H, W) uint8 the cells of each world's robot map where a mark is
dropped (inside a wall's inscribed zone, see Costmap); `marked` (B, R, 4) a box
holding each robot's marked cells (`marked_boxes` reads the whole layer for the
least one, `shrink_boxes` only inside a box known to hold them), outside which a
beam has nothing to clear: a larger box gives the same layer. `sensor` holds each
robot's scan origin in continuous cell coordinates and the cosine and sine of its
grid-frame heading, float64 (`sensor_rows`), `dirs` each beam's (cos, sin) in the
robot frame (lidar's `beam_directions`), as Costmap computes them. `box` (B, R, 4)
int32, (y_min, y_max, x_min, x_max) on entry (H, -1, W, -1), grows to hold
every cell whose layer value changed, so that only those robots recompute their
inflation, and only there.
"""

import numpy as np
import taichi as ti

from taiphero.kernels.launch import kernel, one_thread


@ti.func
def _sign(v):
    return 1 if v > 0 else (-1 if v < 0 else 0)


@ti.func
def _touch(box: ti.template(), b: ti.i32, r: ti.i32, y: ti.i32, x: ti.i32):
    ti.atomic_min(box[b, r, 0], y)
    ti.atomic_max(box[b, r, 1], y)
    ti.atomic_min(box[b, r, 2], x)
    ti.atomic_max(box[b, r, 3], x)


def sensor_rows(cx, cy, heading) -> np.ndarray:
    """(..., 4) float64 `sensor` rows: cell coordinates, cos and sin of the heading."""
    heading = np.asarray(heading, np.float64)
    return np.ascontiguousarray(np.stack([cx, cy, np.cos(heading), np.sin(heading)], axis=-1),
                                np.float64)


def marked_boxes(sensed: np.ndarray) -> np.ndarray:
    """(B, R, 4) int32 (y_min, y_max, x_min, x_max) of each robot's marked cells in
    sensed (B, R, H, W); (H, -1, W, -1) where none: only there can a beam clear."""
    B, R, H, W = sensed.shape
    rows = sensed.any(axis=3)
    cols = sensed.any(axis=2)
    box = empty_boxes(B, R, (H, W))
    some = rows.any(axis=2)
    box[..., 0] = np.where(some, rows.argmax(axis=2), H)
    box[..., 1] = np.where(some, H - 1 - rows[..., ::-1].argmax(axis=2), -1)
    box[..., 2] = np.where(some, cols.argmax(axis=2), W)
    box[..., 3] = np.where(some, W - 1 - cols[..., ::-1].argmax(axis=2), -1)
    return box


@ti.func
def _direction(sensor: ti.template(), dirs: ti.template(), b, r, k, resolution):
    """Beam k's grid direction in cells per metre: its direction in the robot frame
    turned by the robot's heading (no trigonometry per beam)."""
    c, s = sensor[b, r, 2], sensor[b, r, 3]
    return ((c * dirs[k, 0] - s * dirs[k, 1]) / resolution,
            (s * dirs[k, 0] + c * dirs[k, 1]) / resolution)


@ti.func
def _steps_within(i0, s, a, nn, n, lo, hi):
    """The steps [j_lo, j_hi] of 0..n at which one coordinate of a bresenham2D line,
    i0 + s (2 j a + nn) // (2 nn), lies in [lo, hi] (empty: j_lo > j_hi)."""
    j_lo, j_hi = 0, n
    if s == 0:
        if i0 < lo or i0 > hi:
            j_lo = n + 1
    else:
        qa, qb = lo - i0, hi - i0
        if s < 0:
            qa, qb = i0 - hi, i0 - lo
        if qb < 0:
            j_lo = n + 1
        else:
            if qa > 0:
                j_lo = (2 * nn * qa - nn + 2 * a - 1) // (2 * a)
            j_hi = ti.min(n, (2 * nn * (qb + 1) - nn - 1) // (2 * a))
    return j_lo, j_hi


def empty_boxes(worlds: int, robots: int, shape: tuple[int, int]):
    """(B, R, 4) int32 boxes that hold no cell, for mark_and_clear."""
    box = np.empty((worlds, robots, 4), np.int32)
    box[...] = (shape[0], -1, shape[1], -1)
    return box


@ti.func
def _beam_kind(z, range_max):
    """(no return, return) flags of a reading, REP 117: +inf or >= range_max is no
    return; a finite r > 0 below range_max a return; -inf, NaN, r <= 0 neither."""
    finite = z == z and ti.abs(z) < ti.math.inf
    noreturn = z == ti.math.inf or (finite and z >= range_max)
    ret = finite and z > 0 and not noreturn
    return noreturn, ret


@kernel
def mark_and_clear(sensed: ti.types.ndarray(dtype=ti.u8, ndim=4),
                   blind: ti.types.ndarray(dtype=ti.u8, ndim=3),
                   ranges: ti.types.ndarray(dtype=ti.f32, ndim=3),
                   sensor: ti.types.ndarray(dtype=ti.f64, ndim=3),
                   dirs: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   box: ti.types.ndarray(dtype=ti.i32, ndim=3),
                   marked: ti.types.ndarray(dtype=ti.i32, ndim=3),
                   resolution: ti.f64, range_max: ti.f64, obstacle_range: ti.f64,
                   raytrace_range: ti.f64):
    B, R, H, W = sensed.shape[0], sensed.shape[1], sensed.shape[2], sensed.shape[3]
    ti.loop_config(serialize=ti.static(one_thread()))
    # clearing: every cell from the sensor's cell to the beam's end cell, walked only
    # where it crosses the box of the robot's marked cells (nothing to clear elsewhere)
    for b, r, k in ti.ndrange(B, R, ranges.shape[2]):
        z = ti.cast(ranges[b, r, k], ti.f64)
        noreturn, ret = _beam_kind(z, range_max)
        if (noreturn or ret) and marked[b, r, 1] >= 0:
            cx0, cy0 = sensor[b, r, 0], sensor[b, r, 1]
            ux, uy = _direction(sensor, dirs, b, r, k, resolution)
            ix0, iy0 = ti.cast(ti.floor(cx0), ti.i32), ti.cast(ti.floor(cy0), ti.i32)
            length = raytrace_range if noreturn else ti.min(z, raytrace_range)
            ex = ti.cast(ti.floor(cx0 + ux * length), ti.i32) - ix0
            ey = ti.cast(ti.floor(cy0 + uy * length), ti.i32) - iy0
            ax, ay = ti.abs(ex), ti.abs(ey)
            n = ti.max(ax, ay)
            nn = ti.max(n, 1)
            sx, sy = _sign(ex), _sign(ey)
            # bresenham2D's minor coordinate after j steps, round-half-up(j |e| / n) =
            # (2 j |e| + n) // 2n, kept as quotient and remainder (no division per cell)
            two = 2 * nn
            ylo, yhi = _steps_within(iy0, sy, ay, nn, n, marked[b, r, 0], marked[b, r, 1])
            xlo, xhi = _steps_within(ix0, sx, ax, nn, n, marked[b, r, 2], marked[b, r, 3])
            j0, j1 = ti.max(ylo, xlo), ti.min(yhi, xhi)
            qx, rx = (2 * j0 * ax + nn) // two, (2 * j0 * ax + nn) % two
            qy, ry = (2 * j0 * ay + nn) // two, (2 * j0 * ay + nn) % two
            for _ in range(j0, j1 + 1):
                x, y = ix0 + sx * qx, iy0 + sy * qy
                if 0 <= x < W and 0 <= y < H and sensed[b, r, y, x] != 0:
                    sensed[b, r, y, x] = ti.u8(0)
                    _touch(box, b, r, y, x)
                rx += 2 * ax
                if rx >= two:
                    rx -= two
                    qx += 1
                ry += 2 * ay
                if ry >= two:
                    ry -= two
                    qy += 1
    ti.loop_config(serialize=ti.static(one_thread()))
    # marking wins over clearing within one scan: a second pass
    for b, r, k in ti.ndrange(B, R, ranges.shape[2]):
        z = ti.cast(ranges[b, r, k], ti.f64)
        _, ret = _beam_kind(z, range_max)
        if ret and z <= obstacle_range:
            ux, uy = _direction(sensor, dirs, b, r, k, resolution)
            x = ti.cast(ti.floor(sensor[b, r, 0] + ux * z), ti.i32)
            y = ti.cast(ti.floor(sensor[b, r, 1] + uy * z), ti.i32)
            if 0 <= x < W and 0 <= y < H and blind[b, y, x] == 0 and sensed[b, r, y, x] == 0:
                sensed[b, r, y, x] = ti.u8(1)
                _touch(box, b, r, y, x)


@ti.func
def _any_marked(sensed: ti.template(), b, r, y, x, dy, dx, n) -> ti.i32:
    """Whether any of the n cells from (y, x) on in steps of (dy, dx) is marked."""
    found = 0
    for k in range(n):
        if sensed[b, r, y + k * dy, x + k * dx] != 0:
            found = 1
            break
    return found


@kernel
def shrink_boxes(sensed: ti.types.ndarray(dtype=ti.u8, ndim=4),
                 box: ti.types.ndarray(dtype=ti.i32, ndim=3)):
    """box (B, R, 4), a box holding every marked cell of each robot, becomes the
    least one (marked_boxes' answer, (H, -1, W, -1) where none) by reading only
    inside it, from its edges in: a simulation keeps its robots' boxes this way
    instead of reading every robot's whole layer at each scan."""
    B, R, H, W = sensed.shape[0], sensed.shape[1], sensed.shape[2], sensed.shape[3]
    ti.loop_config(serialize=ti.static(one_thread()))
    for b, r in ti.ndrange(B, R):
        y0, y1 = ti.max(box[b, r, 0], 0), ti.min(box[b, r, 1], H - 1)
        x0, x1 = ti.max(box[b, r, 2], 0), ti.min(box[b, r, 3], W - 1)
        while y0 <= y1 and _any_marked(sensed, b, r, y0, x0, 0, 1, x1 - x0 + 1) == 0:
            y0 += 1
        if y0 > y1:
            box[b, r, 0], box[b, r, 1], box[b, r, 2], box[b, r, 3] = H, -1, W, -1
        else:
            while _any_marked(sensed, b, r, y1, x0, 0, 1, x1 - x0 + 1) == 0:
                y1 -= 1
            while _any_marked(sensed, b, r, y0, x0, 1, 0, y1 - y0 + 1) == 0:
                x0 += 1
            while _any_marked(sensed, b, r, y0, x1, 1, 0, y1 - y0 + 1) == 0:
                x1 -= 1
            box[b, r, 0], box[b, r, 1], box[b, r, 2], box[b, r, 3] = y0, y1, x0, x1
