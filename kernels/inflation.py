"""The costmaps' inflation layer: every robot's inflated cost, recomputed in one launch
where its obstacle layer changed.

The same costs as taiphero.robot.costmap.Costmap.update (costmap_2d's InflationLayer on
the exact Euclidean distance between cell centres), for all robots of all worlds at
once instead of one OpenCV distance transform per robot. Inputs are the stacked
layers of taiphero.robot.costmap.CostmapStack: `sensed`, `lethal` (the mask the cost was
last computed from), `cost` and `changed_at` are (B, R, H, W), `static` and
`unknown` (B, H, W); `box` (B, R, 4) the (y_min, y_max, x_min, x_max) of each
robot's changed sensed cells from taiphero.kernels.costmap.mark_and_clear (y_max
-1: nothing changed). `lut` is the cost of each squared cell distance (its last
entry, past the inflation radius, is 0) and `pad` the cells one lethal cell can
influence plus one.

Only the lethal cells that changed matter: the box's cells whose mask flips
(static or sensed) are listed by column, and nothing is done for a robot with none.
Within pad of those changes the distance to the nearest lethal cell is exact over
the lethal cells within 2 `pad` (the window of Costmap.update, or less). `column`
(B, R, H, W) uint8 keeps, for every cell, the vertical distance (capped at pad + 1)
to the nearest lethal cell of its column: a change touches it only in its own
column and within pad + 1 rows, so only there is it recomputed (all of it where
`column_ok[m]` is 0: the robot's lethal mask was written elsewhere). A row pass then
gives each cell the least dx^2 + dy^2 over the columns within `pad` (the lower
envelope of parabolas, each one then filling its run of cells). Each robot runs
serially in one of the slots (robots slot, slot + S, ...; `env`, `zn`, `zd` and
`cols` hold S rows of W + 1), and slots run in parallel. The arrays come in flat
(ndim 1, indexed by hand): LLVM then keeps the loops free of stride arithmetic,
about 2x faster here than through 4-D ndarrays.
"""

import taichi as ti

from taiphero.kernels.launch import kernel, one_thread

INSCRIBED = 253
NO_INFORMATION = 255


@ti.func
def _vertical_pass(lethal: ti.template(), column: ti.template(), run: ti.template(),
                   cols: ti.template(), nc, P, E, W, y0, y1, lo, hi, far, down: ti.template()):
    """For the nc columns listed in cols[E:]: each cell's (rows y0..y1-1) distance,
    capped at far, to the nearest lethal cell of rows lo..hi-1 above it (down=True:
    scanning down) or below it, kept as the least of both."""
    for i in range(nc):
        run[E + cols[E + i]] = far
    for j in range(hi - lo):
        y = lo + j if ti.static(down) else hi - 1 - j
        row = P + y * W
        for i in range(nc):
            x = cols[E + i]
            v = 0 if lethal[row + x] != 0 else ti.min(run[E + x] + 1, far)
            run[E + x] = v
            if y0 <= y < y1:
                if ti.static(down):
                    column[row + x] = ti.cast(v, ti.u8)
                elif v < ti.cast(column[row + x], ti.i32):
                    column[row + x] = ti.cast(v, ti.u8)


@ti.func
def _columns(lethal: ti.template(), column: ti.template(), run: ti.template(),
             cols: ti.template(), nc, P, E, W, y0, y1, lo, hi, far):
    """`column` of rows y0..y1-1 in the nc columns listed in cols[E:] from the lethal
    rows lo..hi-1 (down to the last written row, then up from the bottom to the first)."""
    _vertical_pass(lethal, column, run, cols, nc, P, E, W, y0, y1, lo, y1, far, True)
    _vertical_pass(lethal, column, run, cols, nc, P, E, W, y0, y1, y0, hi, far, False)


@ti.func
def _put(cost: ti.template(), changed_at: ti.template(), unknown: ti.template(), row, urow,
         x, c, stamp) -> ti.i32:
    """Cell x of a row takes cost c (NO_INFORMATION where unknown and not inscribed);
    1 if that changed it."""
    if unknown[urow + x] != 0 and c < INSCRIBED:
        c = ti.u8(NO_INFORMATION)
    changed = 0
    if c != cost[row + x]:
        cost[row + x] = c
        changed_at[row + x] = stamp
        changed = 1
    return changed


