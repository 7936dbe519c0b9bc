"""Any-angle smoothing of the global planner's grid path (``path_smoothing``).

D* Lite's path steps between 8-connected cells, so it runs in 45-degree pieces: a
diagonal, then a straight run. move_base's navfn, which the thesis's robots ran,
descends the gradient of an interpolated potential instead and draws paths at any
angle. ``line_of_sight`` stands for that: from each kept point it jumps to the
furthest later point of the grid path that a straight line reaches through
passable cells for no more cost (navfn's cell costs, integrated along the line)
than the grid path spends between the two, then resamples the result a cell apart.
The path's cost never grows, and it never enters the inscribed zone.
"""

from __future__ import annotations

import numpy as np

from taiphero.robot.costmap import step_cost

SAMPLE_CELLS = 0.25  # the line's cost is sampled every quarter cell
MAX_JUMP = 240  # grid points a line may skip (12 m at 0.05 m): bounds the work
COST_TOLERANCE = 1e-6  # relative: a collinear shortcut ties with its grid run
BLOCKED_COST = 1e6  # an impassable cell's stand-in on the grid path


def _grid_prefix(cells: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Cumulative edge cost of the grid path (D* Lite's d x (c_a + c_b) / 2)."""
    d = np.hypot(*np.diff(cells, axis=0).T.astype(np.float64))
    edge = d * (c[:-1] + c[1:]) / 2
    return np.concatenate([[0.0], np.cumsum(edge)])


def _furthest(i: int, pts: np.ndarray, prefix: np.ndarray, cost: np.ndarray) -> int:
    """The furthest j > i whose straight line from i costs no more than the grid run."""
    n = len(pts)
    js = np.arange(i + 2, min(n, i + 1 + MAX_JUMP))
    if not len(js):
        return i + 1
    delta = pts[js] - pts[i]
    length = np.hypot(delta[:, 0], delta[:, 1])
    samples = np.maximum(np.ceil(length / SAMPLE_CELLS).astype(np.int64), 1)
    k = np.arange(samples.max())
    t = (k[None, :] + 0.5) / samples[:, None]
    inside = k[None, :] < samples[:, None]
    t = np.where(inside, t, 0.0)
    iy = np.rint(pts[i, 0] + t * delta[:, 0:1]).astype(np.int64)
    ix = np.rint(pts[i, 1] + t * delta[:, 1:2]).astype(np.int64)
    c = step_cost(cost[iy, ix])
    c = np.where(inside, c, 0.0)
    line = c.sum(axis=1) * (length / samples)
    ok = np.isfinite(line) & (line <= (prefix[js] - prefix[i]) * (1 + COST_TOLERANCE))
    hits = np.flatnonzero(ok)
    return int(js[hits[-1]]) if len(hits) else i + 1


def smooth_cells(cells: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """The grid path ``cells`` ((N, 2) of (iy, ix)) smoothed on the costmap ``cost``
    (uint8, 0..255): (M, 2) float (iy, ix) cell coordinates, cell centres at whole
    numbers, no further than a cell apart, from the first cell to the last."""
    cells = np.asarray(cells, dtype=np.int64)
    if len(cells) < 3:
        return cells.astype(np.float64)
    pts = cells.astype(np.float64)
    c = step_cost(cost[cells[:, 0], cells[:, 1]])
    # a start inside the inscribed zone (a robot pressed to a wall): no line from or
    # through such a cell is taken, yet shortcuts beyond it stay comparable
    prefix = _grid_prefix(cells, np.where(np.isfinite(c), c, BLOCKED_COST))
    keep = [0]
    while keep[-1] < len(cells) - 1:
        keep.append(_furthest(keep[-1], pts, prefix, cost))
    out = [pts[:1]]
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        seg = pts[b] - pts[a]
        steps = max(int(np.ceil(np.hypot(*seg))), 1)
        out.append(pts[a] + seg * (np.arange(1, steps + 1)[:, None] / steps))
    return np.concatenate(out)
