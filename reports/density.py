"""Densities over a scenario's map, for figures 4.5-4.7 and the trail finding.

Pheromone density follows the thesis (4.4): the sum of every central-map snapshot
of every run, divided by its maximum. Position density is a kernel density estimate
of the robots' true positions sampled once a second over all runs, computed as a 2D
histogram on the map's cells smoothed by a Gaussian kernel (scipy), also scaled to a
maximum of 1. Both are arrays on the map's grid (row 0 = bottom, taiphero.core.grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from taiphero.core.gridgraph import geodesic
from taiphero.core.maps import OccupancyMap

KDE_BANDWIDTH_M = 0.25  # the kernel's standard deviation
TRAIL_WIDTH_M = 0.5  # half-width of the corridor around the shortest home-resource path


@dataclass(frozen=True)
class Place:
    name: str
    x: float
    y: float
    radius: float
    quality: float | None = None


def places(config: dict) -> tuple[Place, list[Place]]:
    """Home and the resources of a run's config.json."""
    s = config["scenario"]
    h = s["home"]
    home = Place("home", h["x"], h["y"], h["radius"])
    return home, [Place(r["name"], r["x"], r["y"], r["radius"], r["quality"])
                  for r in s["resources"]]


def pheromone_density(runs, occ: OccupancyMap) -> tuple[np.ndarray | None, list, list[str]]:
    """(density or None, each used run's sum of its snapshots, problems) over the runs'
    pheromone.npz; the density is the runs' sum over its peak."""
    per_run, problems = [], []
    for run in runs:
        if not run.has("pheromone.npz"):
            problems.append(f"{run.condition}/{run.seed}: no pheromone.npz")
            continue
        _, maps = run.pheromone()
        if maps.ndim != 3 or maps.shape[1:] != occ.frame.shape:
            problems.append(f"{run.condition}/{run.seed}: pheromone maps of shape "
                            f"{maps.shape} do not match the map {occ.frame.shape}")
            continue
        per_run.append(maps.sum(axis=0, dtype=np.float64))
    if not per_run:
        return None, [], problems
    total = sum(per_run)
    peak = total.max()
    return (total / peak if peak > 0 else total), per_run, problems


def position_density(runs, occ: OccupancyMap, bandwidth_m: float = KDE_BANDWIDTH_M
                     ) -> tuple[np.ndarray | None, int, list[str]]:
    """(density or None, samples, problems) of the robots' true positions at whole
    seconds over the runs' trajectory.csv."""
    f = occ.frame
    hist = np.zeros(f.shape, np.float64)
    samples, problems = 0, []
    for run in runs:
        if not run.has("trajectory.csv"):
            problems.append(f"{run.condition}/{run.seed}: no trajectory.csv")
            continue
        traj = run.trajectory()
        t = traj["t"].to_numpy(np.float64)
        keep = np.abs(t - np.rint(t)) < 1e-6  # once a second, as the thesis samples
        cx, cy = f.world_to_cell(traj["x"].to_numpy()[keep], traj["y"].to_numpy()[keep])
        h, _, _ = np.histogram2d(cy, cx, bins=f.shape, range=((0, f.height), (0, f.width)))
        hist += h
        samples += int(keep.sum())
    if not samples:
        return None, 0, problems
    dens = ndimage.gaussian_filter(hist, bandwidth_m / f.resolution, mode="constant")
    return dens / dens.max(), samples, problems


def nearest_free(free: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    if free[cell]:
        return cell
    ys, xs = np.nonzero(free)
    k = np.argmin((ys - cell[0]) ** 2 + (xs - cell[1]) ** 2)
    return int(ys[k]), int(xs[k])


def _visible(free: np.ndarray, p: np.ndarray, q: np.ndarray) -> bool:
    """Whether the straight segment between cell centres p and q = (iy, ix) stays on
    free cells."""
    n = int(np.ceil(2 * np.hypot(*(q - p)))) + 1
    pts = np.rint(p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)).astype(int)
    return bool(free[pts[:, 0], pts[:, 1]].all())


def shortest_path(occ: OccupancyMap, a: Place, b: Place) -> np.ndarray | None:
    """A shortest free path from a to b as cell corners (k, 2) = (iy, ix), pulled taut
    (line-of-sight shortcuts of the grid path, so it nears the Euclidean shortest
    path rather than one of the many 8-connected ones); None when b is unreachable."""
    f = occ.frame
    free = occ.free_mask()

    def cell(p):
        ix, iy = f.cell_of(p.x, p.y)
        return nearest_free(free, (int(np.clip(iy, 0, f.height - 1)),
                                    int(np.clip(ix, 0, f.width - 1))))

    ca, cb = cell(a), cell(b)
    to_b = geodesic(free, f.resolution, cb)
    if not np.isfinite(to_b[ca]):
        return None
    padded = np.pad(to_b, 1, constant_values=np.inf)
    grid = [ca]
    while grid[-1] != cb:  # steepest descent of the distance to b reaches b
        y, x = grid[-1]
        window = padded[y:y + 3, x:x + 3]
        dy, dx = np.unravel_index(np.argmin(window), window.shape)
        grid.append((y + dy - 1, x + dx - 1))
    grid = np.array(grid)
    corners, i = [grid[0]], 0
    while i < len(grid) - 1:
        j = len(grid) - 1
        while j > i + 1 and not _visible(free, grid[i], grid[j]):
            j -= 1
        corners.append(grid[j])
        i = j
    return np.array(corners)


def trail_corridor(occ: OccupancyMap, a: Place, b: Place, width_m: float = TRAIL_WIDTH_M
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """Free cells within width_m of the shortest free path from a to b, and each cell's
    position along the way (0 at a, 1 at b); None when b cannot be reached from a. A
    straight segment would cross walls in the two-room arena, so the corridor follows
    the path the robots can drive."""
    path = shortest_path(occ, a, b)
    if path is None:
        return None
    f = occ.frame
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / max(seg.sum(), 1e-12)
    line = np.zeros(f.shape, bool)
    on_line = np.zeros(f.shape)  # position along the path of each path cell
    for k, (p, q) in enumerate(zip(path[:-1], path[1:], strict=True)):
        s = np.linspace(0.0, 1.0, int(np.ceil(2 * seg[k])) + 1)
        pts = np.rint(p + s[:, None] * (q - p)).astype(int)
        line[pts[:, 0], pts[:, 1]] = True
        on_line[pts[:, 0], pts[:, 1]] = cum[k] + s * (cum[k + 1] - cum[k])
    dist, (iy, ix) = ndimage.distance_transform_edt(~line, return_indices=True)
    return (dist * f.resolution <= width_m) & occ.free_mask(), on_line[iy, ix]
