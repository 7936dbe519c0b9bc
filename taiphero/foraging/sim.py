"""The foraging simulation of one world: the thesis's experiment, step by step.

sense -> localize -> decide -> act -> stigmergy -> record, at the 10 Hz control rate:
the drive-only simulation (taiphero.engine.drive: physics, laser, amcl, move_base) senses,
localizes and acts; here each robot's state machine (taiphero.foraging.controller) decides
from the resource sensor, the pheromone sensor and its estimated pose, the Levy
walk and the follower choose goals, robots driving home deposit on their local
maps, the maps evaporate and are merged and broadcast at their periods, and the
recorder keeps events, a 1 Hz trajectory and pheromone snapshots.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from taiphero.core import robot
from taiphero.core.config import Scenario
from taiphero.core.errors import InputError, SimulationError
from taiphero.core.procfs import kib_field
from taiphero.engine.drive import DriveSim
from taiphero.engine.tour import robots_map
from taiphero.foraging import follower, levy
from taiphero.foraging.controller import CODES, STATES, State, transition_array
from taiphero.foraging.pheromone import PheromoneMaps
from taiphero.foraging.recorder import Recorder
from taiphero.foraging.resources import ResourceMap
from taiphero.kernels.pheromone import P_MAX
from taiphero.robot import amcl, nav_state, planner_pool
from taiphero.robot.costmap import cost_of_distance
from taiphero.robot.nav_params import NavParams
from taiphero.world import starts
from taiphero.world.arena import scenario_map

SNAPSHOT_PERIOD_S = 10.0


def start_at_home(scenario: Scenario, occ, n: int) -> np.ndarray:
    """(n, 3) start poses: robots on a ring around home's centre, facing out, far
    enough apart that they can turn on the spot without touching, while the ring
    lies inside the home disk (three robots: 0.18 m from the centre); a larger swarm
    on a 0.35 m lattice around home, nearest first."""
    home = scenario.home
    apart = 2 * robot.CIRCUMSCRIBED_RADIUS + 0.01
    ring = 0.0 if n == 1 else apart / (2 * math.sin(math.pi / n))
    if ring <= home.radius:
        a = np.linspace(0, 2 * math.pi, n, endpoint=False)
        poses = np.column_stack([home.x + ring * np.cos(a), home.y + ring * np.sin(a),
                                 np.arctan2(np.sin(a), np.cos(a))])
        if starts.clear_of_walls(occ, poses[:, :2], robot.CIRCUMSCRIBED_RADIUS):
            return poses
    try:
        return starts.grid_start_poses(occ, n, (home.x, home.y))
    except ValueError as e:
        raise InputError(scenario.source, "robots.count", f"{n} robots do not fit in the "
                         f"map's free space ({e})") from None


# per robot and map cell besides the planner: costmap (sensed, cost, combined lethal,
# change versions) and its share of the batch's stacked arrays
COSTMAP_BYTES_PER_CELL = 8


def _available_memory() -> int | None:
    """Bytes of memory available to a new process (Linux's MemAvailable, else the
    physical memory), or None where neither is known."""
    have = kib_field("/proc/meminfo", "MemAvailable")
    if have is not None:
        return have
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(scenario: Scenario, shape: tuple[int, int], worlds: int, n: int) -> None:
    """A swarm whose planners and costmaps cannot fit in this machine's memory is an
    input error (robots.count), not a crash minutes later."""
    where = f"{n} robots x {worlds} worlds on a {shape[1]} x {shape[0]} cell map"
    if worlds * n * (shape[0] + 2) * (shape[1] + 2) >= planner_pool.MAX_CELLS:
        raise InputError(scenario.source, "robots.count",
                         f"{where} are more planner cells than one process can index (2^30)")
    need = planner_pool.pool_bytes(worlds * n, shape) \
        + worlds * n * shape[0] * shape[1] * COSTMAP_BYTES_PER_CELL
    if scenario.localization.mode == "amcl":
        need += worlds * n * amcl.bytes_per_robot(scenario.localization.max_particles)
    have = _available_memory()
    if have is not None and need > have:
        raise InputError(scenario.source, "robots.count",
                         f"{where} need about {need / 2 ** 30:.1f} GiB for their planners and "
                         f"costmaps; {have / 2 ** 30:.1f} GiB are available (fewer robots, or "
                         f"fewer --worlds)")


class ForagingSim:
    """The foraging experiment in B worlds at once: one scenario and kind (pheromone
    or baseline), one seed per world (`seeds`, default [seed]). Each world has its
    own robots, random streams and recorder, and its results are the same whether it
    runs alone or in a batch. Per-world state is indexed by world: seeds[b],
    recorders[b], world_states[b], robot_maps[b], summary(b)."""

    def __init__(self, scenario: Scenario, seed: int = 0, baseline: bool = False,
                 robots: int | None = None, seeds=None, start_poses=None):
        self.scenario = scenario
        self.seeds = [int(v) for v in (seeds if seeds is not None else [seed])]
        self.worlds = B = len(self.seeds)
        self.baseline = baseline
        self.map = scenario_map(scenario)
        self.robot_maps = [robots_map(scenario, self.map)] * B
        n = robots or scenario.robots.count
        if start_poses is not None:
            start = np.asarray(start_poses, np.float64).reshape(n, 3)
        else:
            start = start_at_home(scenario, self.map, n)
        check_memory(scenario, self.map.frame.shape, B, n)
        self.rngs = [np.random.default_rng(np.random.SeedSequence(s).spawn(2)[1])
                     for s in self.seeds]
        self.drive = DriveSim(self.map, np.tile(start, (B, 1, 1)), lidar=scenario.lidar,
                              seeds=self.seeds, localization=scenario.localization.mode,
                              amcl=scenario.localization, robot_maps=self.robot_maps,
                              nav=NavParams.from_config(scenario.navigation))
        self.n = n
        # a walk goal keeps behaviour.walk_wall_margin_m from obstacles: the cost there
        nav = self.drive.nav_params
        self._walk_cost = int(cost_of_distance(scenario.behaviour.walk_wall_margin_m,
                                               nav.inscribed_radius, nav.inflation_radius,
                                               nav.cost_scaling))
        self.resources = ResourceMap(scenario.resources)
        self.target = int(np.argmax(self.resources.quality))  # the baseline's resource
        self.pheromone = PheromoneMaps(self.robot_maps, n, scenario.pheromone, scenario.sensor)
        self.codes = np.full((B, n), CODES[State.IDLE], np.int8)  # every robot's state
        self.carrying = np.full((B, n), -1)
        self.last_deposit = np.zeros((B, n, 3))  # the pose of each robot's last blob
        self.recorders = [Recorder(n) for _ in range(B)]
        self._next_evaporation = scenario.pheromone.update_period_s
        self._next_broadcast = scenario.pheromone.broadcast_period_s
        self.wall_time_s = 0.0
        self._record(0.0, snapshot=True)
        self._next_record = 1.0
        self._next_snapshot = SNAPSHOT_PERIOD_S

    @property
    def t(self) -> float:
        return self.drive.t

    @property
    def world_states(self) -> list[list[State]]:
        """world_states[b][i]: robot i of world b's state (from the codes array)."""
        return [[STATES[c] for c in row] for row in self.codes.tolist()]

    # --- decide -------------------------------------------------------------------------

    def _enter(self, b: int, i: int, state: State, est) -> None:
        nav, bh, t = self.drive.navs[b][i], self.scenario.behaviour, self.t
        self.recorders[b].event(t, i, "state", state=state.value)
        self.codes[b, i] = CODES[state]
        if state is State.DRIVE_HOME:
            self._home_goal(nav)
            self.last_deposit[b, i] = est
        elif state is State.TO_RESOURCE:
            r = self.scenario.resources[self.target]
            nav.set_goal(r.x, r.y, t, timeout_s=bh.home_timeout_s, tolerance=0.5 * r.radius)
        else:
            nav.cancel()

    def _home_goal(self, nav) -> None:
        """The drive-home goal: the home's centre, within move_base's own tolerance
        where reaching it is how a robot knows it is home, else within half the
        home disc (the robot is home on entering the disc anyway)."""
        home, bh = self.scenario.home, self.scenario.behaviour
        tolerance = None if bh.home_reached == "goal" else 0.5 * home.radius
        nav.set_goal(home.x, home.y, self.t, timeout_s=bh.home_timeout_s,
                     tolerance=tolerance)

    def decide(self, poses: np.ndarray, est: np.ndarray) -> list[dict]:
        """Every robot's FSM transition and action from (B, n, 3) true and estimated
        poses; returns, per world, the robots driven directly (the reactive follower).
        The transitions and the deposits are array operations over all robots; Python
        visits only the robots whose state changed or that need a new goal, world by
        world and robot by robot (the order each world's random stream is drawn in)."""
        sc, bh, t = self.scenario, self.scenario.behaviour, self.t
        if t < sc.robots.start_delay_s:
            return [{}] * self.worlds
        pose_cells = self.drive.pose_cells(est)
        under = self.resources.at(est[..., 0].ravel(), est[..., 1].ravel()).reshape(est.shape[:2])
        # the baseline's robots use no pheromone (and lay none: its maps stay empty)
        sums = self.pheromone.sums if self.baseline else self.pheromone.sense(pose_cells)
        seen = sums.max(axis=-1) >= bh.detection_threshold
        status = self.drive.nav_state.status.reshape(est.shape[:2])  # a view
        active = status == nav_state.ACTIVE
        if bh.home_reached == "goal":  # move_base reported the drive-home goal reached
            at_home = (self.codes == CODES[State.DRIVE_HOME]) & (status == nav_state.SUCCEEDED)
        else:
            at_home = np.hypot(est[..., 0] - sc.home.x,
                               est[..., 1] - sc.home.y) <= sc.home.radius
        # the follower action reads its sensor between goals, not during one
        following = None
        if bh.follow_lost_check == "goal_end" and bh.follower_mode == "nav_goal":
            following = (self.codes == CODES[State.FOLLOW]) & active
        new = transition_array(self.codes, under, seen, at_home, self.baseline, self.target,
                               following)
        for b, i in np.argwhere(new != self.codes):
            old, state, rec = STATES[self.codes[b, i]], STATES[new[b, i]], self.recorders[b]
            if old is State.DRIVE_HOME:
                k = int(self.carrying[b, i])
                rec.event(t, i, "delivered", resource=self.resources.names[k],
                          quality=float(self.resources.quality[k]))
                self.carrying[b, i] = -1
            if state is State.DRIVE_HOME:
                k = int(under[b, i])
                self.carrying[b, i] = k
                rec.event(t, i, "resource_found", resource=self.resources.names[k],
                          quality=float(self.resources.quality[k]))
            self._enter(b, i, state, est[b, i])
            active[b, i] = status[b, i] == nav_state.ACTIVE
        amounts = np.zeros(est.shape[:2], np.float32)
        home_bound = new == CODES[State.DRIVE_HOME]
        if not self.baseline:  # drivers home deposit on the way (behaviour.deposit_trigger)
            lay = home_bound & self._deposit_due(est)
            if lay.any():
                amounts[lay] = self.resources.quality[self.carrying[lay]]
                self.last_deposit[lay] = est[lay]
                self.pheromone.deposit(pose_cells, amounts)
        reactive = bh.follower_mode == "reactive"
        act = ~active & (new != CODES[State.IDLE])
        if reactive:
            act |= new == CODES[State.FOLLOW]
        direct = [{} for _ in range(self.worlds)]
        for b, i in np.argwhere(act):
            command = self._act(b, i, STATES[new[b, i]], est[b, i], sums[b, i])
            if command is not None:
                direct[b][i] = command
        return direct

    def _deposit_due(self, est: np.ndarray) -> np.ndarray:
        """(B, n) the robots due a blob now, were they driving home."""
        last, bh, loc = self.last_deposit, self.scenario.behaviour, self.scenario.localization
        if bh.deposit_trigger == "distance":
            return np.hypot(est[..., 0] - last[..., 0],
                            est[..., 1] - last[..., 1]) >= bh.deposit_spacing_m
        if self.drive.amcl is not None:  # p_map_publisher: a blob per amcl pose
            return self.drive.filtered
        return amcl.update_due(last, est, loc.update_min_d, loc.update_min_a)

    def _act(self, b: int, i: int, state: State, est, sums) -> tuple[float, float] | None:
        """A new goal for robot i of world b whose navigator has none (or the reactive
        follower's wheel command, every step)."""
        nav, bh, t = self.drive.navs[b][i], self.scenario.behaviour, self.t
        if state is State.RANDOM_WALK:
            def fits(xs, ys):  # on this robot's own costmap: its map and what it saw,
                return nav.costmap.cost_at(xs, ys) < self._walk_cost  # off the walls

            gx, gy = levy.levy_goal(self.rngs[b], est[0], est[1], fits, bh.levy_mu,
                                    bh.levy_min_step_m, bh.levy_max_step_m,
                                    self.map.frame.resolution, bh.walk_blocked_end)
            nav.set_goal(gx, gy, t, timeout_s=bh.walk_timeout_s, tolerance=0.1)
        elif state is State.FOLLOW:
            if bh.follower_mode == "reactive":
                return follower.reactive_command(sums, self.scenario.sensor.angle_deg,
                                                 robot.MAX_V, robot.MAX_W)
            gx, gy = follower.goal_toward(sums, self.scenario.sensor.angle_deg, est,
                                          bh.follower_distance_m)
            nav.set_goal(gx, gy, t, timeout_s=bh.follower_timeout_s, tolerance=0.1)
        elif state is State.DRIVE_HOME:  # aborted: ask again
            self._home_goal(nav)
        elif state is State.TO_RESOURCE:
            r = self.scenario.resources[self.target]
            nav.set_goal(r.x, r.y, t, timeout_s=bh.home_timeout_s, tolerance=0.5 * r.radius)
        return None

    # --- the loop ---------------------------------------------------------------------------

    def step(self) -> None:
        self.drive.step(self.decide)
        t0 = time.perf_counter()
        t, pc = self.t, self.scenario.pheromone
        if not self.baseline:  # the baseline lays no pheromone: its maps stay empty
            if t >= self._next_evaporation - 1e-9:
                self.pheromone.evaporate()
                self._next_evaporation += pc.update_period_s
            if t >= self._next_broadcast - 1e-9:
                self.pheromone.broadcast()
                self._next_broadcast += pc.broadcast_period_s
        t1 = time.perf_counter()
        record = t >= self._next_record - 1e-9
        snapshot = t >= self._next_snapshot - 1e-9
        if record or snapshot:
            self._record(t, snapshot)
        if record:
            self._next_record += 1.0
        if snapshot:
            self._next_snapshot += SNAPSHOT_PERIOD_S
        timing = self.drive.timing
        timing["stigmergy"] = timing.get("stigmergy", 0.0) + t1 - t0
        timing["record"] = timing.get("record", 0.0) + time.perf_counter() - t1

    def _record(self, t: float, snapshot: bool) -> None:
        """The 1 Hz trajectory sample (true and estimated poses, states), and a
        central-map snapshot when due."""
        poses = self.drive.poses()
        est = self.drive.estimates_all(poses)
        self._guard_poses(t, poses)
        central = self.pheromone.central_numpy() if snapshot else None
        if snapshot:
            self._guard_pheromone(t, central)
        for b, rec in enumerate(self.recorders):
            rec.pose(t, poses[b], est[b], self.codes[b])
            if snapshot:
                rec.snapshot(t, central[b])

    def _guard_poses(self, t: float, poses: np.ndarray) -> None:
        """A robot that tunnelled out of the map (or whose pose is not finite) ends the
        run with an error, never silently."""
        x0, y0, x1, y1 = self.map.frame.bounds()
        bad = ~(np.isfinite(poses).all(axis=-1) & (poses[..., 0] >= x0) & (poses[..., 0] <= x1)
                & (poses[..., 1] >= y0) & (poses[..., 1] <= y1))
        if bad.any():
            b, i = (int(v) for v in np.argwhere(bad)[0])
            raise SimulationError(f"seed {self.seeds[b]}: robot {i} left the map at t = "
                                  f"{t:g} s (pose {np.round(poses[b, i], 3).tolist()})")

    def _guard_pheromone(self, t: float, central: np.ndarray) -> None:
        """The central map stays within 0..P_MAX (the clamp) and finite."""
        bad = ~np.isfinite(central) | (central < 0) | (central > P_MAX)
        if bad.any():
            b = int(np.argwhere(bad)[0][0])
            raise SimulationError(f"seed {self.seeds[b]}: pheromone out of range at t = "
                                  f"{t:g} s (min {np.nanmin(central[b]):g}, max "
                                  f"{np.nanmax(central[b]):g})")

    def run(self, duration_s: float | None = None, progress=None) -> None:
        end = self.scenario.duration_s if duration_s is None else duration_s
        t0 = time.perf_counter()
        last = 0
        while self.t < end - 1e-9:
            self.step()
            if progress is not None and int(self.t) > last:
                progress(int(self.t) - last)
                last = int(self.t)
        self.wall_time_s += time.perf_counter() - t0

    def summary(self, world: int) -> dict:
        """The run figures of one world (wall_time_s: its share of the batch's)."""
        s = self.recorders[world].summary(self.t, self.wall_time_s / self.worlds,
                                          self.scenario, self.seeds[world], self.baseline,
                                          self.resources.names)
        stuck = sum(nav.stuck_time_s for nav in self.drive.navs[world])
        s["stuck_time_s"] = round(stuck, 1)  # robot-seconds in recoveries or without a move
        s["status"] = "ok"
        return s
