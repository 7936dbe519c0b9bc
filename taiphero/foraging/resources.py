"""resource_sensor (thesis 2.3.2): the resource map's value at the robot's pose."""

from __future__ import annotations

import numpy as np

from taiphero.core.config import Resource


class ResourceMap:
    """The scenario's resource patches; `at(x, y)` gives the patch under each point."""

    def __init__(self, resources: tuple[Resource, ...]):
        self.resources = resources
        self.names = [r.name for r in resources]
        self._c = np.array([[r.x, r.y] for r in resources], dtype=np.float64)
        self._r = np.array([r.radius for r in resources], dtype=np.float64)
        self.quality = np.array([r.quality for r in resources], dtype=np.float64)

    def at(self, x, y) -> np.ndarray:
        """Index of the resource under each point, -1 where none (the first if two overlap)."""
        x, y = np.atleast_1d(x), np.atleast_1d(y)
        d = np.hypot(x[:, None] - self._c[None, :, 0], y[:, None] - self._c[None, :, 1])
        inside = d <= self._r[None, :]
        return np.where(inside.any(axis=1), np.argmax(inside, axis=1), -1)
