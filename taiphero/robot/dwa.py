"""DWA, move_base's local planner: velocity samples in the dynamic window, rolled out
as constant-velocity arcs and scored on the robot's costmap.

Each control step's `ArcQuery` (the window, the carrot, the path ahead) is scored by
taiphero.kernels.arcs, every robot of every world in one launch (`best_arcs`); the
numpy version the kernel is tested against is taiphero.robot.reference.best_arc.
Arcs through lethal or inscribed cells, or whose footprint outline touches a lethal
cell (DWA's footprint check), are refused.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from taiphero.core import backend, robot
from taiphero.core.geometry import wrap_angle
from taiphero.kernels import arcs as arc_kernel
from taiphero.robot.costmap import costmap_stack

# path points an arc's end is held to (DWA's path distance): about 1 m ahead
PATH_AHEAD = 20

def arcs(v: np.ndarray, w: np.ndarray, times: np.ndarray):
    """Robot-frame (x, y, theta) after each time of constant-velocity arcs; (S, T) each."""
    v, w, t = v[:, None], w[:, None], times[None, :]
    th = w * t
    small = np.abs(w) < 1e-6
    safe_w = np.where(small, 1.0, w)
    x = np.where(small, v * t, v / safe_w * np.sin(th))
    y = np.where(small, 0.0, v / safe_w * (1.0 - np.cos(th)))
    return x, y, th


class Step(NamedTuple):
    """Where a control step began: the (estimated) pose, the velocity, the time."""

    x: float
    y: float
    th: float
    v0: float
    w0: float
    t: float


class ArcQuery(NamedTuple):
    """A control step waiting for its arc scoring: the kernel's row (x, y, theta, v_lo,
    v_hi, w_lo, w_hi, carrot x, carrot y, limit) and the path ahead ((PATH_AHEAD, 2)
    world points from the one nearest to the robot, the last repeated at the end)."""

    step: Step
    row: tuple
    ahead: np.ndarray


def best_arcs(navs: list, queries: list[ArcQuery]) -> list[tuple[float, float] | None]:
    """Each query's best valid arc (v, w), or None, on its navigator's costmap (navs:
    taiphero.robot.move_base.Navigator, one per query): one
    kernel launch for all (taiphero.kernels.arcs). Costs are read in place where the
    costmaps are views of one stacked array, as a simulation's are (see costmap_stack)."""
    if not queries:
        return []
    stack, which = costmap_stack([n.costmap for n in navs])
    out = score_rows(navs[0], stack, which, np.array([q.row for q in queries], np.float64),
                     np.stack([q.ahead for q in queries]))
    return [(float(v), float(w)) if ok else None for v, w, ok in out.tolist()]


def score_rows(nav, stack: np.ndarray, which: np.ndarray, rows: np.ndarray,
               ahead: np.ndarray) -> np.ndarray:
    """best_arcs for queries given as arrays: rows (Q, 11) (ArcQuery.row), ahead
    (Q, PATH_AHEAD, 2), scored on stack[which[q]] with nav's settings (all navigators
    of a simulation share them); (Q, 3) v, w and 1.0 where an arc is valid."""
    backend.init()
    f = nav.frame
    ox, oy, yaw = f.origin
    frame = np.array([ox, oy, math.cos(yaw), math.sin(yaw), f.resolution, nav.p.max_v,
                      nav.footprint_cost, nav.p.min_vel_trans, nav.p.min_vel_theta])
    out = np.empty((len(rows), 3))
    trig = np.empty((len(rows), nav.p.w_samples, nav._times.size, 2))
    arc_kernel.best_arcs(stack, np.ascontiguousarray(which, np.int32),
                         np.ascontiguousarray(rows, np.float64),
                         np.ascontiguousarray(ahead, np.float64), nav._vfrac, nav._wfrac,
                         nav._times, frame, nav.p.weights, FOOTPRINT_POINTS, out, trig)
    return out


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
