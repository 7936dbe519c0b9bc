"""One control step of many move_base navigators at once.

A simulation steps all its robots' navigators together: `control_all` tracks every
path at once (taiphero.robot.path_tracking), runs each navigator's begin_control,
then `control_batch` runs each round of global searches in one launch, every arc
scoring in one, and the fresh plans and scorings of the robots left without a valid
arc in one each. No per-robot search or scoring remains. Each robot's results are
those it gets alone (taiphero.robot.reference.control steps a lone navigator the
same way): its planner row, costmap and state are its own.
"""

from __future__ import annotations

import math

import numpy as np

from taiphero.robot.costmap import INSCRIBED, NO_INFORMATION, costmap_stack
from taiphero.robot.dwa import PATH_AHEAD, ArcQuery, Step, best_arcs, score_rows
from taiphero.robot.move_base import TIME_EPS, Navigator, PlanRequest, Status
from taiphero.robot.nav_state import ACTIVE
from taiphero.robot.path_tracking import PathTracks, track, track_arrays
from taiphero.robot.planner_pool import plan_searches


def control_batch(navs: list[Navigator], steps: list) -> list[tuple[float, float]]:
    """Each navigator's (v, w), from what its begin_control returned (a command, a
    PlanRequest or an ArcQuery), for all of them at once: each round of global
    searches in one launch (a failed plan may ask for its last one), every arc scoring
    in one, then the fresh plans and scorings of the robots left without a valid arc
    in one each. Each robot's results are those it would get alone: its planner row,
    costmap and state are its own."""
    cmds: list = [None] * len(navs)
    queries = _plan_rounds(navs, steps, cmds)
    best = dict(zip((k for k, _ in queries),
                    best_arcs([navs[k] for k, _ in queries], [q for _, q in queries]),
                    strict=True))
    _fresh_plans(navs, queries, best, cmds)
    return cmds


def _plan_rounds(navs: list[Navigator], steps: dict | list, cmds) -> list[tuple[int, ArcQuery]]:
    """Resolve steps (k -> what navs[k].begin_control returned): commands into cmds[k],
    each round of global searches in one launch; returns the arc queries left."""
    queries: list[tuple[int, ArcQuery]] = []
    waiting: list[tuple[int, PlanRequest]] = []

    def take(k: int, step) -> None:
        if isinstance(step, PlanRequest):
            waiting.append((k, step))
        elif isinstance(step, ArcQuery):
            queries.append((k, step))
        else:
            cmds[k] = step

    for k, step in (steps.items() if isinstance(steps, dict) else enumerate(steps)):
        take(k, step)
    while waiting:
        rounds, waiting = waiting, []
        paths = plan_searches([request.search for _, request in rounds])
        for (k, request), path in zip(rounds, paths, strict=True):
            take(k, navs[k].resume_control(request, path))
    return queries


def _fresh_plans(navs: list[Navigator], queries: list[tuple[int, ArcQuery]], best: dict,
                 cmds) -> None:
    """The fresh plans and second scorings of the queries left without a valid arc for
    the first time (one launch each), then every query's end_control into cmds."""
    fresh = [(k, r) for k, q in queries if (r := navs[k].fresh_plan(q, best[k])) is not None]
    if fresh:
        paths = plan_searches([request.search for _, request in fresh])
        again = [(k, q) for (k, request), path in zip(fresh, paths, strict=True)
                 if (q := navs[k].requery(request, path)) is not None]
        best.update(zip((k for k, _ in again),
                        best_arcs([navs[k] for k, _ in again], [q for _, q in again]),
                        strict=True))
    for k, query in queries:
        cmds[k] = navs[k].end_control(query, best[k])


def track_paths(navs: list[Navigator], poses: np.ndarray) -> None:
    """Hand every navigator that follows a path its tracking answers for its pose
    (navs[k] at poses[k], (N, 3)), computed for all of them at once
    (taiphero.robot.path_tracking.track), where they keep their paths in one
    PathTracks; the others track their paths themselves."""
    live = [k for k, nav in enumerate(navs) if nav.tracks is not None
            and nav.status is Status.ACTIVE and nav.path is not None]
    if not live:
        return
    pool = navs[live[0]].tracks[0]
    if any(navs[k].tracks[0] is not pool for k in live):
        raise ValueError("track_paths: the navigators keep their paths in different tracks")
    p = navs[live[0]].p
    x = np.array([poses[k][0] for k in live], np.float64)
    y = np.array([poses[k][1] for k in live], np.float64)
    costs, which = costmap_stack([navs[k].costmap for k in live])
    answers = track(pool, np.array([navs[k].tracks[1] for k in live]), x, y, costs, which,
                    p.stray_distance_m, navs[live[0]].blocked_cells, p.lookahead_m,
                    PATH_AHEAD)
    for k, xk, yk, answer in zip(live, x.tolist(), y.tolist(), answers, strict=True):
        navs[k]._tracked = (navs[k].path, xk, yk, answer)


