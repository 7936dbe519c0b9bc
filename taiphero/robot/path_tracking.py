"""move_base's path tracking, for every robot at once: where on its global path a
robot stands, whether it strayed or the path ahead is blocked, the carrot and the
path ahead that DWA scores against.

`PathTracks` holds every robot's path as one row of padded arrays (points, their
cells and their distance along the path), written when the robot takes a plan.
`track` answers those questions for a list of rows in array operations over all of
them. taiphero.robot.move_base.Navigator computes the same for itself alone
(`_nearest`, `_path_blocked`, `_carrot`): that is the reference `track` is tested
equal to, and what a navigator falls back on when its path changed within the step.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from taiphero.robot.costmap import INSCRIBED


def along_path(points: np.ndarray) -> np.ndarray:
    """Each point's distance (m) along the path, from its first point."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(seg)])


class Tracked(NamedTuple):
    """One robot's answers for one pose: the nearest path point's index and distance,
    blocked (strayed, or an obstacle within the cells ahead), the carrot and the
    path ahead."""

    index: int
    distance: float
    blocked: bool
    carrot: np.ndarray
    ahead: np.ndarray


class PathTracks:
    """The paths of `robots` robots, row by row, padded past each path's end (points
    and distances with inf, so no padding is ever nearest or below a distance)."""

    def __init__(self, robots: int, capacity: int = 128):
        self.points = np.full((robots, capacity, 2), np.inf)
        self.cells = np.zeros((robots, capacity), np.int64)
        self.along = np.full((robots, capacity), np.inf)
        self.length = np.zeros(robots, np.int64)

    def set(self, row: int, points: np.ndarray, cells: np.ndarray, along: np.ndarray) -> None:
        n = len(points)
        if n > self.points.shape[1]:  # grow every row: paths only get so long
            cap = max(n, 2 * self.points.shape[1])
            grow = cap - self.points.shape[1]
            self.points = np.pad(self.points, ((0, 0), (0, grow), (0, 0)),
                                 constant_values=np.inf)
            self.cells = np.pad(self.cells, ((0, 0), (0, grow)))
            self.along = np.pad(self.along, ((0, 0), (0, grow)), constant_values=np.inf)
        self.points[row, :n] = points
        self.points[row, n:] = np.inf
        self.cells[row, :n] = cells
        self.along[row, :n] = along
        self.along[row, n:] = np.inf
        self.length[row] = n


class TrackArrays(NamedTuple):
    """Tracked's fields for K robots: (K,) index, distance and blocked, (K, 2) carrot,
    (K, ahead_points, 2) ahead."""

    index: np.ndarray
    distance: np.ndarray
    blocked: np.ndarray
    carrot: np.ndarray
    ahead: np.ndarray

    def answer(self, k: int) -> Tracked:
        return Tracked(int(self.index[k]), float(self.distance[k]), bool(self.blocked[k]),
                       self.carrot[k], self.ahead[k])


def track(tracks: PathTracks, rows: np.ndarray, x: np.ndarray, y: np.ndarray,
          costs: np.ndarray, which: np.ndarray, stray_m: float, blocked_cells: int,
          lookahead_m: float, ahead_points: int) -> list[Tracked]:
    """For robot rows[k] at (x[k], y[k]): its Tracked, as the navigator's own methods
    compute it. costs: (M, H, W) the robots' costmaps (taiphero.robot.costmap's
    costmap_stack), which[k] the index of row k's costmap in it; blocked_cells: the
    path cells beyond the nearest point that are checked; ahead_points: the length of
    the path ahead."""
    a = track_arrays(tracks, rows, x, y, costs, which, stray_m, blocked_cells, lookahead_m,
                     ahead_points)
    return [Tracked(*answer) for answer in zip(a.index.tolist(), a.distance.tolist(),
                                                a.blocked.tolist(), a.carrot, a.ahead,
                                                strict=True)]


def track_arrays(tracks: PathTracks, rows: np.ndarray, x: np.ndarray, y: np.ndarray,
                 costs: np.ndarray, which: np.ndarray, stray_m: float, blocked_cells: int,
                 lookahead_m: float, ahead_points: int) -> TrackArrays:
    """track's answers as arrays."""
    rows = np.asarray(rows, np.int64)
    n = tracks.length[rows]
    pts = tracks.points[rows]
    d = np.hypot(pts[..., 0] - x[:, None], pts[..., 1] - y[:, None])
    i = d.argmin(axis=1)
    k = np.arange(len(rows))
    dist = d[k, i]
    # the cells after the nearest point, as far as the path goes
    j = i[:, None] + 1 + np.arange(blocked_cells)
    valid = j < n[:, None]
    cells = tracks.cells[rows[:, None], np.minimum(j, tracks.cells.shape[1] - 1)]
    flat = costs.reshape(costs.shape[0], -1)
    hit = (flat[np.asarray(which)[:, None], cells] >= INSCRIBED) & valid
    blocked = (dist > stray_m) | hit.any(axis=1)
    along = tracks.along[rows]
    # searchsorted(along[:n], along[i] + lookahead): the count of distances below it
    target = along[k, i] + lookahead_m
    carrot = pts[k, np.minimum((along < target[:, None]).sum(axis=1), n - 1)]
    ahead = pts[k[:, None], np.minimum(i[:, None] + np.arange(ahead_points), n[:, None] - 1)]
    return TrackArrays(i, dist, blocked, carrot, ahead)
