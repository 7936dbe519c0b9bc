"""move_base for one robot: global D* Lite plan, a DWA-style local controller, recoveries.

The thesis's robots reach every goal through ROS move_base (navfn global planner,
DWA local planner, recovery behaviours) and get success or failure back. Here a
`Navigator` does the same per robot, on the robot's own `Costmap` (static map plus
the obstacles its laser sees, inflated as turtlebot3_navigation configures it):

- global plan: a D* Lite search rooted at the goal (taiphero.robot.planner; compiled, its
  state in the simulation's taiphero.robot.planner_pool), repaired
  incrementally with the cells whose cost changed since the last plan. It replans
  when the path ahead runs into an obstacle the laser found, when the robot strays
  from the path, when no arc is valid, and every `planner_period_s` if that is set
  (move_base's planner_frequency; 0 by default, since other robots' passing marks
  would otherwise make every periodic plan a large repair);
- local control (10 Hz): velocity samples in the dynamic window the Burger's
  acceleration allows, each rolled out for `sim_time_s` as a constant-velocity arc
  and scored as DWA scores them (distance from the path ahead and to a carrot on it,
  the highest cost) plus heading and speed; arcs through lethal or inscribed cells,
  or whose footprint outline touches a lethal cell (DWA's footprint check), are
  refused;
- outcome: SUCCEEDED within `xy_goal_tolerance`, ABORTED after `timeout_s`, when
  no path is found for `planner_patience_s` (the robot stands and retries at 5 Hz,
  as move_base does; other robots blocking the way often move on), or when
  recoveries do not help;
- recoveries when stuck (no valid arc, or less than `oscillation_distance_m`
  progress in `oscillation_timeout_s`): clear the sensed obstacles and replan,
  rotate in place, back off; after `max_recoveries` without progress, abort.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from taiphero.core import backend, robot
from taiphero.core.geometry import wrap_angle
from taiphero.kernels import arcs as arc_kernel
from taiphero.robot.costmap import (
    COST_SCALING_FACTOR,
    INFLATION_RADIUS,
    INSCRIBED,
    INSCRIBED_RADIUS,
    LETHAL,
    NO_INFORMATION,
    Costmap,
    cost_of_distance,
    costmap_stack,
    step_cost,
)
from taiphero.robot.planner_pool import PlannerPool, PooledDStarLite


class Status(enum.Enum):
    IDLE = "idle"
    ACTIVE = "active"
    SUCCEEDED = "succeeded"
    ABORTED = "aborted"


@dataclass(frozen=True)
class NavParams:
    """move_base / DWA settings (turtlebot3_navigation values where it has them)."""

    xy_goal_tolerance: float = 0.05  # m (dwa_local_planner_params_burger)
    timeout_s: float = 120.0  # default goal timeout; callers usually set their own
    dt: float = 0.1  # controller period, s (controller_frequency 10 Hz)
    planner_period_s: float = 0.0  # periodic global replanning, s (0: only when needed)
    planner_patience_s: float = 5.0  # move_base planner_patience: retry a failed plan this long
    retry_period_s: float = 0.2  # ... at move_base's planner_frequency (5 Hz, turtlebot3)
    stray_distance_m: float = 0.5  # replan at once when this far from the path
    lookahead_m: float = 0.325  # carrot distance along the path (DWA forward_point_distance)
    sim_time_s: float = 1.5  # DWA sim_time
    rollout_points: int = 10
    obstacle_range_m: float = 3.0  # costmap_common_params_burger obstacle_range
    raytrace_range_m: float = 3.5  # ... raytrace_range
    v_samples: int = 8
    w_samples: int = 15
    max_v: float = robot.MAX_V
    max_w: float = 2.75  # DWA max_vel_theta
    acc_v: float = robot.ACC_V
    acc_w: float = robot.ACC_W
    slow_distance_m: float = 0.0  # free distance ahead below which the top speed shrinks
    stop_distance_m: float = 0.0  # ... and reaches its minimum (0, 0: no cap)
    oscillation_timeout_s: float = 10.0  # move_base oscillation_timeout
    oscillation_distance_m: float = 0.2  # move_base oscillation_distance
    patience_s: float = 3.0  # no valid arc for this long counts as stuck
    max_recoveries: int = 3
    rotate_speed: float = 1.0  # rad/s, in-place rotation recovery
    backoff_speed: float = 0.1  # m/s
    backoff_s: float = 1.5
    # score weights of a rolled-out arc: distance from the path ahead (per m), distance
    # to the carrot (per m), heading error (per rad), the arc's highest cost (per 252,
    # the inscribed cost less one) and the speed deficit (per max_v); see from_config
    w_path: float = 1.6
    w_dist: float = 1.0
    w_heading: float = 0.25
    w_cost: float = 0.0126
    w_speed: float = 0.15
    # the costmap's inflation (costmap_common_params_burger; inscribed from the footprint)
    inscribed_radius: float = INSCRIBED_RADIUS
    inflation_radius: float = INFLATION_RADIUS
    cost_scaling: float = COST_SCALING_FACTOR

    @property
    def weights(self) -> np.ndarray:
        return np.array([self.w_dist, self.w_heading, self.w_cost, self.w_speed, self.w_path])

    @classmethod
    def from_config(cls, c, dt: float = 0.1) -> NavParams:
        """move_base's settings from a scenario's [navigation] section
        (taiphero.core.config.NavigationConfig). DWA scores distances in cells (0.05 m) and
        the cost in 0..252: its path_distance_bias x cells + goal_distance_bias x cells
        + occdist_scale x cost, divided by the Burger's goal_distance_bias (20) / 0.05,
        gives this controller's score in metres: w_path = 32 / 20 = 1.6 and w_dist = 1
        for the Burger's biases, w_cost = occdist_scale x 252 x 0.05 / 20 (0.0126 for its
        0.02)."""
        scale = DWA_CELL_M / BURGER_GOAL_DISTANCE_BIAS  # score units per DWA unit
        return cls(
            xy_goal_tolerance=c.xy_goal_tolerance, dt=dt,
            planner_patience_s=c.planner_patience_s, lookahead_m=c.forward_point_distance,
            sim_time_s=c.sim_time_s, obstacle_range_m=c.obstacle_range,
            raytrace_range_m=c.raytrace_range, v_samples=c.vx_samples,
            w_samples=c.vth_samples, max_v=c.max_vel_x, max_w=c.max_vel_theta,
            acc_v=c.acc_lim_x, acc_w=c.acc_lim_theta, slow_distance_m=c.slow_distance_m,
            stop_distance_m=c.stop_distance_m, oscillation_timeout_s=c.oscillation_timeout_s,
            oscillation_distance_m=c.oscillation_distance_m, patience_s=c.no_arc_patience_s,
            max_recoveries=c.max_recoveries,
            w_path=c.path_distance_bias / DWA_CELL_M * scale,
            w_dist=c.goal_distance_bias / DWA_CELL_M * scale,
            w_heading=c.heading_bias, w_cost=c.occdist_scale * 252.0 * scale,
            w_speed=c.speed_bias, inscribed_radius=c.inscribed_radius,
            inflation_radius=c.inflation_radius, cost_scaling=c.cost_scaling_factor)


# DWA's distances are in cells of the Burger's 0.05 m costmaps
DWA_CELL_M = 0.05
BURGER_GOAL_DISTANCE_BIAS = 20.0  # dwa_local_planner_params_burger: the score's unit
# path points an arc's end is held to (DWA's path distance): about 1 m ahead
PATH_AHEAD = 20
# due times are sums of control periods: a period's rounding must not skip a step
TIME_EPS = 1e-6


def arcs(v: np.ndarray, w: np.ndarray, times: np.ndarray):
    """Robot-frame (x, y, theta) after each time of constant-velocity arcs; (S, T) each."""
    v, w, t = v[:, None], w[:, None], times[None, :]
    th = w * t
    small = np.abs(w) < 1e-6
    safe_w = np.where(small, 1.0, w)
    x = np.where(small, v * t, v / safe_w * np.sin(th))
    y = np.where(small, 0.0, v / safe_w * (1.0 - np.cos(th)))
    return x, y, th


class PlanSearch(NamedTuple):
    """A global search to run: the planner, the start cell, the flat cells whose cost
    changed since its last search and their new costs, the goal cell."""

    planner: PooledDStarLite
    start: tuple[int, int]
    cells: np.ndarray
    values: np.ndarray
    goal: tuple[int, int]


class Step(NamedTuple):
    """Where a control step began: the (estimated) pose, the velocity, the time."""

    x: float
    y: float
    th: float
    v0: float
    w0: float
    t: float


class PlanRequest(NamedTuple):
    """A control step waiting for its global search (None: no search can succeed)."""

    step: Step
    search: PlanSearch | None


def plan_searches(searches: list[PlanSearch]) -> list[np.ndarray | None]:
    """Every search's path (or None), one launch per planner pool."""
    by_pool: dict[int, list[int]] = {}
    for k, s in enumerate(searches):
        by_pool.setdefault(id(s.planner.pool), []).append(k)
    out: list[np.ndarray | None] = [None] * len(searches)
    for ks in by_pool.values():
        pool = searches[ks[0]].planner.pool
        paths = pool.plan_many([(s.planner, s.start, s.cells, s.values)
                                for s in (searches[k] for k in ks)])
        for k, path in zip(ks, paths, strict=True):
            out[k] = path
    return out


