"""Drive-only simulation: robots that navigate to goals in one world (no pheromone).

The sense -> decide -> act part of a step, without the foraging behaviour: pymunk
physics (taiphero.world.physics), the LDS laser at 5 Hz seeing walls and the other
robots (taiphero.kernels.lidar), and one move_base `Navigator` per robot on its
own costmap. Robots navigate on an estimate of their pose: the truth
(`ground_truth`), wheel odometry with the AMCL noise model (`odometry`), which
drifts as a robot without a localizer would, or amcl's particle filter on
odometry and the laser (`amcl`, started from the true start pose with amcl's
initial spread; its odometry is the true motion, as Gazebo's diff drive gives
turtlebot3, or the noisy one); the laser is cast from the true pose and its
returns are placed on the costmap at the estimated one, as on a real robot.
Used by `taiphero drive`, the tests and the benchmark, and the base the foraging
simulation builds on.
"""

from __future__ import annotations

import math
import time

import numpy as np
import taichi as ti

from taiphero.core import backend, robot
from taiphero.core.config import LidarConfig, LocalizationConfig
from taiphero.core.maps import OccupancyMap
from taiphero.kernels import RobotLayer, fields, scan
from taiphero.kernels import costmap as obstacle_layer
from taiphero.kernels.angles import beam_directions
from taiphero.kernels.lidar import clearance
from taiphero.robot.amcl import AMCL
from taiphero.robot.control_step import control_state
from taiphero.robot.costmap import Costmap, CostmapStack, costmap_stack, update_stack
from taiphero.robot.dwa import beam_sectors
from taiphero.robot.move_base import Navigator, Status
from taiphero.robot.nav_params import NavParams
from taiphero.robot.nav_state import NavState
from taiphero.robot.path_tracking import PathTracks
from taiphero.robot.planner_pool import PlannerPool
from taiphero.world import physics
from taiphero.world.odometry import Odometry, update_worlds

LOCALIZATION = ("ground_truth", "odometry", "amcl")

FOOTPRINT_BOX = (float(robot.FOOTPRINT[:, 0].min()), float(robot.FOOTPRINT[:, 0].max()),
                 float(robot.FOOTPRINT[:, 1].min()), float(robot.FOOTPRINT[:, 1].max()))


