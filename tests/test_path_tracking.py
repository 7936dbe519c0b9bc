"""Path tracking for all robots at once (taiphero.robot.path_tracking) against each
navigator's own answers: the nearest path point, stray or blocked, the carrot and
the path ahead."""

import types

import numpy as np

from taiphero.core.config import load_scenario
from taiphero.robot.control_step import track_paths
from taiphero.robot.costmap import Costmap, CostmapStack
from taiphero.robot.dwa import Step
from taiphero.robot.move_base import Navigator, Status
from taiphero.robot.path_tracking import PathTracks
from taiphero.world.arena import scenario_map


def random_path(gen, free, frame, length):
    """A random walk of 8-neighbour cells from a free cell: (points, cells)."""
    h, w = free.shape
    fy, fx = np.nonzero(free)
    j = gen.integers(len(fy))
    steps = gen.integers(-1, 2, size=(length - 1, 2))
    iy = np.clip(np.concatenate([[fy[j]], fy[j] + np.cumsum(steps[:, 0])]), 0, h - 1)
    ix = np.clip(np.concatenate([[fx[j]], fx[j] + np.cumsum(steps[:, 1])]), 0, w - 1)
    return np.stack([iy, ix], axis=1)


def test_tracking_all_robots_at_once_equals_each_navigator_alone():
    occ = scenario_map(load_scenario("two"))
    gen = np.random.default_rng(5)
    robots = 6
    layers = CostmapStack(1, robots, occ.frame.shape)
    tracks = PathTracks(robots, capacity=16)  # small: long paths make it grow
    batched, alone = [], []
    for i in range(robots):
        cm = Costmap(occ, stack=layers, at=(0, i))
        cm.sensed[gen.random(cm.shape) < 0.02] = True  # obstacles on some paths
        cm.update()
        twin = Costmap(occ)
        twin.sensed[...] = cm.sensed
        twin.update()
        batched.append(Navigator(cm, tracks=(tracks, i)))
        alone.append(Navigator(twin))
    free = occ.free_mask()
    checked = {"blocked": 0, "stray": 0, "clear": 0}
    for trial in range(40):
        poses = []
        for a, b in zip(batched, alone, strict=True):
            if trial % 4 == 0 or a.path is None:  # new paths now and then
                cells = random_path(gen, free, occ.frame, int(gen.integers(2, 300)))
                goal = occ.frame.cell_center(cells[-1, 1], cells[-1, 0])
                search = types.SimpleNamespace(goal=(-1, -1))
                for nav in (a, b):
                    nav.set_goal(float(goal[0]), float(goal[1]), 0.0)
                    assert nav._take_plan(search, cells)
            k = gen.integers(len(a.path))
            poses.append(np.array([*(a.path[k] + gen.normal(0, 0.3, 2)), 0.0]))
        track_paths(batched, poses)
        for a, b, pose in zip(batched, alone, poses, strict=True):
            assert a.status is Status.ACTIVE and a._tracked is not None
            x, y = float(pose[0]), float(pose[1])
            tracked = a._tracked[3]
            i, d = b._nearest(x, y)
            assert (tracked.index, tracked.distance) == (i, d)
            blocked = b._path_blocked(x, y)
            assert tracked.blocked == blocked
            checked["stray" if d > b.p.stray_distance_m else
                    "blocked" if blocked else "clear"] += 1
            np.testing.assert_array_equal(tracked.carrot, b._carrot(x, y))
            step = Step(x, y, 0.0, 0.1, 0.0, 0.0)
            qa, qb = a._query(step), b._query(step)
            assert qa.row == qb.row
            np.testing.assert_array_equal(qa.ahead, qb.ahead)
    assert tracks.points.shape[1] >= 299  # grew past its first capacity
    assert min(checked.values()) > 10, checked  # each case seen
