"""Angles: the one wrapping rule every numpy module uses (kernels have their own
Taichi twin in taiphero.kernels.angles, tested equal)."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a):
    """``a`` wrapped to [-pi, pi), numpy's floored modulo."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def angle_diff(a, b):
    """``a - b`` wrapped to [-pi, pi)."""
    return wrap_angle(np.asarray(a) - b)
