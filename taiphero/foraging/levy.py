"""random_walk (thesis 2.3.2): Levy-walk exploration goals.

An isotropic random walk as in Font Llenas et al.: a uniform random direction and
a step length from a Pareto (power-law) distribution p(l) ~ l^-mu for l >= l_min,
truncated at l_max. The goal is the step's end wherever the robot fits there, even
behind a wall: as in the thesis, the navigation stack plans the way (through a door
or a corridor), with "only a limited time" to get there. Where the end lies in a
wall or outside the arena (move_base could not plan to it), the goal is pulled back
along the ray to the last cell the robot fits in before the first obstacle.
"""

from __future__ import annotations

import math

import numpy as np


def levy_step(rng: np.random.Generator, mu: float, l_min: float, l_max: float) -> float:
    """One step length: Pareto with exponent mu (mu > 1) from l_min, truncated at l_max
    (inverse-CDF sampling of the truncated distribution)."""
    a = mu - 1.0
    u = rng.random()
    lo, hi = l_min ** -a, l_max ** -a
    return float((lo - u * (lo - hi)) ** (-1.0 / a))


def levy_goal(rng: np.random.Generator, x: float, y: float, free_at, mu: float,
              l_min: float, l_max: float, resolution: float,
              blocked_end: str = "pull_back") -> tuple[float, float]:
    """A goal one Levy step from (x, y) in a uniform direction, in free space.

    free_at(xs, ys) -> bool array: where the robot fits (e.g. below the inscribed cost).
    A step whose end is blocked is, with blocked_end "pull_back", cut back along its
    ray: the first l_min of the ray may be blocked (a robot pushed against a wall
    stands in its inflated zone); the step ends where the ray then meets blocked cells
    again. With "redraw" the step is drawn again (direction and length), as a robot
    whose goal move_base cannot reach picks the next one; after 16 draws the longest
    pulled-back step is the goal.
    """
    best, best_len = (x, y), 0.0
    for _ in range(16):  # a direction straight into a wall: draw again
        heading = rng.uniform(-math.pi, math.pi)
        length = levy_step(rng, mu, l_min, l_max)
        steps = np.arange(resolution, length + 1e-9, resolution)
        xs, ys = x + steps * math.cos(heading), y + steps * math.sin(heading)
        ok = np.asarray(free_at(xs, ys), bool)
        if not ok.any():
            continue
        if ok[-1] and length >= l_min:  # the end is free: the planner finds the way there
            return float(xs[-1]), float(ys[-1])
        first = int(np.argmax(ok))  # blocked cells at the start: leaving an inflated zone
        run = ok[first:]
        end = first + (int(np.argmin(run)) if not run.all() else len(run)) - 1
        if blocked_end == "pull_back":
            if steps[first] > l_min:
                continue
            if steps[end] >= l_min:
                return float(xs[end]), float(ys[end])
        if steps[end] > best_len:  # keep the longest short step, should all be short
            best, best_len = (float(xs[end]), float(ys[end])), float(steps[end])
    return best
