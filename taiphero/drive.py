"""Drive-only simulation: robots that navigate to goals in one world (no pheromone).

The sense -> decide -> act part of a step, without the foraging behaviour: pymunk
physics (taiphero.physics), the LDS laser at 5 Hz seeing walls and the other
robots (taiphero.kernels.lidar), and one move_base `Navigator` per robot on its
own costmap. Robots navigate on an estimate of their pose: the truth
(`ground_truth`), wheel odometry with the AMCL noise model (`odometry`), which
drifts as a robot without a localizer would, or amcl's particle filter on that
odometry and the laser (`amcl`, started from the true start pose with amcl's
initial spread); the laser is cast from the true pose and its returns are placed
on the costmap at the estimated one, as on a real robot.
Used by `taiphero drive`, the tests and the benchmark, and the base the foraging
simulation builds on.
"""

from __future__ import annotations

import math
import time

import numpy as np
import taichi as ti

from taiphero import backend, physics
from taiphero.config import LidarConfig, LocalizationConfig
from taiphero.costmap import Costmap
from taiphero.kernels import RobotLayer, scan
from taiphero.kernels.lidar import beam_directions
from taiphero.localization import AMCL
from taiphero.maps import OccupancyMap
from taiphero.navigation import Navigator, NavParams, Status
from taiphero.odometry import Odometry

LOCALIZATION = ("ground_truth", "odometry", "amcl")

FOOTPRINT_BOX = (float(physics.FOOTPRINT[:, 0].min()), float(physics.FOOTPRINT[:, 0].max()),
                 float(physics.FOOTPRINT[:, 1].min()), float(physics.FOOTPRINT[:, 1].max()))


class DriveSim:
    """One world: `n` Burgers on `occ_map`, each with a laser and a navigator."""

    def __init__(self, occ_map: OccupancyMap, start_poses, lidar: LidarConfig | None = None,
                 nav: NavParams | None = None, seed: int = 0, dt: float = 0.1,
                 substeps: int = 10, localization: str = "ground_truth",
                 amcl: LocalizationConfig | None = None,
                 robot_map: OccupancyMap | None = None):
        if localization not in LOCALIZATION:
            raise ValueError(f"localization must be one of {LOCALIZATION}, not {localization!r}")
        backend.init()
        self.map = occ_map
        self.frame = occ_map.frame
        self.lidar = lidar or LidarConfig()
        self.dt = dt
        start = np.asarray(start_poses, dtype=np.float64)
        self.n = len(start)
        self.physics = physics.PhysicsWorld(occ_map, self.n, start, dt=dt, substeps=substeps)
        # the map the robots know (a recorded one, where given) for costmaps and amcl;
        # physics and the laser keep the true walls
        self.robot_map = robot_map or occ_map
        self.nav = [Navigator(Costmap(self.robot_map), nav) for _ in range(self.n)]
        self.seed = seed
        streams = np.random.SeedSequence(seed).spawn(1)
        self.odometry = None
        self.amcl = None
        if localization != "ground_truth":
            self.odometry = Odometry(self.n, rng=np.random.default_rng(streams[0]))
            self.odometry.reset(self.physics.poses())
        if localization == "amcl":
            self.amcl = AMCL([self.robot_map], self.n, self.lidar.beams,
                             self.lidar.range_max, amcl, seeds=[seed])
            self.amcl.reset(start[None], self.odometry.poses[None])
        self.t = 0.0
        self.steps = 0
        self.scans = 0
        self.scan_every = max(1, round(1.0 / (self.lidar.rate_hz * dt)))
        blocked = occ_map.occupied_mask().astype(np.uint8)[None]
        self.occ = ti.field(ti.u8, blocked.shape)
        self.occ.from_numpy(blocked)
        self.robots = RobotLayer(1, self.frame.shape, FOOTPRINT_BOX, self.frame.resolution)
        self.ranges = np.zeros((1, self.n, self.lidar.beams), np.float32)
        self.angles = np.arange(self.lidar.beams) * (2 * math.pi / self.lidar.beams)
        beam_directions(self.lidar.beams)  # warm the direction cache
        self.timing = {"sense": 0.0, "decide": 0.0, "plan+control": 0.0, "act": 0.0}

    def pose_cells(self, poses: np.ndarray) -> np.ndarray:
        cx, cy = self.frame.world_to_cell(poses[:, 0], poses[:, 1])
        th = self.frame.heading_to_grid(poses[:, 2])
        return np.stack([cx, cy, th], axis=-1)[None].astype(np.float32)

    def estimates(self, true_poses: np.ndarray) -> np.ndarray:
        """The poses the robots believe they have."""
        if self.amcl is not None:
            return self.amcl.estimate(self.odometry.poses[None])[0]
        return true_poses if self.odometry is None else self.odometry.poses

    def sense(self, poses: np.ndarray) -> None:
        """One scan from the true poses; amcl filters it, the costmaps take it at the
        (updated) estimates."""
        pc = self.pose_cells(poses)
        self.robots.update(pc)
        lc = self.lidar
        scan(self.occ, pc, self.ranges, self.frame.resolution, lc.range_min, lc.range_max,
             lc.noise_sigma, seeds=[self.seed], counter=self.scans, robots=self.robots)
        self.scans += 1
        if self.amcl is not None:
            self.amcl.update(self.odometry.poses[None], self.ranges)
        estimates = self.estimates(poses)
        for i, nav in enumerate(self.nav):
            nav.observe(estimates[i], self.ranges[0, i], self.angles, lc.range_max)

    def step(self, decide=None) -> None:
        """One control step: laser (every scan_every steps), decide, navigators, physics.

        decide(true_poses, estimates) may set navigation goals and returns the robots
        it drives directly, {robot: (v, w)}, bypassing their navigators.
        """
        t0 = time.perf_counter()
        poses = self.physics.poses()
        if self.steps % self.scan_every == 0:
            self.sense(poses)
        est = self.estimates(poses)
        td = time.perf_counter()
        direct = decide(poses, est) if decide is not None else {}
        t1 = time.perf_counter()
        vel = self.physics.velocities()
        cmd = np.array([direct[i] if i in direct else nav.control(est[i], vel[i], self.t)
                        for i, nav in enumerate(self.nav)])
        t2 = time.perf_counter()
        self.physics.step(cmd)
        if self.odometry is not None:
            self.odometry.update(self.physics.poses())
        self.steps += 1
        self.t = self.steps * self.dt  # no drift from summing dt
        t3 = time.perf_counter()
        self.timing["sense"] += td - t0
        self.timing["decide"] += t1 - td
        self.timing["plan+control"] += t2 - t1
        self.timing["act"] += t3 - t2

    def run_until_done(self, max_time_s: float) -> None:
        """Step until no navigator is active, or max_time_s of simulated time passed."""
        end = self.t + max_time_s
        while self.t < end and any(n.status is Status.ACTIVE for n in self.nav):
            self.step()


