"""Plain one-robot versions of the robot stack's batched paths, kept for the tests.

A simulation marks, clears and inflates every robot's costmap in one kernel launch
(taiphero.engine.drive) and scores every robot's arcs in another. These are the
same steps for a lone costmap or navigator, in numpy where the kernel is under test:
`mark_and_clear` (the obstacle layer), `best_arc` (DWA's scoring), `observe` (one
scan into a navigator's costmap) and `control` (one whole control step).
"""

from __future__ import annotations

import math

import numpy as np

from taiphero.core.geometry import wrap_angle
from taiphero.core.laser import beam_kinds
from taiphero.kernels.arcs import MIN_VEL_EPS
from taiphero.robot.control_step import control_batch
from taiphero.robot.costmap import LETHAL, Costmap
from taiphero.robot.dwa import FOOTPRINT_POINTS, ArcQuery, arcs, beam_sectors
from taiphero.robot.move_base import Navigator


def mark_and_clear(
    cm: Costmap,
    x: float,
    y: float,
    theta: float,
    ranges,
    angles,
    range_max: float,
    obstacle_range: float = 3.0,
    raytrace_range: float = 3.5,
) -> None:
    """Apply one laser scan taken from the world pose (x, y, theta) to cm's sensed layer:
the numpy reference of taiphero.kernels.costmap.mark_and_clear.

    ``angles`` are beam directions relative to ``theta`` (rad), ``ranges`` in metres
    (REP 117: +inf = no return, -inf = too close). For every beam the cells from
    the sensor's cell to the end cell, both included, are cleared (the cells of
    costmap_2d's raytraceLine / bresenham2D, all beams at once in numpy), then
    the hit cells of beams with ``range <= obstacle_range`` are marked: marking
    wins over clearing within one scan, as in ObstacleLayer::updateBounds.

    - a return at r: clear up to min(r, raytrace_range), mark if r <= obstacle_range;
    - no return (+inf, or r >= range_max): clear along the full raytrace_range;
    - -inf, NaN, r <= 0: the beam is skipped.
    Static lethal cells live in their own layer and are never cleared.
    """
    r = np.asarray(ranges, dtype=np.float64).ravel()
    a = np.broadcast_to(np.asarray(angles, dtype=np.float64).ravel(), r.shape)
    noreturn, ret = beam_kinds(r, range_max)
    use = noreturn | ret
    if not use.any():
        return
    r, a, noreturn, ret = r[use], a[use], noreturn[use], ret[use]
    frame = cm.frame
    h, w = frame.shape
    res = frame.resolution
    cx0, cy0 = frame.world_to_cell(x, y)
    cx0, cy0 = float(cx0), float(cy0)
    # the beam's direction turned by the heading, as kernels.costmap does
    heading = float(frame.heading_to_grid(theta))
    c, s, ca, sa = np.cos(heading), np.sin(heading), np.cos(a), np.sin(a)
    ux, uy = (c * ca - s * sa) / res, (s * ca + c * sa) / res
    ix0, iy0 = math.floor(cx0), math.floor(cy0)

    # --- clearing (nothing to clear where no sensed cell lies within reach: most
    # scans, as marks are only other robots and map errors)
    reach = int(math.ceil(raytrace_range / res)) + 2
    near = cm.sensed[max(iy0 - reach, 0):max(iy0 + reach + 1, 0),
                       max(ix0 - reach, 0):max(ix0 + reach + 1, 0)]
    if near.any():
        _clear_rays(cm, cx0, cy0, ix0, iy0, ux, uy, r, noreturn, raytrace_range)

    # --- marking
    mark = ret & (r <= obstacle_range)
    if mark.any():
        mx = np.floor(cx0 + ux[mark] * r[mark]).astype(np.int64)
        my = np.floor(cy0 + uy[mark] * r[mark]).astype(np.int64)
        ok = (mx >= 0) & (mx < w) & (my >= 0) & (my < h)
        mx, my = mx[ok], my[ok]
        keep = ~cm.mark_blind[my, mx]
        cm.sensed[my[keep], mx[keep]] = True

