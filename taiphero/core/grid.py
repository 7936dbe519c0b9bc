"""Grid frame: the one place that converts between metres and cells.

Conventions (used by every grid in taiphero: occupancy, pheromone, costmaps):

- A grid is a numpy array indexed ``[iy, ix]`` with shape ``(height, width)``.
- Row 0 is the BOTTOM row (smallest y), as in a ROS ``nav_msgs/OccupancyGrid``.
  ROS map images store the top row first, so map images are flipped vertically
  on load and on save (see taiphero.core.maps).
- ``origin = (x, y, yaw)`` is the world pose of the lower-left corner of cell
  (0, 0), exactly as map_server's ``origin``. The grid's +x axis points along
  ``yaw`` in the world; cell ``(ix, iy)`` spans ``[ix, ix+1) x [iy, iy+1)`` in
  continuous cell coordinates, so its centre is at ``(ix + 0.5, iy + 0.5)``.
- Headings: a world heading ``theta`` is ``theta - yaw`` in the grid frame.

All methods accept scalars or numpy arrays (broadcast together) and return numpy
scalars or arrays of the broadcast shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridFrame:
    width: int
    height: int
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v <= 0:
                raise ValueError(f"GridFrame.{name} must be a positive integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0):
            raise ValueError(f"GridFrame.resolution must be > 0, got {self.resolution!r}")
        object.__setattr__(self, "resolution", res)
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
            raise ValueError(f"GridFrame.origin must be 3 finite numbers, got {self.origin!r}")
        object.__setattr__(self, "origin", origin)

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape ``(height, width)``."""
        return (self.height, self.width)

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent in metres along the grid's own axes: ``(width*res, height*res)``."""
        return (self.width * self.resolution, self.height * self.resolution)

    @property
    def yaw(self) -> float:
        return self.origin[2]

    def world_to_cell(self, x, y):
        """World (x, y) in metres -> continuous cell coordinates (cx, cy)."""
        ox, oy, yaw = self.origin
        dx = np.asarray(x, dtype=np.float64) - ox
        dy = np.asarray(y, dtype=np.float64) - oy
        c, s = math.cos(yaw), math.sin(yaw)
        # rotate the world offset by -yaw into the grid's axes
        return (c * dx + s * dy) / self.resolution, (-s * dx + c * dy) / self.resolution

    def cell_to_world(self, cx, cy):
        """Continuous cell coordinates -> world (x, y); inverse of world_to_cell."""
        ox, oy, yaw = self.origin
        gx = np.asarray(cx, dtype=np.float64) * self.resolution
        gy = np.asarray(cy, dtype=np.float64) * self.resolution
        c, s = math.cos(yaw), math.sin(yaw)
        return ox + c * gx - s * gy, oy + s * gx + c * gy

    def cell_of(self, x, y):
        """World (x, y) -> integer cell indices (ix, iy) (floor; may lie outside the grid)."""
        cx, cy = self.world_to_cell(x, y)
        return np.floor(cx).astype(np.int64), np.floor(cy).astype(np.int64)

    def cell_center(self, ix, iy):
        """World (x, y) of the centre of cell (ix, iy)."""
        return self.cell_to_world(np.asarray(ix) + 0.5, np.asarray(iy) + 0.5)

    def heading_to_grid(self, theta):
        """World heading (rad) -> heading relative to the grid's +x axis."""
        return np.asarray(theta, dtype=np.float64) - self.yaw

    def heading_to_world(self, theta):
        """Grid heading (rad) -> world heading."""
        return np.asarray(theta, dtype=np.float64) + self.yaw

    def inside(self, ix, iy):
        """True where integer cell (ix, iy) lies on the grid."""
        ix, iy = np.asarray(ix), np.asarray(iy)
        return (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the grid in world coordinates.

        Exact when yaw == 0; for a rotated grid it is the axis-aligned box around
        the rotated rectangle.
        """
        w, h = self.width, self.height
        if self.yaw == 0.0:
            ox, oy, _ = self.origin
            return (ox, oy, ox + w * self.resolution, oy + h * self.resolution)
        xs, ys = self.cell_to_world(np.array([0, w, w, 0]), np.array([0, 0, h, h]))
        return (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))
