"""Medians and quartiles as the thesis reads them off its 31 runs.

The thesis (4.1) takes the lower quartile, median and upper quartile of 31 runs as
the 8th, 16th and 24th best run: Tukey's hinges, the medians of the lower and upper
halves with the median itself left out when the count is odd. Tables and boxplots
both use these, so the boxes show the tables' numbers.
"""

from __future__ import annotations

import numpy as np


def hinges(values, axis: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q1, median, q3) along `axis`; NaNs must be removed by the caller. With one
    value all three are that value."""
    x = np.sort(np.asarray(values, dtype=np.float64), axis=axis)
    n = x.shape[axis]
    if n == 0:
        raise ValueError("hinges of no values")
    half = n // 2
    lower = np.take(x, np.arange(0, max(half, 1)), axis=axis)
    upper = np.take(x, np.arange(n - max(half, 1), n), axis=axis)
    return np.median(lower, axis=axis), np.median(x, axis=axis), np.median(upper, axis=axis)


def summary(values) -> dict:
    """n, q1, median, q3 and mean of the non-NaN values (None where there are none)."""
    v = np.asarray([x for x in values if x is not None and x == x], dtype=np.float64)
    if not len(v):
        return {"n": 0, "q1": None, "median": None, "q3": None, "mean": None}
    q1, med, q3 = hinges(v)
    return {"n": len(v), "q1": float(q1), "median": float(med), "q3": float(q3),
            "mean": float(v.mean())}
