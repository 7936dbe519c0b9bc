"""A simulated mapping tour: the map the robots localize on is *recorded*, as in the thesis.

In the thesis the robots run AMCL on a map that gmapping recorded while one robot
was driven around the arena, so the robots' map is slightly wrong while the world
(physics, laser) has the true walls. This module makes such a map:

- :func:`occupancy_from_scans` is classic log-odds occupancy-grid mapping (Thrun,
  Burgard and Fox, *Probabilistic Robotics*, table 9.1 and the inverse sensor
  model of table 9.2), on the grid of a given :class:`~taiphero.grid.GridFrame`;
- :func:`mapping_tour` drives one Burger (a :class:`~taiphero.drive.DriveSim` on
  the TRUE map) through goals that cover the arena, logs (believed pose, scan) at
  every laser scan (5 Hz), and maps the log.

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

Tour (:func:`mapping_tour`): goals come from :func:`coverage_goals`, farthest-point
sampling (by path length through free space) of the cells at least 0.4 m from
any wall that the robot can reach, which puts the first goals in the arena's
corners and the next ones between them; they are visited in nearest-neighbour
order from the start, and the tour ends back at the start, like a gmapping loop.
The robot navigates with move_base on the true map's costmap (an operator who
sees the arena), on ground truth or on wheel odometry. The recorded map is what
``DriveSim(true_map, ..., localization="amcl", robot_map=recorded)`` localizes on.

Odometry drift: gmapping corrects drift by scan matching, which is not simulated
here; the believed poses are raw wheel odometry (taiphero.odometry, AMCL's noise
model) with the AMCL alphas (0.1) scaled by ``drift`` (the same seed draws the same
normals, so the errors scale with sqrt(drift)). AMCL's alphas are meant to spread
particles and give errors of metres over one tour; the default ``DRIFT = 0.001``
(alphas 1e-4) stands for the residual error of a scan-matched map: a few
centimetres over the tour.

Measured on scenario "one" (360 beams, sigma 1 cm, 8 coverage goals + home, CPU):

- tour: 118 s simulated, 23 m driven, 589 scans, 9/9 goals; 2.3-2.8 s wall clock,
  0.6-0.7 s of it the mapping;
- ground truth: 100 % of the recorded occupied cells are true wall cells, 100 %
  of the wall cells facing the arena are recorded occupied, known cells agree
  with the true map in 100 %, 99.98 % of the true free cells are free;
- exact scans (sigma 0) from 7 places x 4 headings: known cells agree 100 %, no
  wall cell free, 96 % of the wall cells facing the arena occupied;
- odometry, by drift (seeds 0, 1, 2; end drift; occupied cells within 1 / 3 cells
  of a true wall; wall cells facing the arena recorded exactly):

  ======  ================  ===============  ===============  ==============
  drift   end drift (cm)    within 1 cell    within 3 cells   facing exact
  ======  ================  ===============  ===============  ==============
  0.001   2.1, 2.6, 7.8     100 %            100 %            82-99 %
  0.003   3.1, 5.5, 19      83-100 %         100 %            61-98 %
  0.01    6.3, 9.2, 23      71-100 %         97-100 %         50-76 %
  0.05    21, 18, 37        41-77 %          81-100 %         32-52 %
  0.2     60, 23, 44        32-39 %          47-83 %          23-32 %
  1.0     160, 125, 330     14-27 %          27-53 %          12-26 %
  ======  ================  ===============  ===============  ==============

  so at drift 0.01 and above walls come out doubled or bent by a cell or more,
  and from 0.05 the map is no longer one the robots could localize on. Home and
  resource stay free up to drift 0.2. Scenarios "two" / "three" (12 goals):
  199 s simulated, 39 m, 993 scans, about 3.5 s wall clock, 13/13 goals, 100 %
  of occupied cells within a cell of a wall (ground truth and drift 0.001).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from taiphero.config import LidarConfig
from taiphero.grid import GridFrame
from taiphero.maps import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from taiphero.odometry import AMCL_ALPHAS, Odometry

L_FREE = -0.4
L_OCC = 0.85
L_MIN = -2.0  # OctoMap clamping_thres_min 0.1192
L_MAX = 3.5  # OctoMap clamping_thres_max 0.971
OCCUPIED_THRESH = 0.65  # map_saver
FREE_THRESH = 0.196  # map_saver
DRIFT = 0.001  # odometry alphas = DRIFT * AMCL alphas (0.1)
GOAL_CLEARANCE = 0.4  # m from any wall, for coverage goals
TOUR_LOCALIZATION = ("ground_truth", "odometry")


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
        noreturn = np.isposinf(r) | (np.isfinite(r) & (r >= range_max))
        ret = np.isfinite(r) & (r > 0) & ~noreturn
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


# --- the tour ----------------------------------------------------------------------


def _reachable_clear(occ_map: OccupancyMap, start, clearance: float):
    from taiphero.costmap import Costmap

    cm = Costmap(occ_map)
    dist = ndimage.distance_transform_edt(~cm.lethal()) * occ_map.frame.resolution
    labels, _ = ndimage.label(dist > cm.inscribed_radius)
    sx, sy = occ_map.frame.cell_of(*start[:2])
    if not occ_map.frame.inside(sx, sy) or labels[sy, sx] == 0:
        raise ValueError(f"start {tuple(start[:2])} is not where the robot fits")
    return (dist >= clearance) & (labels == labels[sy, sx])


def _geodesic_graph(mask: np.ndarray, resolution: float):
    """8-connected graph over the True cells of mask; returns (graph, flat index -> node)."""
    h, w = mask.shape
    node = np.full(mask.shape, -1, dtype=np.int64)
    node[mask] = np.arange(int(mask.sum()))
    pad = np.pad(node, 1, constant_values=-1)
    rows, cols, vals = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = node
        b = pad[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        vals.append(np.full(int(both.sum()), resolution * math.hypot(dx, dy)))
    n = int(mask.sum())
    g = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(n, n)).tocsr()
    return g, node


def coverage_goals(occ_map: OccupancyMap, start, n: int,
                   clearance: float = GOAL_CLEARANCE) -> np.ndarray:
    """n goals (n, 2) that cover the free space reachable from ``start``, in visiting order.

    Farthest-point sampling by path length (8-connected, through cells at least
    ``clearance`` from any obstacle), seeded with the start cell, then ordered by
    nearest neighbour (path length) from the start. Deterministic.
    """
    if n < 1:
        raise ValueError(f"need at least one goal, got {n}")
    frame = occ_map.frame
    mask = _reachable_clear(occ_map, start, clearance)
    sx, sy = frame.cell_of(*start[:2])
    if not mask[sy, sx]:
        # start near a wall: begin the sampling at the nearest clear cell
        iy, ix = np.nonzero(mask)
        if len(iy) == 0:
            raise ValueError("no free cell with that clearance is reachable from the start")
        j = int(np.argmin((ix - sx) ** 2 + (iy - sy) ** 2))
        sx, sy = ix[j], iy[j]
    graph, node = _geodesic_graph(mask, frame.resolution)
    chosen = [int(node[sy, sx])]
    dmin = dijkstra(graph, directed=False, indices=chosen[0])
    dmin[~np.isfinite(dmin)] = -1.0  # disconnected by clearance: never chosen
    dists = []
    for _ in range(n):
        j = int(np.argmax(dmin))
        chosen.append(j)
        d = dijkstra(graph, directed=False, indices=j)
        dists.append(d)
        dmin = np.minimum(dmin, np.where(np.isfinite(d), d, -1.0))
    # nearest-neighbour order from the start
    picks = chosen[1:]
    order, left = [], list(range(n))
    d_here = dijkstra(graph, directed=False, indices=chosen[0])
    while left:
        k = min(left, key=lambda i: d_here[picks[i]])
        order.append(k)
        left.remove(k)
        d_here = dists[k]
    iy, ix = np.nonzero(mask)
    cells = np.array(picks)[order]
    return np.stack(frame.cell_center(ix[cells], iy[cells]), axis=1)


def mapping_tour(occ_map: OccupancyMap, start, seed: int = 0, duration_s: float = 600.0,
                 localization: str = "odometry", n_goals: int = 8, drift: float = DRIFT,
                 goals=None, return_home: bool = True, goal_timeout_s: float = 90.0,
                 lidar: LidarConfig | None = None, keep_log: bool = False,
                 **model) -> tuple[OccupancyMap, dict]:
    """Record a map of ``occ_map`` by driving one robot around it, as gmapping's tour.

    start: (x, y) or (x, y, theta) in metres / rad; seed: laser noise and odometry
    noise; duration_s: the most simulated time; localization: "ground_truth" or
    "odometry" (alphas = drift * AMCL's 0.1); goals: (n, 2) to visit instead of
    :func:`coverage_goals` (n_goals of them); return_home: end the tour at start;
    model: keyword arguments for :func:`log_odds_from_scans`.

    Returns the recorded trinary map (same frame as occ_map) and info: scans,
    tour_length_m (true path), sim_time_s, wall_time_s, goals, goals_reached,
    drift_end_m / drift_heading_end_rad (|believed - true| at the end), drift_mean_m
    and drift_max_m (over the scans), alphas; with keep_log also believed_poses,
    true_poses (T, 3) and ranges (T, beams).
    """
    from taiphero.drive import DriveSim
    from taiphero.navigation import Status

    t_wall = time.perf_counter()
    start = tuple(float(v) for v in start)
    if len(start) == 2:
        start = start + (0.0,)
    if len(start) != 3:
        raise ValueError(f"start must be (x, y) or (x, y, theta), got {start!r}")
    if localization not in TOUR_LOCALIZATION:
        # amcl would need the map being recorded; gmapping's poses are odometry + scan matching
        raise ValueError(f"localization must be one of {TOUR_LOCALIZATION}, not {localization!r}")
    if not (math.isfinite(drift) and drift >= 0):
        raise ValueError(f"drift must be a non-negative number, got {drift!r}")
    sim = DriveSim(occ_map, [start], lidar=lidar, seed=seed, localization=localization)
    alphas = None
    if localization == "odometry":
        alphas = tuple(drift * a for a in AMCL_ALPHAS)
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        sim.odometry = Odometry(1, alphas=alphas, rng=rng)
        sim.odometry.reset(sim.physics.poses())

    if goals is None:
        goals = coverage_goals(occ_map, start, n_goals)
    goals = [tuple(g) for g in np.asarray(goals, dtype=np.float64).reshape(-1, 2)]
    if return_home:
        goals.append(start[:2])

    believed, truth, scans = [], [], []
    reached = 0
    length = 0.0
    last = sim.physics.poses()[0, :2].copy()
    nav = sim.nav[0]
    end = sim.t + duration_s
    for gx, gy in goals:
        if sim.t >= end:
            break
        nav.set_goal(gx, gy, sim.t, timeout_s=goal_timeout_s, tolerance=0.1)
        while nav.status is Status.ACTIVE and sim.t < end:
            scanned = sim.steps % sim.scan_every == 0
            if scanned:
                true_pose = sim.physics.poses()
                believed.append(np.array(sim.estimates(true_pose)[0], dtype=np.float64))
                truth.append(true_pose[0].copy())
            sim.step()
            if scanned:
                scans.append(sim.ranges[0, 0].copy())
            now = sim.physics.poses()[0, :2]
            length += float(np.hypot(*(now - last)))
            last = now.copy()
        reached += nav.status is Status.SUCCEEDED

    believed = np.array(believed).reshape(-1, 3)
    truth = np.array(truth).reshape(-1, 3)
    scans = np.array(scans, dtype=np.float32).reshape(len(believed), sim.lidar.beams)
    t_map = time.perf_counter()
    recorded = occupancy_from_scans(occ_map.frame, believed, scans, sim.lidar.range_max,
                                    angles=sim.angles, **model)
    final_true = sim.physics.poses()
    final_est = np.asarray(sim.estimates(final_true))
    err = np.hypot(*(believed[:, :2] - truth[:, :2]).T) if len(believed) else np.zeros(1)
    dth = (final_est[0, 2] - final_true[0, 2] + math.pi) % (2 * math.pi) - math.pi
    info = {
        "scans": int(len(scans)),
        "tour_length_m": length,
        "sim_time_s": sim.t,
        "wall_time_s": time.perf_counter() - t_wall,
        "mapping_wall_time_s": time.perf_counter() - t_map,
        "goals": len(goals),
        "goals_reached": int(reached),
        "localization": localization,
        "alphas": alphas,
        "drift_end_m": float(np.hypot(*(final_est[0, :2] - final_true[0, :2]))),
        "drift_heading_end_rad": float(abs(dth)),
        "drift_mean_m": float(err.mean()),
        "drift_max_m": float(err.max()),
    }
    if keep_log:
        info.update(believed_poses=believed, true_poses=truth, ranges=scans)
    return recorded, info