@ti.func
def _row_pass(column: ti.template(), cost: ti.template(), changed_at: ti.template(),
              unknown: ti.template(), env: ti.template(), zn: ti.template(), zd: ti.template(),
              lut: ti.template(), P, Q, E, W, y0, y1, x0, x1, pad, far, stamp) -> ti.i32:
    """The cost of rows y0..y1-1, columns x0..x1-1 from the column distances within pad
    of them; returns how many cells changed."""
    last = lut.shape[0] - 1
    clear = lut[ti.min(far * far, last)]  # the cost with no lethal cell within reach
    ox0, ox1 = ti.max(x0 - pad, 0), ti.min(x1 + pad, W)
    n = 0
    for y in range(y0, y1):
        row, urow = P + y * W, Q + y * W
        # the lower envelope of the parabolas (x - q)^2 + g(q)^2 over the row's columns
        # q with a lethal cell in reach (Felzenszwalb and Huttenlocher); env[k] its
        # k-th parabola's column, zn / zd (exact fractions) where it begins
        k = -1
        for q in range(ox0, ox1):
            g = ti.cast(column[row + q], ti.i64)
            if g < far:
                fq = g * g + q * q
                while k >= 0:
                    vk = env[E + k]
                    gv = ti.cast(column[row + vk], ti.i64)
                    num = fq - (gv * gv + ti.cast(vk, ti.i64) * vk)
                    den = ti.cast(2 * (q - vk), ti.i64)
                    if k > 0 and num * zd[E + k] <= zn[E + k] * den:
                        k -= 1  # the new parabola hides the k-th entirely
                    else:
                        k += 1
                        zn[E + k], zd[E + k] = num, den
                        break
                if k < 0:
                    k = 0
                env[E + k] = q
        if k < 0:  # no lethal cell within reach of this row
            for x in range(x0, x1):
                n += _put(cost, changed_at, unknown, row, urow, x, clear, stamp)
        else:
            # the k-th parabola holds from the first x past zn / zd (the next one's
            # start; their order is the envelope's)
            x = x0
            for j in range(k + 1):
                end = x1
                if j < k:
                    end = ti.cast(ti.min(ti.max(zn[E + j + 1] // zd[E + j + 1] + 1,
                                                x0), x1), ti.i32)
                v = env[E + j]
                g = ti.cast(column[row + v], ti.i32)
                while x < end:
                    n += _put(cost, changed_at, unknown, row, urow, x,
                              lut[ti.min((x - v) * (x - v) + g * g, last)], stamp)
                    x += 1
    return n


@kernel
def inflate_boxes(sensed: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  lethal: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  static: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  unknown: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  cost: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  changed_at: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  column: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  column_ok: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  version: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  box: ti.types.ndarray(dtype=ti.i32, ndim=2),
                  lut: ti.types.ndarray(dtype=ti.u8, ndim=1), pad: ti.i32,
                  robots: ti.i32, H: ti.i32, W: ti.i32,
                  env: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  zn: ti.types.ndarray(dtype=ti.i64, ndim=1),
                  zd: ti.types.ndarray(dtype=ti.i64, ndim=1),
                  cols: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  changes: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    M = box.shape[0]  # robots of all worlds, m = world * robots + robot
    S = env.shape[0] // (W + 1)
    far = pad + 1  # a vertical distance of `far`: no lethal cell within reach
    # one slot per grab: boxes differ widely in size
    ti.loop_config(block_dim=1, serialize=ti.static(one_thread()))
    for s in range(S):
        E = s * (W + 1)  # this slot's rows
        m = s
        while m < M:
            changes[m] = 0
            P, Q = m * H * W, (m // robots) * H * W  # the robot's and world's planes
            if column_ok[m] == 0:  # lethal was set elsewhere: all columns anew
                for x in range(W):
                    cols[E + x] = x
                _columns(lethal, column, env, cols, W, P, E, W, 0, H, 0, H, far)
                column_ok[m] = ti.u8(1)
            # the box's columns where a lethal cell changed, listed in cols[E:], and the
            # rows of those changes
            nc, ly0, ly1 = 0, H, -1
            if box[m, 1] >= 0:
                by0, by1 = ti.max(box[m, 0], 0), ti.min(box[m, 1], H - 1)
                bx0, bx1 = ti.max(box[m, 2], 0), ti.min(box[m, 3], W - 1)
                for x in range(bx0, bx1 + 1):
                    cols[E + x] = 0
                for y in range(by0, by1 + 1):  # nested, not ndrange: no division per cell
                    for x in range(bx0, bx1 + 1):
                        new = static[Q + y * W + x] | sensed[P + y * W + x]
                        if new != lethal[P + y * W + x]:
                            lethal[P + y * W + x] = new
                            cols[E + x] = 1
                            ly0, ly1 = ti.min(ly0, y), ti.max(ly1, y)
                for x in range(bx0, bx1 + 1):  # in place: an entry is read before written
                    if cols[E + x] != 0:
                        cols[E + nc] = x
                        nc += 1
            if nc > 0:  # else no cost can change
                # only those columns changed, and only within `far` rows of the changes
                _columns(lethal, column, env, cols, nc, P, E, W, ti.max(ly0 - far, 0),
                         ti.min(ly1 + far + 1, H), ti.max(ly0 - 2 * far, 0),
                         ti.min(ly1 + 2 * far + 1, H), far)
                # the cells whose cost can change, and the columns that reach them
                y0, y1 = ti.max(ly0 - pad, 0), ti.min(ly1 + pad + 1, H)
                x0, x1 = ti.max(cols[E] - pad, 0), ti.min(cols[E + nc - 1] + pad + 1, W)
                changes[m] = _row_pass(column, cost, changed_at, unknown, env, zn, zd, lut,
                                       P, Q, E, W, y0, y1, x0, x1, pad, far, version[m] + 1)
            m += S
