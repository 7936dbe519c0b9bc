"""p_follower (thesis 2.3.2): following the pheromone trail from the sector sums.

Two modes, as the thesis built them:
- reactive: wheel speeds set directly, forward speed proportional to how close the
  strongest sector is to the heading, turn rate growing with its offset;
- nav goal: a navigation goal a set distance toward the strongest sector, handed
  to move_base with a timeout (collision avoidance comes with it).
"""

from __future__ import annotations

import math

import numpy as np

from taiphero.kernels.sectors import sector_bounds


def sector_centres(n: int, angle_deg: float) -> np.ndarray:
    """(n,) bearing of each sector's centre relative to the heading, rad."""
    return sector_bounds(n, angle_deg).mean(axis=1)


def strongest(sums: np.ndarray) -> int:
    """Index of the sector with the most pheromone (the centre-most among ties)."""
    n = len(sums)
    best = np.flatnonzero(sums == sums.max())
    return int(best[np.argmin(np.abs(best - (n - 1) / 2))])


def reactive_command(sums: np.ndarray, angle_deg: float, max_v: float,
                     max_w: float) -> tuple[float, float]:
    """(v, w): v = max_v (1 - |phi| / (view/2)), w = max_w phi / (view/2), phi the
    strongest sector's bearing; the thesis's 'forward speed proportional to how close
    the sector is to the heading and the rotational speed inversely so'."""
    phi = sector_centres(len(sums), angle_deg)[strongest(sums)]
    half = math.radians(angle_deg) / 2
    return max_v * (1.0 - abs(phi) / half), max_w * phi / half


def goal_toward(sums: np.ndarray, angle_deg: float, pose, distance: float):
    """A goal `distance` m from pose (x, y, theta) toward the strongest sector."""
    phi = sector_centres(len(sums), angle_deg)[strongest(sums)]
    x, y, th = pose
    return x + distance * math.cos(th + phi), y + distance * math.sin(th + phi)