def random_goals(occ_map: OccupancyMap, start: tuple[float, float], n: int, seed: int,
                 clearance: float = 0.35) -> np.ndarray:
    """n goals (n, 2) at random cells at least `clearance` m from any obstacle and
    connected to `start` through cells the robot fits in."""
    from scipy import ndimage

    cm = Costmap(occ_map)
    dist = ndimage.distance_transform_edt(~cm.lethal()) * occ_map.frame.resolution
    labels, _ = ndimage.label(dist > cm.inscribed_radius)
    sx, sy = occ_map.frame.cell_of(*start)
    iy, ix = np.nonzero((dist >= clearance) & (labels == labels[sy, sx]))
    if len(iy) == 0:
        raise ValueError("no free cell with that clearance is reachable from the start")
    pick = np.random.default_rng(seed).choice(len(iy), n, replace=len(iy) < n)
    return np.stack(occ_map.frame.cell_center(ix[pick], iy[pick]), axis=1)


def goal_run(occ_map: OccupancyMap, home: tuple[float, float], n_robots: int, n_goals: int,
             seed: int, timeout_s: float = 120.0, progress=None,
             localization: str = "ground_truth", amcl: LocalizationConfig | None = None,
             robot_map: OccupancyMap | None = None) -> list[dict]:
    """Each robot drives to n_goals random reachable goals in turn; one record per goal
    (final_error_m: true distance to the goal; estimate_error_m: true vs believed pose)."""
    start = physics.grid_start_poses(occ_map, n_robots, home)
    sim = DriveSim(occ_map, start, seed=seed, localization=localization, amcl=amcl,
                   robot_map=robot_map)
    goals = [random_goals(sim.robot_map, tuple(start[i, :2]), n_goals, seed * 1000 + i)
             for i in range(n_robots)]
    done = [0] * n_robots
    began = [0.0] * n_robots
    rows: list[dict] = []
    for i, nav in enumerate(sim.nav):
        nav.set_goal(*goals[i][0], 0.0, timeout_s=timeout_s)
    while any(n.status is Status.ACTIVE for n in sim.nav):
        sim.step()
        poses = sim.physics.poses()
        est = sim.estimates(poses)
        for i, nav in enumerate(sim.nav):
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


def realtime_factor(occ_map: OccupancyMap, n_robots: int, home: tuple[float, float],
                    goals: np.ndarray, sim_s: float = 60.0, seed: int = 0) -> dict:
    """Drive n robots between goals for sim_s seconds; simulated / wall-clock time, by phase."""
    start = physics.grid_start_poses(occ_map, n_robots, home)
    sim = DriveSim(occ_map, start, seed=seed)
    k = 0
    t0 = time.perf_counter()
    while sim.t < sim_s:
        for nav in sim.nav:
            if nav.status is not Status.ACTIVE:
                nav.set_goal(*goals[k % len(goals)], sim.t, timeout_s=60.0, tolerance=0.1)
                k += 1
        sim.step()
    wall = time.perf_counter() - t0
    return {"realtime_factor": sim.t / wall, "robot_seconds_per_s": n_robots * sim.t / wall,
            "goals": k, **{f"{p}_s": v for p, v in sim.timing.items()}, "wall_s": wall}