class ArcQuery(NamedTuple):
    """A control step waiting for its arc scoring: the kernel's row (x, y, theta, v_lo,
    v_hi, w_lo, w_hi, carrot x, carrot y, limit) and the path ahead ((PATH_AHEAD, 2)
    world points from the one nearest to the robot, the last repeated at the end)."""

    step: Step
    row: tuple
    ahead: np.ndarray


def best_arcs(navs: list[Navigator], queries: list[ArcQuery]
              ) -> list[tuple[float, float] | None]:
    """Each query's best valid arc (v, w), or None, on its navigator's costmap: one
    kernel launch for all (taiphero.kernels.arcs). Costs are read in place where the
    costmaps are views of one stacked array, as a simulation's are (see costmap_stack)."""
    if not queries:
        return []
    backend.init()
    nav = navs[0]
    stack, which = costmap_stack([n.costmap for n in navs])
    f = nav.frame
    ox, oy, yaw = f.origin
    frame = np.array([ox, oy, math.cos(yaw), math.sin(yaw), f.resolution, nav.p.max_v,
                      nav.footprint_cost])
    out = np.empty((len(queries), 3))
    trig = np.empty((len(queries), nav.p.w_samples, nav._times.size, 2))
    ahead = np.ascontiguousarray(np.stack([q.ahead for q in queries]), np.float64)
    arc_kernel.best_arcs(stack, which, np.array([q.row for q in queries], np.float64),
                         ahead, nav._vfrac, nav._wfrac, nav._times, frame, nav.p.weights,
                         FOOTPRINT_POINTS, out, trig)
    return [(float(v), float(w)) if ok else None for v, w, ok in out.tolist()]