class DriveSim:
    """B worlds of `n` Burgers each on `occ_map`, in lockstep; each robot has a laser
    and a navigator. Every kernel (laser, amcl, the costmaps' obstacle layers) runs
    once for all robots of all worlds, and so does physics (one PhysicsBatch);
    odometry and navigators are per world.

    start_poses: (n, 3) for one world, or (B, n, 3); seeds: one per world (default
    [seed]); robot_maps: the map the robots of each world know (default robot_map,
    or the true map). A world's results do not depend on the others in its batch.
    """

    def __init__(self, occ_map: OccupancyMap, start_poses, lidar: LidarConfig | None = None,
                 nav: NavParams | None = None, seed: int = 0, dt: float = 0.1,
                 substeps: int = 10, localization: str = "ground_truth",
                 amcl: LocalizationConfig | None = None,
                 robot_map: OccupancyMap | None = None, seeds=None, robot_maps=None):
        if localization not in LOCALIZATION:
            raise ValueError(f"localization must be one of {LOCALIZATION}, not {localization!r}")
        backend.init()
        fields.reclaim()  # the fields of simulations gone, with their compiled kernels
        self.map = occ_map
        self.frame = occ_map.frame
        self.lidar = lidar or LidarConfig()
        self.dt = dt
        start = np.asarray(start_poses, dtype=np.float64)
        if start.ndim == 2:
            start = start[None]
        B, n = start.shape[:2]
        self.worlds, self.n = B, n
        self.seeds = [int(v) for v in (seeds if seeds is not None else [seed])]
        if len(self.seeds) != B:
            raise ValueError(f"need one seed per world: {B} worlds, {len(self.seeds)} seeds")
        self.seed = self.seeds[0]
        self.physics = physics.PhysicsBatch(occ_map, start, dt=dt, substeps=substeps)
        self._poses = None  # (the physics version, the poses)
        # the map the robots know (a recorded one, where given) for costmaps and amcl;
        # physics and the laser keep the true walls
        self.robot_maps = list(robot_maps) if robot_maps is not None \
            else [robot_map or occ_map] * B
        nav = nav or NavParams(dt=dt)
        self.nav_params = nav
        H, W = self.frame.shape
        self.layers = CostmapStack(B, n, (H, W))  # every robot's costmap layers
        # every robot's D* Lite, one pool
        self.planners = PlannerPool(B * n, (H, W), straight=nav.path_ties == "straight")
        self.tracks = PathTracks(B * n)  # every robot's global path, tracked at once
        self.nav_state = NavState(B * n)  # every robot's goal lifecycle, row b * n + i
        self.navs = []
        for b in range(B):
            first = None
            navs = []
            for i in range(n):
                cm = Costmap(self.robot_maps[b], inscribed_radius=nav.inscribed_radius,
                             inflation_radius=nav.inflation_radius,
                             cost_scaling=nav.cost_scaling, stack=self.layers, at=(b, i),
                             like=first)
                first = first or cm
                navs.append(Navigator(cm, nav, planner=(self.planners, b * n + i),
                                      tracks=(self.tracks, b * n + i),
                                      state=(self.nav_state, b * n + i)))
            self.navs.append(navs)
        self._costmaps = [nav.costmap for navs in self.navs for nav in navs]
        self._navs_flat = [nav for navs in self.navs for nav in navs]  # row b * n + i
        self._rows = np.arange(B * n)
        self._cost_stack, _ = costmap_stack(self._costmaps)  # a view: row b * n + i
        self._blind = np.ascontiguousarray(
            np.stack([nv[0].costmap.mark_blind for nv in self.navs]).astype(np.uint8))
        # a box per robot holding its marked cells, so that a scan reads only there
        self._marked = obstacle_layer.marked_boxes(self.layers.sensed.view(np.uint8))
        self.odometries = None
        self.amcl = None
        # amcl on Gazebo's "world" odometry is given the true motion
        exact = localization == "amcl" and (amcl or LocalizationConfig()).odometry_source == "world"
        if localization != "ground_truth" and not exact:
            self.odometries = [
                Odometry(n, rng=np.random.default_rng(np.random.SeedSequence(s).spawn(1)[0]))
                for s in self.seeds]
            for od, pose in zip(self.odometries, self.poses(), strict=True):
                od.reset(pose)
        if localization == "amcl":
            self.amcl = AMCL(self.robot_maps, n, self.lidar.beams, self.lidar.range_max, amcl,
                             seeds=self.seeds)
            self.amcl.reset(start, self.odometry_poses())
        self.t = 0.0
        self.steps = 0
        self.scans = 0
        self.scan_every = max(1, round(1.0 / (self.lidar.rate_hz * dt)))
        blocked = occ_map.occupied_mask().astype(np.uint8)
        # the laser reads only the walls' clearance (it always jumps), not the walls
        walls = np.ascontiguousarray(np.broadcast_to(clearance(blocked[None]), (B, H, W)))
        self.clear = fields.field(self, ti.u8, (B, H, W))
        self.clear.from_numpy(walls)
        self.robots = RobotLayer(B, self.frame.shape, FOOTPRINT_BOX, self.frame.resolution,
                                 walls=walls)
        self.ranges = np.zeros((B, n, self.lidar.beams), np.float32)
        # the robots whose amcl filtered in this step (amcl publishes a pose then)
        self.filtered = np.zeros((B, n), bool)
        self.angles = np.arange(self.lidar.beams) * (2 * math.pi / self.lidar.beams)
        self._dirs = beam_directions(self.lidar.beams)  # the same angles' (cos, sin)
        self._front, self._rear = beam_sectors(self.angles)
        # wall seconds by phase, each apart: "sense" is the laser and the costmaps,
        # "localize" amcl and the estimates
        self.timing = {"sense": 0.0, "localize": 0.0, "decide": 0.0, "plan+control": 0.0,
                       "act": 0.0}

    # --- state ----------------------------------------------------------------------------

    def poses(self) -> np.ndarray:
        """(B, n, 3) true poses, read-only: a step asks for them several times, and
        they change only when a world steps or a robot is placed."""
        key = self.physics.version
        if self._poses is None or self._poses[0] != key:
            poses = self.physics.poses()
            poses.flags.writeable = False
            self._poses = (key, poses)
        return self._poses[1]

    def odometry_poses(self) -> np.ndarray:
        """(B, n, 3) the odometry poses (the true ones, for amcl on "world" odometry)."""
        if self.odometries is None:
            return self.poses()
        return np.stack([od.poses for od in self.odometries])

    def pose_cells(self, poses: np.ndarray) -> np.ndarray:
        """float32 (B, n, 3) continuous cells and grid heading of (n, 3) or (B, n, 3) poses."""
        poses = np.asarray(poses)
        if poses.ndim == 2:
            poses = poses[None]
        cx, cy = self.frame.world_to_cell(poses[..., 0], poses[..., 1])
        th = self.frame.heading_to_grid(poses[..., 2])
        return np.stack([cx, cy, th], axis=-1).astype(np.float32)

    def estimates_all(self, true_poses: np.ndarray) -> np.ndarray:
        """(B, n, 3) poses the robots believe they have."""
        if self.amcl is not None:
            return self.amcl.estimate(self.odometry_poses())
        return true_poses if self.odometries is None else self.odometry_poses()

    def estimates(self, true_poses: np.ndarray) -> np.ndarray:
        """World 0's (n, 3) believed poses, from its (n, 3) true poses."""
        if self.amcl is None and self.odometries is None:
            return true_poses
        return self.estimates_all(None)[0]

    # --- the step -------------------------------------------------------------------------

    def sense(self, poses: np.ndarray) -> None:
        """One scan from the true poses (B, n, 3); amcl filters it, the costmaps take
        it at the (updated) estimates."""
        pc = self.pose_cells(poses)
        self.robots.update(pc)
        lc = self.lidar
        scan(None, pc, self.ranges, self.frame.resolution, lc.range_min, lc.range_max,
             lc.noise_sigma, seeds=self.seeds, counter=self.scans, robots=self.robots,
             clear=self.clear)
        self.scans += 1
        t0 = time.perf_counter()
        if self.amcl is not None:
            self.filtered = self.amcl.update(self.odometry_poses(), self.ranges)
        est = self.estimates_all(poses)
        self.timing["localize"] += time.perf_counter() - t0
        cx, cy = self.frame.world_to_cell(est[..., 0], est[..., 1])
        sensor = obstacle_layer.sensor_rows(cx, cy, self.frame.heading_to_grid(est[..., 2]))
        box = obstacle_layer.empty_boxes(self.worlds, self.n, self.frame.shape)
        p = self.navs[0][0].p
        sensed, marked = self.layers.sensed.view(np.uint8), self._marked
        obstacle_layer.mark_and_clear(sensed, self._blind, self.ranges, sensor, self._dirs,
                                      box, marked, self.frame.resolution, lc.range_max,
                                      p.obstacle_range_m, p.raytrace_range_m)
        # the scan marked only within box, and everything else only clears (a
        # recovery's costmap reset): the marks lie within both boxes' union
        np.minimum(marked[..., 0::2], box[..., 0::2], out=marked[..., 0::2])
        np.maximum(marked[..., 1::2], box[..., 1::2], out=marked[..., 1::2])
        obstacle_layer.shrink_boxes(sensed, marked)
        update_stack(self.layers, self._costmaps, box)
        r = np.where(np.isneginf(self.ranges), 0.0, self.ranges)
        front = r[..., self._front].min(axis=-1)
        rear = r[..., self._rear].min(axis=-1)
        self.nav_state.front_clearance[:] = front.ravel()
        self.nav_state.rear_clearance[:] = rear.ravel()

    def step(self, decide=None) -> None:
        """One control step: laser (every scan_every steps), decide, navigators, physics.

        decide(true_poses, estimates), both (B, n, 3), may set navigation goals and
        returns, per world, the robots it drives directly, {robot: (v, w)}, bypassing
        their navigators.
        """
        t0 = time.perf_counter()
        localized = self.timing["localize"]
        poses = self.poses()
        self.filtered[:] = False
        if self.steps % self.scan_every == 0:
            self.sense(poses)
        est = self.estimates_all(poses)
        td = time.perf_counter()
        direct = decide(poses, est) if decide is not None else [{}] * self.worlds
        t1 = time.perf_counter()
        cmds = np.zeros((self.worlds, self.n, 2))
        vel = self.physics.velocities()
        # the robots decide drives directly, then every other robot's move_base: the
        # goal lifecycles as arrays, global searches in one launch, arc scorings in one
        navs, rows = self._navs_flat, self._rows
        if any(direct):
            driven = np.zeros(self.worlds * self.n, bool)
            for b, d in enumerate(direct):
                for i, cmd in d.items():
                    cmds[b, i] = cmd
                    driven[b * self.n + i] = True
            rows = np.flatnonzero(~driven)
            navs = [self._navs_flat[k] for k in rows.tolist()]
        flat = cmds.reshape(-1, 2)
        flat[rows] = control_state(navs, rows, est.reshape(-1, 3)[rows],
                                   vel.reshape(-1, 2)[rows], self.t, self.tracks,
                                   self._cost_stack)
        t2 = time.perf_counter()
        self.physics.step(cmds)
        if self.odometries is not None:
            update_worlds(self.odometries, self.poses())
        self.steps += 1
        self.t = self.steps * self.dt  # no drift from summing dt
        t3 = time.perf_counter()
        self.timing["sense"] += td - t0 - (self.timing["localize"] - localized)
        self.timing["decide"] += t1 - td
        self.timing["plan+control"] += t2 - t1
        self.timing["act"] += t3 - t2

    def run_until_done(self, max_time_s: float) -> None:
        """Step until no navigator is active, or max_time_s of simulated time passed."""
        end = self.t + max_time_s
        while self.t < end and any(n.status is Status.ACTIVE for nv in self.navs for n in nv):
            self.step()
