"""Goals for the drive check and the mapping tour: random reachable goals, and the
goal run that drives robots to them (``taiphero drive``)."""

from __future__ import annotations

import numpy as np

from taiphero.core.config import LocalizationConfig
from taiphero.core.maps import OccupancyMap
from taiphero.core.reach import reachable_clear
from taiphero.engine.drive import DriveSim
from taiphero.robot.costmap import Costmap
from taiphero.robot.move_base import Status
from taiphero.robot.nav_params import NavParams
from taiphero.world import starts


def clear_reachable(occ_map: OccupancyMap, start, clearance: float) -> np.ndarray:
    """Cells at least clearance from any lethal cell of the map's costmap that a robot
    at start = (x, y) reaches through cells it fits in (the costmap's inscribed radius)."""
    cm = Costmap(occ_map)
    cell = occ_map.frame.cell_of(*start)
    try:
        return reachable_clear(~cm.lethal(), occ_map.frame.resolution, cm.inscribed_radius,
                               cell, clearance)
    except ValueError:
        raise ValueError(f"start {tuple(start)} is not where the robot fits") from None


def random_goals(occ_map: OccupancyMap, start: tuple[float, float], n: int, seed: int,
                 clearance: float = 0.35) -> np.ndarray:
    """n goals (n, 2) at random cells at least `clearance` m from any obstacle and
    connected to `start` through cells the robot fits in."""
    iy, ix = np.nonzero(clear_reachable(occ_map, start, clearance))
    if len(iy) == 0:
        raise ValueError("no free cell with that clearance is reachable from the start")
    pick = np.random.default_rng(seed).choice(len(iy), n, replace=len(iy) < n)
    return np.stack(occ_map.frame.cell_center(ix[pick], iy[pick]), axis=1)


def goal_run(occ_map: OccupancyMap, home: tuple[float, float], n_robots: int, n_goals: int,
             seed: int, timeout_s: float = 120.0, progress=None,
             localization: str = "ground_truth", amcl: LocalizationConfig | None = None,
             robot_map: OccupancyMap | None = None, nav: NavParams | None = None) -> list[dict]:
    """Each robot drives to n_goals random reachable goals in turn; one record per goal
    (final_error_m: true distance to the goal; estimate_error_m: true vs believed pose)."""
    start = starts.grid_start_poses(occ_map, n_robots, home)
    sim = DriveSim(occ_map, start, seed=seed, localization=localization, amcl=amcl,
                   robot_map=robot_map, nav=nav)
    goals = [random_goals(sim.robot_maps[0], tuple(start[i, :2]), n_goals, seed * 1000 + i)
             for i in range(n_robots)]
    done = [0] * n_robots
    began = [0.0] * n_robots
    rows: list[dict] = []
    for i, nav in enumerate(sim.navs[0]):
        nav.set_goal(*goals[i][0], 0.0, timeout_s=timeout_s)
    while any(n.status is Status.ACTIVE for n in sim.navs[0]):
        sim.step()
        poses = sim.poses()[0]
        est = sim.estimates(poses)
        for i, nav in enumerate(sim.navs[0]):
            if nav.status is Status.ACTIVE or done[i] >= n_goals:
                continue
            gx, gy = goals[i][done[i]]
            rows.append({"robot": i, "goal": done[i], "goal_x": gx, "goal_y": gy,
                         "status": nav.status.value, "reason": nav.reason,
                         "time_s": round(sim.t - began[i], 3),
                         "final_error_m": float(np.hypot(poses[i, 0] - gx, poses[i, 1] - gy)),
                         "estimate_error_m": float(np.hypot(*(poses[i, :2] - est[i, :2])))})
            done[i] += 1
            if progress:
                progress()
            if done[i] < n_goals:
                began[i] = sim.t
                nav.set_goal(*goals[i][done[i]], sim.t, timeout_s=timeout_s)
    return rows
