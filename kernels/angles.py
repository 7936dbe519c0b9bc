"""Angle wrapping inside kernels: the Taichi twin of taiphero.core.geometry.wrap_angle."""

import math

import taichi as ti

PI = math.pi


@ti.func
def wrap(a: ti.f64) -> ti.f64:
    """(a + pi) mod 2 pi - pi, the floored modulo of numpy."""
    two_pi = ti.f64(2 * PI)
    b = a + ti.f64(PI)
    return b - two_pi * ti.floor(b / two_pi) - ti.f64(PI)
