"""move_base for one robot: the goal's lifecycle, the global plan, DWA, recoveries.

The thesis's robots reach every goal through ROS move_base (navfn global planner,
DWA local planner, recovery behaviours) and get success or failure back. Here a
`Navigator` does the same per robot, on the robot's own `Costmap` (static map plus
the obstacles its laser sees, inflated as turtlebot3_navigation configures it):

- global plan: a D* Lite search rooted at the goal on navfn's graph
  (taiphero.robot.planner), compiled, its state in the simulation's
  taiphero.robot.planner_pool, repaired
  incrementally with the cells whose cost changed since the last plan. It replans
  when the path ahead runs into an obstacle the laser found, when the robot strays
  from the path, when no arc is valid, and every `planner_period_s` if that is set
  (move_base's planner_frequency; 0 by default, since other robots' passing marks
  would otherwise make every periodic plan a large repair);
- local control (10 Hz, taiphero.robot.dwa): velocity samples in the dynamic window the Burger's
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

import math
from typing import NamedTuple

import numpy as np

from taiphero.robot.costmap import (
    INSCRIBED,
    NO_INFORMATION,
    Costmap,
    cost_of_distance,
    step_cost,
)
from taiphero.robot.dwa import CIRCUMSCRIBED_RADIUS, PATH_AHEAD, ArcQuery, Step
from taiphero.robot.nav_params import NavParams
from taiphero.robot.nav_state import NavRow, NavState, Status
from taiphero.robot.path_smoothing import smooth_cells
from taiphero.robot.path_tracking import PathTracks, Tracked, along_path
from taiphero.robot.planner_pool import PlannerPool, PlanSearch, PooledDStarLite
from taiphero.robot.recovery import recovery_phases

# due times are sums of control periods: a period's rounding must not skip a step
TIME_EPS = 1e-6



class PlanRequest(NamedTuple):
    """A control step waiting for its global search (None: no search can succeed);
    last: the plan after clearing the costmap, whose failure aborts the goal."""

    step: Step
    search: PlanSearch | None
    last: bool = False


class Navigator(NavRow):
    """One robot's move_base: `set_goal`; then `take_scan` after each scan reached the
    costmap, and each control step `begin_control`, the global searches it may ask for
    (`resume_control`), the arc scoring (`end_control`) and, the first time no arc is
    valid, a fresh plan and a second scoring (`fresh_plan`, `requery`).
    taiphero.robot.control_step runs each of these for all the robots of a simulation
    in one launch, and taiphero.robot.reference.control for a lone navigator.

    planner: (pool, index), the row of a PlannerPool that holds this robot's global
    planner (a simulation shares one pool among all its robots); default a pool of one.
    tracks: (PathTracks, row), where this robot's path is kept for control_step to
    track all robots at once (taiphero.robot.path_tracking); default none: the
    navigator tracks its path itself. state: (NavState, row), where this robot's goal
    lifecycle is kept (taiphero.robot.nav_state); default a NavState of its own.
    """

    def __init__(self, costmap: Costmap, params: NavParams | None = None,
                 planner: tuple[PlannerPool, int] | None = None,
                 tracks: tuple[PathTracks, int] | None = None,
                 state: tuple[NavState, int] | None = None):
        self._st, self._row = state if state is not None else (NavState(1), 0)
        self.costmap = costmap
        self._planner = planner
        self.tracks = tracks
        self._tracked: tuple | None = None  # (path, x, y, Tracked) from control_step
        self.p = params or NavParams()
        self.frame = costmap.frame
        self.reason = ""
        self.dstar: PooledDStarLite | None = None
        self.path: np.ndarray | None = None  # (N, 2) world points
        self._path_cells: np.ndarray | None = None  # their flat cell indices
        self._path_along = None  # (path, each point's distance along it)
        self._nearest_at = None
        self._times = np.linspace(self.p.sim_time_s / self.p.rollout_points, self.p.sim_time_s,
                                  self.p.rollout_points)
        self._planned_version = 0
        # the least centre cost at which a lethal cell can touch the footprint: cells
        # farther than the circumscribed radius plus a cell diagonal from any
        self.footprint_cost = float(cost_of_distance(
            CIRCUMSCRIBED_RADIUS + math.sqrt(2) * self.frame.resolution,
            costmap.inscribed_radius, costmap.inflation_radius, costmap.cost_scaling))
        # the path cells beyond the nearest point checked for obstacles: the next metre
        self.blocked_cells = int(1.0 / self.frame.resolution)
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

    def take_scan(self, front_clearance: float, rear_clearance: float) -> None:
        """A scan's effect on the controller, after the costmap took it: the free
        distance ahead and behind (within 30 deg)."""
        self.front_clearance, self.rear_clearance = front_clearance, rear_clearance

    def _clear_costmap(self) -> None:
        """move_base's clear-costmaps recovery: forget the sensed obstacles."""
        self.costmap.clear_sensed()
        self.costmap.update()

    # --- planning -----------------------------------------------------------------------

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
                self._planner = (PlannerPool(1, cost.shape,
                                             straight=self.p.path_ties == "straight"), 0)
            pool, index = self._planner
            self.dstar = pool.planner_on_costmap(index, cost, goal)
            changed = changed[:0]
        return PlanSearch(self.dstar, start, changed, step_cost(cost.ravel()[changed]), goal)

    def _take_plan(self, search: PlanSearch, cells: np.ndarray | None) -> bool:
        """The search's path as this navigator's (world points); False if there is none."""
        if cells is None:
            self.path = None
            return False
        cells = np.asarray(cells, dtype=np.int64)
        if self.p.path_smoothing == "line_of_sight":
            cells = smooth_cells(cells, self.costmap.cost)  # (iy, ix), not whole any more
        pts = np.stack(self.frame.cell_center(cells[:, 1], cells[:, 0]), axis=1)
        iy, ix = np.rint(cells).astype(np.int64).T
        gx, gy = self.frame.cell_of(*self.goal)
        if (int(gy), int(gx)) == search.goal:
            pts[-1] = self.goal  # end exactly at the goal, not its cell centre
        self.path = pts
        self._path_cells = iy * self.costmap.shape[1] + ix  # the cell of each point
        self._path_along = (pts, along_path(pts))
        self._nearest_at = None
        if self.tracks is not None:
            pool, row = self.tracks
            pool.set(row, pts, self._path_cells, self._path_along[1])
        return True

    def _tracking(self, x: float, y: float) -> Tracked | None:
        """control_step's answers for this path and pose, if it gave them."""
        c = self._tracked
        if c is not None and c[0] is self.path and c[1] == x and c[2] == y:
            return c[3]
        return None

    def _nearest(self, x: float, y: float) -> tuple[int, float]:
        """Index of the path point nearest to (x, y) and its distance; the controller
        asks twice a step (blocked? carrot?) for one position."""
        tracked = self._tracking(x, y)
        if tracked is not None:
            return tracked.index, tracked.distance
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
        tracked = self._tracking(x, y)
        if tracked is not None:
            return tracked.blocked
        i, d = self._nearest(x, y)
        if d > self.p.stray_distance_m:
            return True
        ahead = self._path_cells[i + 1:i + 1 + self.blocked_cells]
        return bool((self.costmap.cost.ravel()[ahead] >= INSCRIBED).any())

    def _carrot(self, x: float, y: float) -> np.ndarray:
        """The path point lookahead_m beyond the one closest to the robot."""
        tracked = self._tracking(x, y)
        if tracked is not None:
            return tracked.carrot
        i, _ = self._nearest(x, y)
        if self._path_along is None or self._path_along[0] is not self.path:
            self._path_along = (self.path, along_path(self.path))
        along = self._path_along[1]
        j = int(along.searchsorted(along[i] + self.p.lookahead_m))
        return self.path[min(j, len(self.path) - 1)]

    # --- control ------------------------------------------------------------------------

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
            return self._recovery_command(t)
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
            return self.plan_step(step)
        self._no_path_since = None
        return self._query(step)

    def plan_step(self, step: Step) -> tuple[float, float] | PlanRequest | ArcQuery:
        """begin_control's end for a robot that needs a global plan: the PlanRequest,
        or what a plan that cannot succeed leads to."""
        search = self._prepare_plan(step.x, step.y, step.t)
        if search is not None:
            return PlanRequest(step, search)
        return self.resume_control(PlanRequest(step, None), None)

    def resume_control(self, request: PlanRequest, cells: np.ndarray | None
                       ) -> tuple[float, float] | PlanRequest | ArcQuery:
        """The control step after the global search: cells is its path, or None. A
        PlanRequest again: the last plan, after clearing the costmap (see _no_path)."""
        step = request.step
        if request.search is None or not self._take_plan(request.search, cells):
            if request.last:
                return self._finish(Status.ABORTED, "no path")
            return self._no_path(step)
        self._no_path_since = None
        return self._query(step)

    def fresh_plan(self, query: ArcQuery, cmd: tuple[float, float] | None
                   ) -> PlanRequest | None:
        """The first time no arc is valid, move_base plans afresh before it waits: the
        search for that plan; None when cmd is valid, the robot waits already, or no
        search can succeed."""
        if cmd is not None or self._invalid_since is not None:
            return None
        step = query.step
        search = self._prepare_plan(step.x, step.y, step.t)
        return None if search is None else PlanRequest(step, search)

    def requery(self, request: PlanRequest, cells: np.ndarray | None) -> ArcQuery | None:
        """The arc query on fresh_plan's new path; None when the search found none."""
        return self._query(request.step) if self._take_plan(request.search, cells) else None

    def end_control(self, query: ArcQuery, cmd: tuple[float, float] | None
                    ) -> tuple[float, float]:
        """The control step after the scoring (and the fresh plan's, where one ran):
        cmd is the best valid arc's (v, w), or None when no arc is valid."""
        step = query.step
        if cmd is None:
            self.stuck_time_s += self.p.dt
            self._invalid_since = step.t if self._invalid_since is None else self._invalid_since
            if step.t - self._invalid_since >= self.p.patience_s:
                return self._start_recovery(step.t, "no valid trajectory")
            return 0.0, 0.0
        self._invalid_since = None
        return cmd

    def _no_path(self, step: Step) -> tuple[float, float] | PlanRequest:
        """move_base after a failed plan: stand and retry at the planner frequency for
        planner_patience_s (other robots in the way often move on), then clear the
        sensed obstacles (they may be stale) and plan once more (the PlanRequest
        marked last); abort if that fails too. A goal that the map itself blocks
        aborts at once: nothing can free it."""
        x, y, t = step.x, step.y, step.t
        if self._no_path_since is None:
            self._no_path_since = t
            if self.costmap.static_blocked[self._free_goal()]:
                return self._finish(Status.ABORTED, "no path")
        if t - self._no_path_since >= self.p.planner_patience_s:
            self._clear_costmap()
            search = self._prepare_plan(x, y, t)
            if search is None:
                return self._finish(Status.ABORTED, "no path")
            return PlanRequest(step, search, last=True)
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
        # arrive, don't overshoot; no slower than DWA's least speed, or no arc is left
        v_top = min(v_top, max(0.6 * dist_goal, 0.03, p.min_vel_trans))
        v_lo = max(p.min_v, v0 - p.acc_v * p.dt)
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
        tracked = self._tracking(x, y)
        if tracked is not None:
            ahead = tracked.ahead
        else:
            i, _ = self._nearest(x, y)
            ahead = self.path[np.minimum(np.arange(i, i + PATH_AHEAD), len(self.path) - 1)]
        # DWAPlanner stops scoring the nose's alignment within forward_point_distance of
        # the goal ("trying to keep the nose close to anything destabilizes behavior")
        align = 0.0 if p.align_off_near_goal and dist_goal <= p.lookahead_m else 1.0
        return ArcQuery(step, (x, y, step.th, v_lo, v_hi, w_lo, w_hi, float(cx), float(cy),
                               float(limit), align), ahead)

    # --- recoveries ---------------------------------------------------------------------

    def _start_recovery(self, t: float, why: str) -> tuple[float, float]:
        self._recoveries += 1
        if self._recoveries > self.p.max_recoveries:
            return self._finish(Status.ABORTED, f"stuck ({why})")
        self._clear_costmap()
        self._next_plan = t  # replan on the cleared costmap
        self._recovery = recovery_phases(self.p, t, self.rear_clearance)
        self._anchor = None
        self._invalid_since = None
        return self._recovery_command(t)
