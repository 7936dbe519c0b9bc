"""The mapping tour: one Burger driven around the arena records the map the robots
localize on, as the thesis's gmapping tour.

:func:`mapping_tour` drives one Burger (a :class:`~taiphero.engine.drive.DriveSim` on
the TRUE map) through goals that cover the arena, logs (believed pose, scan) at
every laser scan (5 Hz), and maps the log with taiphero.robot.gmapping.
:func:`robots_map` gives a scenario's robots their map: the true one, or the
arena's one recorded map.

Tour (:func:`mapping_tour`): goals come from :func:`coverage_goals`, farthest-point
sampling (by path length through free space) of the cells at least 0.4 m from
any wall that the robot can reach, which puts the first goals in the arena's
corners and the next ones between them; they are visited in nearest-neighbour
order from the start, and the tour ends back at the start, like a gmapping loop.
The robot navigates with move_base on the true map's costmap (an operator who
sees the arena), on ground truth or on wheel odometry. The recorded map is what
``DriveSim(true_map, ..., localization="amcl", robot_map=recorded)`` localizes on.

Odometry drift: gmapping corrects drift by scan matching, which is not simulated
here; the believed poses are raw wheel odometry (taiphero.world.odometry, AMCL's noise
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

from taiphero.core.config import LidarConfig, Scenario
from taiphero.core.geometry import angle_diff
from taiphero.core.gridgraph import distances_from, grid_graph
from taiphero.core.maps import OccupancyMap
from taiphero.engine.drive import DriveSim
from taiphero.engine.goals import clear_reachable
from taiphero.robot.gmapping import occupancy_from_scans
from taiphero.robot.move_base import Status
from taiphero.world.arena import check_reachable
from taiphero.world.odometry import AMCL_ALPHAS, Odometry

DRIFT = 0.001  # odometry alphas = DRIFT * AMCL alphas (0.1)
GOAL_CLEARANCE = 0.4  # m from any wall, for coverage goals
TOUR_LOCALIZATION = ("ground_truth", "odometry")


def coverage_goals(occ_map: OccupancyMap, start, n: int,
                   clearance: float = GOAL_CLEARANCE) -> np.ndarray:
    """n goals (n, 2) that cover the free space reachable from ``start``, in visiting order.

    Farthest-point sampling by path length (8-connected, through cells at least
    ``clearance`` from any obstacle, or through every cell the robot fits in where a
    doorway narrower than that splits them) among the cells at least ``clearance``
    from any obstacle, seeded with the start cell, then ordered by nearest neighbour
    (path length) from the start. Deterministic.
    """
    if n < 1:
        raise ValueError(f"need at least one goal, got {n}")
    frame = occ_map.frame
    mask = clear_reachable(occ_map, start[:2], clearance)
    sx, sy = frame.cell_of(*start[:2])
    if not mask[sy, sx]:
        # start near a wall: begin the sampling at the nearest clear cell
        iy, ix = np.nonzero(mask)
        if len(iy) == 0:
            raise ValueError("no free cell with that clearance is reachable from the start")
        j = int(np.argmin((ix - sx) ** 2 + (iy - sy) ** 2))
        sx, sy = ix[j], iy[j]
    region = mask
    graph, node = grid_graph(region, frame.resolution)
    chosen = [int(node[sy, sx])]
    dmin = distances_from(graph, chosen[0])
    if not np.isfinite(dmin).all():
        # a doorway narrower than twice the clearance splits the clear cells: measure
        # paths through every cell the robot fits in, and choose among the clear ones
        region = clear_reachable(occ_map, start[:2], 0.0)
        graph, node = grid_graph(region, frame.resolution)
        chosen = [int(node[sy, sx])]
        dmin = distances_from(graph, chosen[0])
    choosable = mask[region] & np.isfinite(dmin)
    dmin = np.where(choosable, dmin, -1.0)  # never chosen
    dists = []
    for _ in range(n):
        j = int(np.argmax(dmin))
        chosen.append(j)
        d = distances_from(graph, j)
        dists.append(d)
        dmin = np.minimum(dmin, np.where(np.isfinite(d), d, -1.0))
    # nearest-neighbour order from the start
    picks = chosen[1:]
    order, left = [], list(range(n))
    d_here = distances_from(graph, chosen[0])
    while left:
        k = min(left, key=lambda i: d_here[picks[i]])
        order.append(k)
        left.remove(k)
        d_here = dists[k]
    iy, ix = np.nonzero(region)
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
        sim.odometries[0] = Odometry(1, alphas=alphas, rng=rng)
        sim.odometries[0].reset(sim.poses()[0])

    if goals is None:
        goals = coverage_goals(occ_map, start, n_goals)
    goals = [tuple(g) for g in np.asarray(goals, dtype=np.float64).reshape(-1, 2)]
    if return_home:
        goals.append(start[:2])

    believed, truth, scans = [], [], []
    reached = 0
    length = 0.0
    last = sim.poses()[0][0, :2].copy()
    nav = sim.navs[0][0]
    end = sim.t + duration_s
    for gx, gy in goals:
        if sim.t >= end:
            break
        nav.set_goal(gx, gy, sim.t, timeout_s=goal_timeout_s, tolerance=0.1)
        while nav.status is Status.ACTIVE and sim.t < end:
            scanned = sim.steps % sim.scan_every == 0
            if scanned:
                true_pose = sim.poses()[0]
                believed.append(np.array(sim.estimates(true_pose)[0], dtype=np.float64))
                truth.append(true_pose[0].copy())
            sim.step()
            if scanned:
                scans.append(sim.ranges[0, 0].copy())
            now = sim.poses()[0][0, :2]
            length += float(np.hypot(*(now - last)))
            last = now.copy()
        reached += nav.status is Status.SUCCEEDED

    believed = np.array(believed).reshape(-1, 3)
    truth = np.array(truth).reshape(-1, 3)
    scans = np.array(scans, dtype=np.float32).reshape(len(believed), sim.lidar.beams)
    t_map = time.perf_counter()
    recorded = occupancy_from_scans(occ_map.frame, believed, scans, sim.lidar.range_max,
                                    angles=sim.angles, **model)
    final_true = sim.poses()[0]
    final_est = np.asarray(sim.estimates(final_true))
    err = np.hypot(*(believed[:, :2] - truth[:, :2]).T) if len(believed) else np.zeros(1)
    dth = angle_diff(final_est[0, 2], final_true[0, 2])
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


def robots_map(scenario: Scenario, true_map: OccupancyMap) -> OccupancyMap:
    """The map the robots know: the true one, or with localization.recorded_map the map
    a simulated mapping tour from home recorded (slightly wrong, as the thesis's
    gmapping map). As in the thesis, an arena has one recorded map that every run
    uses: the tour's seed is localization.map_seed."""
    if not scenario.localization.recorded_map:
        return true_map
    tour_seed = scenario.localization.map_seed
    home = (scenario.home.x, scenario.home.y)
    key = (true_map.data.tobytes(), true_map.frame, home, tour_seed)
    if key not in _RECORDED:
        _RECORDED.clear()  # one arena at a time: a process runs one condition's worlds
        recorded = mapping_tour(true_map, home, seed=tour_seed)[0]
        # the robots plan on this map only: a room the tour left unmapped is one
        # they would never drive to, and the run would silently collect nothing
        check_reachable(scenario, recorded, "localization.recorded_map",
                        " on the map the mapping tour recorded (set recorded_map = false "
                        "to plan on the true map)")
        _RECORDED[key] = recorded
    return _RECORDED[key]


_RECORDED: dict = {}  # the recorded map of the arena last asked for
