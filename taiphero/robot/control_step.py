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

import numpy as np

from taiphero.robot.costmap import costmap_stack
from taiphero.robot.dwa import PATH_AHEAD, ArcQuery, best_arcs
from taiphero.robot.move_base import Navigator, PlanRequest, Status
from taiphero.robot.path_tracking import track
from taiphero.robot.planner_pool import plan_searches


def control_batch(navs: list[Navigator], steps: list) -> list[tuple[float, float]]:
    """Each navigator's (v, w), from what its begin_control returned (a command, a
    PlanRequest or an ArcQuery), for all of them at once: each round of global
    searches in one launch (a failed plan may ask for its last one), every arc scoring
    in one, then the fresh plans and scorings of the robots left without a valid arc
    in one each. Each robot's results are those it would get alone: its planner row,
    costmap and state are its own."""
    cmds: list = [None] * len(navs)
    queries: list[tuple[int, ArcQuery]] = []
    waiting: list[tuple[int, PlanRequest]] = []

    def take(k: int, step) -> None:
        if isinstance(step, PlanRequest):
            waiting.append((k, step))
        elif isinstance(step, ArcQuery):
            queries.append((k, step))
        else:
            cmds[k] = step

    for k, step in enumerate(steps):
        take(k, step)
    while waiting:
        rounds, waiting = waiting, []
        paths = plan_searches([request.search for _, request in rounds])
        for (k, request), path in zip(rounds, paths, strict=True):
            take(k, navs[k].resume_control(request, path))
    best = dict(zip((k for k, _ in queries),
                    best_arcs([navs[k] for k, _ in queries], [q for _, q in queries]),
                    strict=True))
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
    return cmds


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