def _clear_rays(cm: Costmap, cx0, cy0, ix0, iy0, ux, uy, r, noreturn, raytrace_range) -> None:
    """Clear the cells of every beam's raytraceLine from cell (ix0, iy0)."""
    h, w = cm.frame.shape
    length = np.where(noreturn, raytrace_range, np.minimum(r, raytrace_range))
    ex = np.floor(cx0 + ux * length).astype(np.int64) - ix0
    ey = np.floor(cy0 + uy * length).astype(np.int64) - iy0
    n = np.maximum(np.abs(ex), np.abs(ey))
    k = np.arange(int(n.max()) + 1)
    take = k[None, :] <= n[:, None]
    nn = np.maximum(n, 1)[:, None]
    kk = k[None, :]
    # costmap_2d's bresenham2D: the minor coordinate after k major steps is
    # floor((n // 2 + k |e|) / n) = round-half-up(k |e| / n), with e's sign
    sx = ix0 + np.sign(ex)[:, None] * ((2 * kk * np.abs(ex)[:, None] + nn) // (2 * nn))
    sy = iy0 + np.sign(ey)[:, None] * ((2 * kk * np.abs(ey)[:, None] + nn) // (2 * nn))
    sx, sy = sx[take], sy[take]
    ok = (sx >= 0) & (sx < w) & (sy >= 0) & (sy < h)
    cm.sensed[sy[ok], sx[ok]] = False


def observe(nav: Navigator, pose, ranges: np.ndarray, angles: np.ndarray, range_max: float) -> None:
    """One laser scan from the (estimated) pose: marks and clears the sensed layer.

    (taiphero.engine.drive marks, clears and inflates all robots' costmaps in one kernel
    launch each and writes every robot's clearances into its NavState at once; this is
    the same for a lone navigator.)"""
    x, y, th = (float(v) for v in pose)
    mark_and_clear(nav.costmap, x, y, th, ranges, angles, range_max,
                   nav.p.obstacle_range_m, nav.p.raytrace_range_m)
    r = np.where(np.isneginf(ranges), 0.0, ranges)
    front, rear = beam_sectors(angles)
    nav.costmap.update()
    nav.take_scan(float(r[front].min()) if front.any() else math.inf,
                   float(r[rear].min()) if rear.any() else math.inf)


def control(nav: Navigator, pose, velocity, t: float) -> tuple[float, float]:
    """(v, w) for this control step from the (estimated) pose and current velocity."""
    return control_batch([nav], [nav.begin_control(pose, velocity, t)])[0]


def best_arc(nav: Navigator, query: ArcQuery) -> tuple[float, float] | None:
    """The arc kernel's scoring in numpy, for one robot: its reference."""
    p = nav.p
    x, y, th, v_lo, v_hi, w_lo, w_hi, cx, cy, limit, align = query.row
    # the (v, w) grid, v-major: linspace(v_lo, v_hi) x linspace(w_lo, w_hi)
    V = v_lo + (v_hi - v_lo) * nav._vfrac
    if v_lo < 0.0 < v_hi:  # DWA samples v = 0 too: the row nearest it moves there
        j0 = math.floor(-v_lo / (v_hi - v_lo) * (p.v_samples - 1) + 0.5)
        V[j0 * p.w_samples:(j0 + 1) * p.w_samples] = 0.0
    Wm = w_lo + (w_hi - w_lo) * nav._wfrac
    # slower than both minimums: refused, as DWA's trajectory generator does
    slow = ((np.abs(V) + MIN_VEL_EPS < p.min_vel_trans)
            & (np.abs(Wm) + MIN_VEL_EPS < p.min_vel_theta))
    ax, ay, ath = arcs(V, Wm, nav._times)
    c, s = math.cos(th), math.sin(th)
    wx, wy = x + c * ax - s * ay, y + s * ax + c * ay
    cost = nav.costmap.cost_at(wx, wy)
    ok = (cost < limit).all(axis=1) & ~slow
    # DWA's footprint check where the centre is near enough to a lethal cell
    near = (cost >= nav.footprint_cost) & (cost < limit)
    px, py = FOOTPRINT_POINTS[:, 0], FOOTPRINT_POINTS[:, 1]
    if (nav.costmap.cost_at(x + c * px - s * py, y + s * px + c * py) >= LETHAL).any():
        near[...] = False  # touching a lethal cell already: escape, as the centre may
    if near.any():
        a = (th + ath)[near]
        ca, sa = np.cos(a)[:, None], np.sin(a)[:, None]
        fx = wx[near][:, None] + ca * px - sa * py
        fy = wy[near][:, None] + sa * px + ca * py
        hit = (nav.costmap.cost_at(fx, fy) >= LETHAL).any(axis=1)
        bad = np.zeros(cost.shape, bool)
        bad[near] = hit
        ok &= ~bad.any(axis=1)
    if not ok.any():
        return None
    ex, ey, eth = wx[:, -1], wy[:, -1], th + ath[:, -1]
    dist = np.hypot(cx - ex, cy - ey)
    heading = np.abs(wrap_angle(np.arctan2(cy - ey, cx - ex) - eth))
    heading = np.where(dist < 0.05, 0.0, heading)
    off_path = np.hypot(ex[:, None] - query.ahead[None, :, 0],
                        ey[:, None] - query.ahead[None, :, 1]).min(axis=1)
    score = (p.w_path * off_path + p.w_dist * dist + align * p.w_heading * heading
             + p.w_cost * np.minimum(cost, 252).max(axis=1) / 252.0
             + p.w_speed * (p.max_v - V) / p.max_v)
    score[~ok] = np.inf
    k = int(np.argmin(score))
    return float(V[k]), float(Wm[k])
