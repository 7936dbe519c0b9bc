"""The TurtleBot3 Burger: speed limits, mass and navigation footprint (DESIGN.md section 4).

Every layer that needs the robot's size or limits reads them here: physics, the
costmap's inscribed radius, DWA's footprint check and velocity window, the
state machine's reactive command and the renderer.
"""

from __future__ import annotations

import math

import numpy as np

MAX_V = 0.22  # m/s, forward and backward
MAX_W = 2.84  # rad/s
ACC_V = 2.5  # m/s^2
ACC_W = 3.2  # rad/s^2
MASS = 1.0  # kg (about 1 kg)
#: navigation footprint in base_link coordinates (counter-clockwise), from
#: turtlebot3_navigation's costmap_common_params_burger.yaml
FOOTPRINT = np.array(
    [(-0.105, -0.105), (0.041, -0.105), (0.041, 0.105), (-0.105, 0.105)], dtype=np.float64
)
#: half the footprint's width: the clearance a robot needs to pass
HALF_WIDTH = float(np.abs(FOOTPRINT[:, 1]).max())


def _inscribed_radius(polygon: np.ndarray) -> float:
    """costmap_2d's calculateMinAndMaxDistances: the smallest distance from base_link
    to an edge of the footprint."""
    out = math.inf
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        d = b - a
        t = float(np.clip(-(a @ d) / (d @ d), 0.0, 1.0))
        out = min(out, float(np.hypot(*(a + t * d))))
    return out


#: the footprint's inscribed radius, as costmap_2d derives it (0.041 m)
INSCRIBED_RADIUS = _inscribed_radius(FOOTPRINT)
#: the farthest footprint corner from base_link
CIRCUMSCRIBED_RADIUS = float(np.hypot(*FOOTPRINT.T).max())