def control_all(navs: list[Navigator], poses, velocities, t: float
                ) -> list[tuple[float, float]]:
    """Each navigator's (v, w) for this control step, from its (estimated) pose and
    velocity: the path tracking of all of them at once (track_paths), then each one's
    begin_control, then control_batch."""
    track_paths(navs, poses)
    cmds = control_batch(navs, [nav.begin_control(pose, vel, t)
                                for nav, pose, vel in zip(navs, poses, velocities, strict=True)])
    for nav in navs:
        nav._tracked = None  # the answers hold for this step's costmaps only
    return cmds


def control_state(navs: list[Navigator], rows: np.ndarray, poses: np.ndarray,
                  velocities: np.ndarray, t: float, tracks: PathTracks,
                  costs: np.ndarray) -> np.ndarray:
    """Each navigator's (v, w), (K, 2), as control_all gives them, with the goal
    lifecycle of all of them stepped in array operations on their NavState.

    navs[k] holds row rows[k] of one NavState, of `tracks` (its path) and of `costs`
    ((M, H, W), its costmap: a simulation's CostmapStack), at the estimated pose
    poses[k] (K, 3) with velocity velocities[k] (K, 2). Goals reached or timed out,
    recoveries under way, the oscillation check, waits for a plan's retry, the arc
    queries and their outcome are array operations; a navigator runs its own code
    only to finish its goal, plan, start a recovery, or the first time no arc is
    valid (a fresh plan). The commands are control_all's to the bit."""
    K = len(navs)
    cmds = np.zeros((K, 2))
    if K == 0:
        return cmds
    nav0 = navs[0]
    st, p = nav0._st, nav0.p
    rows = np.asarray(rows, np.int64)
    poses = np.asarray(poses, np.float64)
    x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]

    def hypot(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        # math.hypot, as the navigator's own step (numpy's differs in the last bit)
        return np.array([math.hypot(a, b) for a, b in zip(dx.tolist(), dy.tolist(), strict=True)])

    live = np.flatnonzero(st.status[rows] == ACTIVE)
    r = rows[live]
    dist = hypot(st.goal[r, 0] - x[live], st.goal[r, 1] - y[live])
    reached = dist <= st.tolerance[r]
    late = ~reached & (t >= st.deadline[r])
    for k in live[reached]:
        navs[k]._finish(Status.SUCCEEDED, "goal reached")
    for k in live[late]:
        navs[k]._finish(Status.ABORTED, "timeout")
    keep = ~(reached | late)
    live, r, dist = live[keep], r[keep], dist[keep]

    turning = st.n_phases[r] > 0  # a recovery under way
    st.stuck_time_s[r[turning]] += p.dt
    cmds[live[turning]] = st.recovery_commands(r[turning], t)
    keep = ~turning
    live, r, dist = live[keep], r[keep], dist[keep]

    # move_base's oscillation check: progress since the anchor, or a recovery
    anchor = st.anchor[r]
    unset = np.isnan(anchor[:, 0])
    moved = ~unset & (hypot(x[live] - anchor[:, 1], y[live] - anchor[:, 2])
                      >= p.oscillation_distance_m)
    reset = unset | moved
    st.anchor[r[reset]] = np.stack([np.full(int(reset.sum()), t), x[live[reset]],
                                    y[live[reset]]], axis=1)
    st.stuck_at_anchor[r[reset]] = st.stuck_time_s[r[reset]]
    st.recoveries[r[moved]] = 0
    stalled = ~reset & (t - anchor[:, 0] >= p.oscillation_timeout_s)
    for k, row, since in zip(live[stalled], r[stalled], anchor[stalled, 0], strict=True):
        # the whole window without progress was stuck time, not only its invalid steps
        st.stuck_time_s[row] = st.stuck_at_anchor[row] + (t - since)
        cmds[k] = navs[k]._start_recovery(t, "no progress")
    keep = ~stalled
    live, r, dist = live[keep], r[keep], dist[keep]

    # a failed plan's retry waits for its time; a plan is due, or the path is blocked
    waiting = ~np.isnan(st.no_path_since[r])
    due = t >= st.next_plan[r] - TIME_EPS
    st.stuck_time_s[r[waiting & ~due]] += p.dt
    tracked = ~waiting & ~due & st.has_path[r]
    blocked = np.zeros(len(r), bool)
    if tracked.any():
        ta = track_arrays(tracks, r[tracked], x[live[tracked]], y[live[tracked]], costs,
                          r[tracked], p.stray_distance_m, nav0.blocked_cells, p.lookahead_m,
                          PATH_AHEAD)
        blocked[tracked] = ta.blocked
    plan = (waiting & due) | (~waiting & ~tracked) | blocked
    steps = {}
    for k in live[plan]:
        steps[int(k)] = navs[k].plan_step(
            Step(float(x[k]), float(y[k]), float(th[k]), float(velocities[k][0]),
                 float(velocities[k][1]), t))
    out = {}
    queries = _plan_rounds(navs, steps, out)
    for k, cmd in out.items():
        cmds[k] = cmd

    # the steady robots' arc queries (Navigator._query's), scored with the others
    go = tracked & ~blocked
    q, rq, dq = live[go], r[go], dist[go]
    if go.any():
        carrot, ahead = ta.carrot[go[tracked]], ta.ahead[go[tracked]]
    else:
        carrot, ahead = np.zeros((0, 2)), np.zeros((0, PATH_AHEAD, 2))
    v0 = np.asarray(velocities, np.float64)[q, 0]
    w0 = np.asarray(velocities, np.float64)[q, 1]
    v_top = np.full(len(q), p.max_v)
    if p.slow_distance_m > 0:
        room = (st.front_clearance[rq] - p.stop_distance_m) / (
            p.slow_distance_m - p.stop_distance_m)
        v_top = v_top * np.minimum(np.maximum(room, 0.1), 1.0)
    v_top = np.minimum(v_top, np.maximum(np.maximum(0.6 * dq, 0.03), p.min_vel_trans))
    v_lo = np.maximum(p.min_v, v0 - p.acc_v * p.dt)
    v_hi = np.maximum(np.minimum(v_top, v0 + p.acc_v * p.dt), v_lo)
    w_lo = np.maximum(-p.max_w, w0 - p.acc_w * p.dt)
    w_hi = np.minimum(p.max_w, w0 + p.acc_w * p.dt)
    here = _costs_at(nav0.frame, costs, rq, x[q], y[q])
    limit = np.where(here < INSCRIBED, INSCRIBED,
                     np.where(here == INSCRIBED, INSCRIBED + 1, NO_INFORMATION + 1))
    align = np.where(p.align_off_near_goal & (dq <= p.lookahead_m), 0.0, 1.0)
    query_rows = np.stack([x[q], y[q], th[q], v_lo, v_hi, w_lo, w_hi, carrot[:, 0],
                           carrot[:, 1], limit.astype(np.float64), align], axis=1)
    scored = np.concatenate([np.array([query.row for _, query in queries],
                                      np.float64).reshape(-1, 11), query_rows])
    if len(scored):
        paths_ahead = np.concatenate([np.array([query.ahead for _, query in queries],
                                               np.float64).reshape(-1, PATH_AHEAD, 2), ahead])
        which = np.concatenate([rows[[k for k, _ in queries]], rq]).astype(np.int32)
        res = score_rows(nav0, costs, which, scored, paths_ahead)
    else:
        res = np.zeros((0, 3))
    best = {k: ((float(v), float(w)) if ok else None)
            for (k, _), (v, w, ok) in zip(queries, res[:len(queries)].tolist(), strict=True)}
    res = res[len(queries):]
    valid = res[:, 2] != 0.0
    st.invalid_since[rq[valid]] = np.nan
    cmds[q[valid]] = res[valid, :2]
    # no valid arc: the first time a fresh plan (the navigator's own), then the wait
    since = st.invalid_since[rq]
    first = ~valid & np.isnan(since)
    for j in np.flatnonzero(first):
        k = int(q[j])
        queries.append((k, ArcQuery(Step(float(x[k]), float(y[k]), float(th[k]), float(v0[j]),
                                         float(w0[j]), t), tuple(query_rows[j].tolist()),
                                    ahead[j])))
        best[k] = None
    again = ~valid & ~first
    st.stuck_time_s[rq[again]] += p.dt
    for j in np.flatnonzero(again & (t - since >= p.patience_s)):
        cmds[q[j]] = navs[q[j]]._start_recovery(t, "no valid trajectory")
    out = {}
    _fresh_plans(navs, queries, best, out)
    for k, cmd in out.items():
        cmds[k] = cmd
    return cmds


def _costs_at(frame, costs: np.ndarray, which: np.ndarray, x: np.ndarray,
              y: np.ndarray) -> np.ndarray:
    """Costmap.cost_at_point for many points, costs[which[k]] at (x[k], y[k])."""
    ox, oy, yaw = frame.origin
    dx, dy = x - ox, y - oy
    if yaw != 0.0:
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = c * dx + s * dy, -s * dx + c * dy
    ix = np.floor(dx / frame.resolution).astype(np.int64)
    iy = np.floor(dy / frame.resolution).astype(np.int64)
    h, w = costs.shape[1:]
    inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
    out = np.full(len(x), NO_INFORMATION, np.int64)
    out[inside] = costs[which[inside], iy[inside], ix[inside]]
    return out
