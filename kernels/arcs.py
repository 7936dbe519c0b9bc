"""The local planner's trajectory scoring (taiphero.robot.dwa, DWA)
for many robots in one launch.

Each query q is one robot's control step: its pose (x, y, theta) in the world, its
dynamic window [v_lo, v_hi] x [w_lo, w_hi], the carrot (the path point it steers
to) and the highest cost an arc may touch (``limit``, exclusive). The S velocity
samples ``V = v_lo + (v_hi - v_lo) vfrac``, ``W = w_lo + (w_hi - w_lo) wfrac`` (where
the window straddles 0, the row of V nearest 0 is moved to 0) are rolled out as
constant-velocity arcs to each of the T ``times``; an arc is valid when
the costmap's cost at every rolled-out point is below the limit (off the grid reads
NO_INFORMATION, 255) and, as DWA's footprint check, no point of the robot's footprint
(``footprint``, robot-frame sample points of its outline) lies in a lethal or unknown
cell; the footprint is tested only where the centre's cost is at least ``frame[6]``
(the cost of the circumscribed radius plus a cell's diagonal: below it no lethal
cell can touch the footprint), and not at all when the footprint at the start pose
touches a lethal cell already (the escape, as ``limit`` allows for the centre).
A valid arc's score is

    W_PATH off_path + W_DIST dist + align W_HEADING heading
        + W_COST min(max cost, 252) / 252 + W_SPEED (max_v - V) / max_v

with off_path the distance from the arc's end to the nearest of the query's path
points ahead (DWA's path distance), dist and heading from the arc's end pose to the
carrot (heading 0 within 5 cm); the best is the first sample of least score
(numpy's argmin). The same expressions as
taiphero.robot.reference.best_arc, the reference.

``cost`` (M, H, W) uint8 stacks every robot's costmap; ``which[q]`` picks query q's.
``query`` (Q, 11) f64: x, y, theta, v_lo, v_hi, w_lo, w_hi, carrot x, carrot y, limit,
align (the heading term's factor: 0 near the goal, where DWA drops its alignment costs).
``frame`` (9,) f64: origin x, origin y, cos(yaw), sin(yaw), resolution, max_v,
footprint test cost, min_vel_trans, min_vel_theta: as DWA's trajectory generator, a
sample slower than both minimums (|V| and |W|, within MIN_VEL_EPS) is refused, so a
robot never "drives" by standing still. ``footprint`` (P, 2) f64.
``ahead`` (Q, K, 2) f64: path points. ``weights`` (5,) f64: W_DIST, W_HEADING,
W_COST, W_SPEED, W_PATH. ``out`` (Q, 3) f64: v, w of
the best arc and 1.0, or 0.0 in the last column when no arc is valid. The samples
are a v-major grid of nw w fractions: ``wfrac[k] == wfrac[k % nw]``; ``trig``
(Q, nw, T, 2) f64 is scratch.
"""

import math

import taichi as ti

from taiphero.kernels.angles import wrap
from taiphero.kernels.launch import kernel, one_thread

LETHAL = 254
NO_INFORMATION = 255
MIN_VEL_EPS = 1e-4  # SimpleTrajectoryGenerator's eps


@ti.func
def _cost_at(cost: ti.template(), m: ti.i32, x: ti.f64, y: ti.f64, frame: ti.template(),
             h: ti.i32, w: ti.i32) -> ti.i32:
    dx, dy = x - frame[0], y - frame[1]
    c, s = frame[2], frame[3]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    ix = ti.cast(ti.floor(rx / frame[4]), ti.i32)
    iy = ti.cast(ti.floor(ry / frame[4]), ti.i32)
    out = NO_INFORMATION
    if 0 <= ix < w and 0 <= iy < h:
        out = ti.cast(cost[m, iy, ix], ti.i32)
    return out


