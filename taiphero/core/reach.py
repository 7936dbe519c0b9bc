"""Where a robot fits, and what it can reach from a cell: one rule for the scenario
check, the drive check's random goals and the mapping tour's coverage goals."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

#: 4-connected regions (scipy's default), as the costmap-based checks use
FOUR = None
#: 8-connected regions
EIGHT = np.ones((3, 3), bool)


def fit_regions(passable: np.ndarray, resolution: float, radius: float, structure=FOUR):
    """(dist, labels): each cell's distance (m) to the nearest non-passable cell
    centre, and the connected regions (label > 0) of the cells farther than radius:
    where a robot of that half width fits, split where it cannot pass."""
    dist = ndimage.distance_transform_edt(passable) * resolution
    labels, _ = ndimage.label(dist > radius, structure=structure)
    return dist, labels


def reachable_clear(passable: np.ndarray, resolution: float, radius: float,
                    cell: tuple[int, int], clearance: float) -> np.ndarray:
    """Cells at least clearance from any obstacle that a robot of half width radius
    at cell = (ix, iy) can reach (4-connected); ValueError if it does not fit there."""
    dist, labels = fit_regions(passable, resolution, radius)
    ix, iy = cell
    h, w = passable.shape
    if not (0 <= ix < w and 0 <= iy < h) or labels[iy, ix] == 0:
        raise ValueError(f"cell {tuple(cell)} is not where the robot fits")
    return (dist >= clearance) & (labels == labels[iy, ix])