def _outline(polygon: np.ndarray, spacing: float) -> np.ndarray:
    """Points along the polygon's edges at most `spacing` apart, corners included
    (robot frame)."""
    pts = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        k = max(1, int(math.ceil(np.hypot(*(b - a)) / spacing)))
        pts.extend(a + (b - a) * t for t in np.arange(k) / k)
    return np.ascontiguousarray(pts, np.float64)


# where DWA's footprint check looks: the Burger's outline every half cell or closer,
# so that a wall's corner cannot poke between two points unseen
FOOTPRINT_POINTS = _outline(robot.FOOTPRINT, 0.025)
CIRCUMSCRIBED_RADIUS = robot.CIRCUMSCRIBED_RADIUS


def beam_sectors(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the beams within 30 deg of straight ahead and straight behind."""
    return (np.abs(wrap_angle(angles)) < math.radians(30),
            np.abs(wrap_angle(angles - math.pi)) < math.radians(30))


class Navigator:
    """One robot's move_base: `set_goal`, then `observe` each scan and `control` each step.

    planner: (pool, index), the row of a PlannerPool that holds this robot's global
    planner (a simulation shares one pool among all its robots); default a pool of one.
    """

    def __init__(self, costmap: Costmap, params: NavParams | None = None,
                 planner: tuple[PlannerPool, int] | None = None):
        self.costmap = costmap
        self._planner = planner
        self.p = params or NavParams()
        self.frame = costmap.frame
        self.status = Status.IDLE
        self.reason = ""
        self.goal: tuple[float, float] | None = None
        self.dstar: PooledDStarLite | None = None
        self.path: np.ndarray | None = None  # (N, 2) world points
        self._path_cells: np.ndarray | None = None  # their flat cell indices
        self._path_along = None  # (path, each point's distance along it)
        self._nearest_at = None
        self._times = np.linspace(self.p.sim_time_s / self.p.rollout_points, self.p.sim_time_s,
                                  self.p.rollout_points)
        self.front_clearance = math.inf
        self.rear_clearance = math.inf
        self._planned_version = 0
        # control time spent in recoveries, with no valid arc, or in a window without
        # progress that ended in a recovery
        self.stuck_time_s = 0.0
        self._stuck_at_anchor = 0.0
        self._sectors = None  # (angles, front mask, rear mask) of the last scan's beams
        # the least centre cost at which a lethal cell can touch the footprint: cells
        # farther than the circumscribed radius plus a cell diagonal from any
        self.footprint_cost = float(cost_of_distance(
            CIRCUMSCRIBED_RADIUS + math.sqrt(2) * self.frame.resolution,
            costmap.inscribed_radius, costmap.inflation_radius, costmap.cost_scaling))
        self._vfrac = np.repeat(np.linspace(0.0, 1.0, self.p.v_samples), self.p.w_samples)
        self._wfrac = np.tile(np.linspace(0.0, 1.0, self.p.w_samples), self.p.v_samples)

    # --- the action interface --------------------------------------------------------

    def set_goal(self, x: float, y: float, t: float, timeout_s: float | None = None,
                 tolerance: float | None = None) -> None:
        self.goal = (float(x), float(y))
        self.tolerance = self.p.xy_goal_tolerance if tolerance is None else float(tolerance)
        self.deadline = t + (self.p.timeout_s if timeout_s is None else float(timeout_s))
        self.status, self.reason = Status.ACTIVE, ""
        self.dstar = None
        self.path = None
        self._next_plan = t
        self._recovery: list[tuple[float, float, float]] = []  # (until, v, w)
        self._recoveries = 0
        self._invalid_since: float | None = None
        self._anchor = None  # (t, x, y) of the oscillation check
        self._no_path_since: float | None = None  # when the current run of failed plans began

    def cancel(self) -> None:
        self.status, self.reason = Status.IDLE, "cancelled"
        self.goal = None

    def _finish(self, status: Status, reason: str) -> tuple[float, float]:
        self.status, self.reason = status, reason
        self._recovery = []
        return 0.0, 0.0

    # --- sensing ------------------------------------------------------------------------

    def observe(self, pose, ranges: np.ndarray, angles: np.ndarray, range_max: float) -> None:
        """One laser scan from the (estimated) pose: marks and clears the sensed layer.

        (taiphero.engine.drive marks, clears and inflates all robots' costmaps in one kernel
        launch each and calls take_scan; this is the same for a lone navigator.)"""
        x, y, th = (float(v) for v in pose)
        self.costmap.mark_and_clear(x, y, th, ranges, angles, range_max,
                                    self.p.obstacle_range_m, self.p.raytrace_range_m)
        r = np.where(np.isneginf(ranges), 0.0, ranges)
        if self._sectors is None or self._sectors[0] is not angles:
            self._sectors = (angles, *beam_sectors(angles))
        _, front, rear = self._sectors
        self.costmap.update()
        self.take_scan(float(r[front].min()) if front.any() else math.inf,
                       float(r[rear].min()) if rear.any() else math.inf)

    def take_scan(self, front_clearance: float, rear_clearance: float) -> None:
        """A scan's effect on the controller, after the costmap took it: the free
        distance ahead and behind (within 30 deg)."""
        self.front_clearance, self.rear_clearance = front_clearance, rear_clearance

    def _clear_costmap(self) -> None:
        """move_base's clear-costmaps recovery: forget the sensed obstacles."""
        self.costmap.clear_sensed()
        self.costmap.update()

    # --- planning -----------------------------------------------------------------------

    def _plan(self, x: float, y: float, t: float) -> bool:
        """Plan now (a simulation batches the searches of begin_control instead)."""
        search = self._prepare_plan(x, y, t)
        return search is not None and self._take_plan(search, plan_searches([search])[0])

    def _prepare_plan(self, x: float, y: float, t: float) -> PlanSearch | None:
        """The search a plan needs (planner, start, changed cells and their costs), or
        None when none can succeed (the goal is blocked: no path)."""
        changed = self.costmap.changed_since(self._planned_version)
        self._planned_version = self.costmap.version
        cost = self.costmap.cost
        start = self._free_start(x, y)
        goal = self._free_goal()
        self._next_plan = t + self.p.planner_period_s if self.p.planner_period_s > 0 else math.inf
        if cost[goal] >= INSCRIBED:  # no path can end there: skip the search
            self.path = None
            return None
        if self.dstar is None or self.dstar.s_goal != self.dstar._index(goal):
            if self._planner is None:
                self._planner = (PlannerPool(1, cost.shape), 0)
            pool, index = self._planner
            self.dstar = pool.planner_on_costmap(index, cost, goal)
            changed = changed[:0]
        return PlanSearch(self.dstar, start, changed, step_cost(cost.ravel()[changed]), goal)

    def _take_plan(self, search: PlanSearch, cells: np.ndarray | None) -> bool:
        """The search's path as this navigator's (world points); False if there is none."""
        if cells is None:
            self.path = None
            return False
        iy, ix = np.asarray(cells, dtype=np.int64).T
        pts = np.stack(self.frame.cell_center(ix, iy), axis=1)
        gx, gy = self.frame.cell_of(*self.goal)
        if (int(gy), int(gx)) == search.goal:
            pts[-1] = self.goal  # end exactly at the goal, not its cell centre
        self.path = pts
        self._path_cells = iy * self.costmap.shape[1] + ix  # the cell of each point
        self._nearest_at = None
        return True

    def _nearest(self, x: float, y: float) -> tuple[int, float]:
        """Index of the path point nearest to (x, y) and its distance; the controller
        asks twice a step (blocked? carrot?) for one position."""
        c = self._nearest_at
        if c is None or c[0] is not self.path or c[1] != x or c[2] != y:
            d = np.hypot(self.path[:, 0] - x, self.path[:, 1] - y)
            i = int(np.argmin(d))
            self._nearest_at = (self.path, x, y, i, float(d[i]))
        return self._nearest_at[3], self._nearest_at[4]

    def _free_start(self, x: float, y: float) -> tuple[int, int]:
        """The robot's cell, or where it stands in an inflated zone (pushed against a
        wall, or believing so) the nearest passable cell within 0.3 m: a plan from a
        blocked cell would fail, while the controller can still drive out of it."""
        ix, iy = (int(v) for v in self.frame.cell_of(x, y))
        h, w = self.costmap.shape
        near = self._nearest_passable(x, y, 0.3)
        return near if near is not None else (min(max(iy, 0), h - 1), min(max(ix, 0), w - 1))

    def _free_goal(self) -> tuple[int, int]:
        """The goal's cell, or, where it lies in an inflated zone (another robot waiting
        at home, a wall), the nearest passable cell whose centre is within the goal
        tolerance, as navfn's default_tolerance: a robot there has arrived."""
        gx, gy = self.goal
        near = self._nearest_passable(gx, gy, self.tolerance)
        if near is not None:
            return near
        ix, iy = (int(v) for v in self.frame.cell_of(gx, gy))
        h, w = self.costmap.shape
        return min(max(iy, 0), h - 1), min(max(ix, 0), w - 1)

    def _nearest_passable(self, x: float, y: float,
                          radius_m: float) -> tuple[int, int] | None:
        """(iy, ix) of the point's own cell if passable, else of the passable cell whose
        centre is nearest to it within radius_m; None if there is none."""
        ix, iy = (int(v) for v in self.frame.cell_of(x, y))
        cost = self.costmap.cost
        h, w = cost.shape
        if 0 <= iy < h and 0 <= ix < w and cost[iy, ix] < INSCRIBED:
            return iy, ix
        r = int(math.ceil(radius_m / self.frame.resolution)) + 1
        y0, x0 = max(iy - r, 0), max(ix - r, 0)
        window = cost[y0:max(iy + r + 1, 0), x0:max(ix + r + 1, 0)]
        wy, wx = np.nonzero(window < INSCRIBED)  # passable: a finite step cost
        if wy.size == 0:
            return None
        cx, cy = self.frame.cell_center(wx + x0, wy + y0)
        d2 = (cx - x) ** 2 + (cy - y) ** 2
        k = int(np.argmin(d2))
        if d2[k] > radius_m ** 2:
            return None
        return int(wy[k] + y0), int(wx[k] + x0)

    def _path_blocked(self, x: float, y: float) -> bool:
        """Strayed from the path, or an obstacle on it within the next metre."""
        i, d = self._nearest(x, y)
        if d > self.p.stray_distance_m:
            return True
        ahead = self._path_cells[i + 1:i + 1 + int(1.0 / self.frame.resolution)]
        return bool((self.costmap.cost.ravel()[ahead] >= INSCRIBED).any())

    def _carrot(self, x: float, y: float) -> np.ndarray:
        """The path point lookahead_m beyond the one closest to the robot."""
        i, _ = self._nearest(x, y)
        if self._path_along is None or self._path_along[0] is not self.path:
            seg = np.hypot(*np.diff(self.path, axis=0).T)
            self._path_along = (self.path, np.concatenate([[0.0], np.cumsum(seg)]))
        along = self._path_along[1]
        j = int(along.searchsorted(along[i] + self.p.lookahead_m))
        return self.path[min(j, len(self.path) - 1)]

    # --- control ------------------------------------------------------------------------

    def control(self, pose, velocity, t: float) -> tuple[float, float]:
        """(v, w) for this control step from the (estimated) pose and current velocity."""
        step = self.begin_control(pose, velocity, t)
        if isinstance(step, PlanRequest):
            step = self.resume_control(step, plan_searches([step.search])[0])
        if isinstance(step, ArcQuery):
            return self.end_control(step, self._best_arc(step))
        return step

    def begin_control(self, pose, velocity, t: float
                      ) -> tuple[float, float] | PlanRequest | ArcQuery:
        """The control step up to the global plan and the arc scoring: a command, a
        PlanRequest to search and pass to resume_control, or the ArcQuery to score and
        pass to end_control. A simulation runs all its robots' searches in one launch,
        then all their arc scorings in another."""
        if self.status is not Status.ACTIVE:
            return 0.0, 0.0
        x, y, th = (float(v) for v in pose)
        gx, gy = self.goal
        if math.hypot(gx - x, gy - y) <= self.tolerance:
            return self._finish(Status.SUCCEEDED, "goal reached")
        if t >= self.deadline:
            return self._finish(Status.ABORTED, "timeout")
        if self._recovery:
            self.stuck_time_s += self.p.dt
            return self._recover(t)
        if self._anchor is None:
            self._anchor, self._stuck_at_anchor = (t, x, y), self.stuck_time_s
        elif math.hypot(x - self._anchor[1], y - self._anchor[2]) >= self.p.oscillation_distance_m:
            self._anchor, self._stuck_at_anchor = (t, x, y), self.stuck_time_s
            self._recoveries = 0
        elif t - self._anchor[0] >= self.p.oscillation_timeout_s:
            # the whole window without progress was stuck time, not only its invalid steps
            self.stuck_time_s = self._stuck_at_anchor + (t - self._anchor[0])
            return self._start_recovery(t, "no progress")

        if self._no_path_since is not None:  # waiting to retry a failed plan
            need = t >= self._next_plan - TIME_EPS
            if not need:
                self.stuck_time_s += self.p.dt
                return 0.0, 0.0
        else:
            need = (self.path is None or t >= self._next_plan - TIME_EPS
                    or self._path_blocked(x, y))
        step = Step(x, y, th, float(velocity[0]), float(velocity[1]), t)
        if need:
            search = self._prepare_plan(x, y, t)
            if search is not None:
                return PlanRequest(step, search)
            return self.resume_control(PlanRequest(step, None), None)
        self._no_path_since = None
        return self._query(step)

    def resume_control(self, request: PlanRequest, cells: np.ndarray | None
                       ) -> tuple[float, float] | ArcQuery:
        """The control step after the global search: cells is its path, or None."""
        step = request.step
        if request.search is None or not self._take_plan(request.search, cells):
            wait = self._no_path(step.x, step.y, step.t)
            if wait is not None:
                return wait
        self._no_path_since = None
        return self._query(step)

    def end_control(self, query: ArcQuery, cmd: tuple[float, float] | None
                    ) -> tuple[float, float]:
        """The control step after the scoring: cmd is the best valid arc's (v, w), or
        None when no arc is valid."""
        step = query.step
        if cmd is None and self._invalid_since is None and self._plan(step.x, step.y, step.t):
            # the first time no arc is valid, try a fresh plan before waiting
            cmd = self._best_arc(self._query(step))
        if cmd is None:
            self.stuck_time_s += self.p.dt
            self._invalid_since = step.t if self._invalid_since is None else self._invalid_since
            if step.t - self._invalid_since >= self.p.patience_s:
                return self._start_recovery(step.t, "no valid trajectory")
            return 0.0, 0.0
        self._invalid_since = None
        return cmd

    def _no_path(self, x: float, y: float, t: float) -> tuple[float, float] | None:
        """move_base after a failed plan: stand and retry at the planner frequency for
        planner_patience_s (other robots in the way often move on), then clear the
        sensed obstacles (they may be stale) and plan once more; abort if that fails
        too. None: that last plan worked, drive on. A goal that the map itself blocks
        aborts at once: nothing can free it."""
        if self._no_path_since is None:
            self._no_path_since = t
            if self.costmap.static_blocked[self._free_goal()]:
                return self._finish(Status.ABORTED, "no path")
        if t - self._no_path_since >= self.p.planner_patience_s:
            self._clear_costmap()
            if self._plan(x, y, t):
                return None
            return self._finish(Status.ABORTED, "no path")
        self._next_plan = t + self.p.retry_period_s
        self.stuck_time_s += self.p.dt
        return 0.0, 0.0

    def _query(self, step: Step) -> ArcQuery:
        """The dynamic window at the step's velocity, its top speed capped by the free
        distance ahead and the distance to the goal, and the carrot to steer to."""
        x, y, _, v0, w0, _ = step
        p = self.p
        v_top = p.max_v
        if p.slow_distance_m > 0:  # off by default: DWA's footprint check is the guard
            room = (self.front_clearance - p.stop_distance_m) / (
                p.slow_distance_m - p.stop_distance_m)
            v_top *= min(max(room, 0.1), 1.0)
        dist_goal = math.hypot(self.goal[0] - x, self.goal[1] - y)
        v_top = min(v_top, max(0.6 * dist_goal, 0.03))  # arrive, don't overshoot
        v_lo = max(0.0, v0 - p.acc_v * p.dt)
        v_hi = max(min(v_top, v0 + p.acc_v * p.dt), v_lo)
        w_lo = max(-p.max_w, w0 - p.acc_w * p.dt)
        w_hi = min(p.max_w, w0 + p.acc_w * p.dt)
        here = self.costmap.cost_at_point(x, y)
        # an arc may not enter lethal, unknown or inscribed cells, except to escape:
        # from an inscribed cell it may cross inscribed ones; a robot that believes it
        # stands in an obstacle (its estimate off, in a crowd that hides the walls from
        # amcl) may drive anywhere: physics stops it where there is a wall, and amcl
        # can find it again
        limit = INSCRIBED if here < INSCRIBED else (
            INSCRIBED + 1 if here == INSCRIBED else NO_INFORMATION + 1)
        cx, cy = self._carrot(x, y)
        i, _ = self._nearest(x, y)
        ahead = self.path[np.minimum(np.arange(i, i + PATH_AHEAD), len(self.path) - 1)]
        return ArcQuery(step, (x, y, step.th, v_lo, v_hi, w_lo, w_hi, float(cx), float(cy),
                               float(limit)), ahead)

    def _best_arc(self, query: ArcQuery) -> tuple[float, float] | None:
        """The best valid arc's (v, w), by the arc kernel on this robot alone."""
        return best_arcs([self], [query])[0]

    def _best_arc_numpy(self, query: ArcQuery) -> tuple[float, float] | None:
        """The same scoring in numpy: the kernel's reference (tests)."""
        p = self.p
        x, y, th, v_lo, v_hi, w_lo, w_hi, cx, cy, limit = query.row
        # the (v, w) grid, v-major: linspace(v_lo, v_hi) x linspace(w_lo, w_hi)
        V = v_lo + (v_hi - v_lo) * self._vfrac
        Wm = w_lo + (w_hi - w_lo) * self._wfrac
        ax, ay, ath = arcs(V, Wm, self._times)
        c, s = math.cos(th), math.sin(th)
        wx, wy = x + c * ax - s * ay, y + s * ax + c * ay
        cost = self.costmap.cost_at(wx, wy)
        ok = (cost < limit).all(axis=1)
        # DWA's footprint check where the centre is near enough to a lethal cell
        near = (cost >= self.footprint_cost) & (cost < limit)
        px, py = FOOTPRINT_POINTS[:, 0], FOOTPRINT_POINTS[:, 1]
        if (self.costmap.cost_at(x + c * px - s * py, y + s * px + c * py) >= LETHAL).any():
            near[...] = False  # touching a lethal cell already: escape, as the centre may
        if near.any():
            a = (th + ath)[near]
            ca, sa = np.cos(a)[:, None], np.sin(a)[:, None]
            fx = wx[near][:, None] + ca * px - sa * py
            fy = wy[near][:, None] + sa * px + ca * py
            hit = (self.costmap.cost_at(fx, fy) >= LETHAL).any(axis=1)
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
        score = (p.w_path * off_path + p.w_dist * dist + p.w_heading * heading
                 + p.w_cost * np.minimum(cost, 252).max(axis=1) / 252.0
                 + p.w_speed * (p.max_v - V) / p.max_v)
        score[~ok] = np.inf
        k = int(np.argmin(score))
        return float(V[k]), float(Wm[k])

    # --- recoveries ---------------------------------------------------------------------

    def _start_recovery(self, t: float, why: str) -> tuple[float, float]:
        self._recoveries += 1
        if self._recoveries > self.p.max_recoveries:
            return self._finish(Status.ABORTED, f"stuck ({why})")
        self._clear_costmap()
        self._next_plan = t  # replan on the cleared costmap
        p = self.p
        steps = [(2 * math.pi / p.rotate_speed, 0.0, p.rotate_speed)]
        if self.rear_clearance > 0.3:
            steps.append((p.backoff_s, -p.backoff_speed, 0.0))
        self._recovery, until = [], t
        for duration, v, w in steps:
            until += duration
            self._recovery.append((until, v, w))
        self._anchor = None
        self._invalid_since = None
        return self._recover(t)

    def _recover(self, t: float) -> tuple[float, float]:
        while self._recovery and t >= self._recovery[0][0]:
            self._recovery.pop(0)
        if not self._recovery:
            return 0.0, 0.0
        _, v, w = self._recovery[0]
        return v, w