@kernel
def best_arcs(cost: ti.types.ndarray(dtype=ti.u8, ndim=3),
              which: ti.types.ndarray(dtype=ti.i32, ndim=1),
              query: ti.types.ndarray(dtype=ti.f64, ndim=2),
              ahead: ti.types.ndarray(dtype=ti.f64, ndim=3),
              vfrac: ti.types.ndarray(dtype=ti.f64, ndim=1),
              wfrac: ti.types.ndarray(dtype=ti.f64, ndim=1),
              times: ti.types.ndarray(dtype=ti.f64, ndim=1),
              frame: ti.types.ndarray(dtype=ti.f64, ndim=1),
              weights: ti.types.ndarray(dtype=ti.f64, ndim=1),
              footprint: ti.types.ndarray(dtype=ti.f64, ndim=2),
              out: ti.types.ndarray(dtype=ti.f64, ndim=2),
              trig: ti.types.ndarray(dtype=ti.f64, ndim=4)):
    h, w = cost.shape[1], cost.shape[2]
    n_samples, n_times = vfrac.shape[0], times.shape[0]
    nw = trig.shape[1]
    nv = n_samples // nw
    fp_cost = ti.cast(frame[6], ti.i32)
    ti.loop_config(serialize=ti.static(one_thread()))
    # the arcs' sines and cosines once per (w, time), not once per (v, w, time)
    for q, iw, j in ti.ndrange(query.shape[0], nw, n_times):
        a = (query[q, 5] + (query[q, 6] - query[q, 5]) * wfrac[iw]) * times[j]
        trig[q, iw, j, 0] = ti.sin(a)
        trig[q, iw, j, 1] = ti.cos(a)
    ti.loop_config(serialize=ti.static(one_thread()))
    for q in range(query.shape[0]):
        m = which[q]
        x, y, th = query[q, 0], query[q, 1], query[q, 2]
        v_lo, v_hi, w_lo, w_hi = query[q, 3], query[q, 4], query[q, 5], query[q, 6]
        gx, gy = query[q, 7], query[q, 8]
        limit = ti.cast(query[q, 9], ti.i32)
        align = query[q, 10]
        c, s = ti.cos(th), ti.sin(th)
        # a footprint that touches a lethal cell already (another robot pressed against
        # it) may escape: no footprint test for this query, as the centre's limit
        fp_q = fp_cost
        for f in range(footprint.shape[0]):
            px, py = footprint[f, 0], footprint[f, 1]
            fx, fy = x + c * px - s * py, y + s * px + c * py
            if _cost_at(cost, m, fx, fy, frame, h, w) >= LETHAL:
                fp_q = NO_INFORMATION + 1
        # a window reaching into reversing also samples v = 0 (DWA's VelocityIterator
        # inserts it): the row of samples nearest 0 moves there
        j0 = -1
        if v_lo < 0.0 and v_hi > 0.0:
            j0 = ti.cast(ti.floor(-v_lo / (v_hi - v_lo) * (nv - 1) + 0.5), ti.i32)
        best = ti.f64(math.inf)
        best_v, best_w = ti.f64(0.0), ti.f64(0.0)
        for k in range(n_samples):
            iw = k % nw
            v = v_lo + (v_hi - v_lo) * vfrac[k]
            if k // nw == j0:
                v = 0.0
            om = w_lo + (w_hi - w_lo) * wfrac[k]
            if ti.abs(v) + MIN_VEL_EPS < frame[7] and ti.abs(om) + MIN_VEL_EPS < frame[8]:
                continue
            small = ti.abs(om) < ti.f64(1e-6)
            safe = ti.f64(1.0)
            if not small:
                safe = om
            ok = True
            top = 0
            ex, ey, eth = ti.f64(0.0), ti.f64(0.0), ti.f64(0.0)
            for j in range(n_times):
                t = times[j]
                a = om * t
                ax, ay = v * t, ti.f64(0.0)
                if not small:
                    ax = v / safe * trig[q, iw, j, 0]
                    ay = v / safe * (1.0 - trig[q, iw, j, 1])
                wx, wy = x + c * ax - s * ay, y + s * ax + c * ay
                k_cost = _cost_at(cost, m, wx, wy, frame, h, w)
                if k_cost >= limit:
                    ok = False
                elif k_cost >= fp_q:
                    ca, sa = ti.cos(th + a), ti.sin(th + a)
                    for f in range(footprint.shape[0]):
                        px, py = footprint[f, 0], footprint[f, 1]
                        if _cost_at(cost, m, wx + ca * px - sa * py, wy + sa * px + ca * py,
                                    frame, h, w) >= LETHAL:
                            ok = False
                            break
                if not ok:  # an invalid arc scores nothing: the rest of it is not needed
                    break
                top = ti.max(top, ti.min(k_cost, 252))
                ex, ey, eth = wx, wy, th + a
            if ok:
                dist = ti.sqrt((gx - ex) ** 2 + (gy - ey) ** 2)
                heading = ti.abs(wrap(ti.atan2(gy - ey, gx - ex) - eth))
                if dist < ti.f64(0.05):
                    heading = 0.0
                off2 = ti.f64(math.inf)
                for k2 in range(ahead.shape[1]):
                    off2 = ti.min(off2, (ex - ahead[q, k2, 0]) ** 2 + (ey - ahead[q, k2, 1]) ** 2)
                score = (weights[4] * ti.sqrt(off2) + weights[0] * dist
                         + align * weights[1] * heading
                         + weights[2] * ti.cast(top, ti.f64) / 252.0
                         + weights[3] * (frame[5] - v) / frame[5])
                if score < best:
                    best, best_v, best_w = score, v, om
        out[q, 0] = best_v
        out[q, 1] = best_w
        out[q, 2] = 1.0 if best < math.inf else 0.0
