"""Angles in kernels: wrapping (the Taichi twin of taiphero.core.geometry.wrap_angle)
and the laser's beam directions."""

import functools
import math

import numpy as np
import taichi as ti

PI = math.pi


@ti.func
def wrap(a: ti.f64) -> ti.f64:
    """(a + pi) mod 2 pi - pi, the floored modulo of numpy."""
    two_pi = ti.f64(2 * PI)
    b = a + ti.f64(PI)
    return b - two_pi * ti.floor(b / two_pi) - ti.f64(PI)


@functools.lru_cache(maxsize=16)
def _directions(n: int, angle0: float) -> np.ndarray:
    a = angle0 + np.arange(n) * (2.0 * math.pi / n)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    d.flags.writeable = False
    return d


def beam_directions(n: int, angle0: float = 0.0) -> np.ndarray:
    """(n, 2) float64 unit vectors of the beams relative to the heading."""
    return _directions(int(n), float(angle0))
