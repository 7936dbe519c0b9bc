"""Laser readings as REP 117 defines them: the one classification every consumer of a
scan uses (the costmap's reference, the mapper, the renderer; the kernels' twin is
taiphero.kernels.costmap's _beam_kind)."""

from __future__ import annotations

import numpy as np


def beam_kinds(ranges, range_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(no return, return) masks: +inf or r >= range_max is no return; a finite
    0 < r < range_max a return; -inf (too close), NaN and r <= 0 neither."""
    r = np.asarray(ranges)
    noreturn = np.isposinf(r) | (np.isfinite(r) & (r >= range_max))
    ret = np.isfinite(r) & (r > 0) & ~noreturn
    return noreturn, ret
