"""Censored medians and percentile bootstrap intervals of the headline figures.

Time to first detection: a run that never detects is censored at its length, not
left out. Every run is censored (if at all) at its end, after every detection, so the
sample median of the times with censored runs at their length is the Kaplan-Meier
median while fewer than half are censored; with half or more censored the median is
only known to be at least the run length: reported as that length with a flag.

Intervals: the 2.5th and 97.5th percentiles of the statistic over BOOTSTRAP_SAMPLES
resamples (with replacement, each group resampled on its own for a ratio of two
groups), from a numpy generator seeded with BOOTSTRAP_SEED on every call, so a
report is the same every time it is written.
"""

from __future__ import annotations

import numpy as np

BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 20190
LEVEL = 0.95


def censored_values(times, lengths) -> np.ndarray:
    """Each run's detection time, or its length where it never detected (None/NaN)."""
    t = np.array([np.nan if v is None else v for v in times], dtype=np.float64)
    n = np.array([np.nan if v is None else v for v in lengths], dtype=np.float64)
    return np.where(np.isnan(t), n, t)


def censored_median(times, lengths) -> tuple[float | None, bool]:
    """(median, censored): the median detection time with never-detecting runs at their
    length; (the shortest censoring length, True) when half or more are censored."""
    t = np.array([np.nan if v is None else v for v in times], dtype=np.float64)
    c = censored_values(times, lengths)
    if not len(c) or np.isnan(c).any():
        return None, False
    missing = np.isnan(t)
    if 2 * missing.sum() >= len(t):
        return float(c[missing].min()), True
    return float(np.median(c)), False


def _resample(values: np.ndarray, rng: np.random.Generator, samples: int) -> np.ndarray:
    return values[rng.integers(0, len(values), (samples, len(values)))]


def _interval(stats: np.ndarray) -> tuple[float, float] | None:
    ok = stats[np.isfinite(stats)]
    if len(ok) < 0.5 * len(stats):  # mostly undefined (e.g. a zero denominator)
        return None
    lo, hi = np.percentile(ok, [50 * (1 - LEVEL), 50 * (1 + LEVEL)])
    return float(lo), float(hi)


def _floats(values) -> np.ndarray:
    """float64 values, None as NaN."""
    return np.array([np.nan if x is None else x for x in values], dtype=np.float64)


def _clean(values) -> np.ndarray:
    v = _floats(values)
    return v[~np.isnan(v)]


STATS = {"median": lambda x: np.median(x, axis=1), "mean": lambda x: np.mean(x, axis=1)}


def interval(values, stat: str = "median", samples: int = BOOTSTRAP_SAMPLES
             ) -> tuple[float, float] | None:
    """95 % percentile bootstrap interval of stat ("median" or "mean") of the non-missing
    values; None with fewer than two."""
    v = _clean(values)
    if len(v) < 2:
        return None
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    return _interval(STATS[stat](_resample(v, rng, samples)))


def ratio_interval(values, base, stat: str = "median", samples: int = BOOTSTRAP_SAMPLES
                   ) -> tuple[float, float] | None:
    """95 % interval of 100 * stat(values) / stat(base), both groups resampled."""
    both = _both_resampled(values, base, stat, samples)
    if both is None:
        return None
    top, bottom = both
    with np.errstate(divide="ignore", invalid="ignore"):
        return _interval(np.where(bottom != 0, 100.0 * top / bottom, np.nan))


def difference_interval(values, base, stat: str = "median", paired: bool = False,
                        samples: int = BOOTSTRAP_SAMPLES) -> tuple[float, float] | None:
    """95 % interval of stat(values) - stat(base): a change between two conditions is
    told from run-to-run noise where it excludes 0. paired: values[i] and base[i] are
    runs of one seed (a sweep's points share their seeds), so seeds are resampled
    together, and a pair missing either value is left out; else each group on its own."""
    if paired:
        pairs = _pairs_resampled(values, base, samples)
        return None if pairs is None else _interval(STATS[stat](pairs[0]) -
                                                    STATS[stat](pairs[1]))
    both = _both_resampled(values, base, stat, samples)
    return None if both is None else _interval(both[0] - both[1])


def _both_resampled(values, base, stat: str, samples: int):
    """stat over `samples` resamples of each group on its own (values first, from one
    seeded generator), or None with fewer than two values in either."""
    v, b = _clean(values), _clean(base)
    if len(v) < 2 or len(b) < 2:
        return None
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    return STATS[stat](_resample(v, rng, samples)), STATS[stat](_resample(b, rng, samples))


def sum_ratio_interval(top, bottom, samples: int = BOOTSTRAP_SAMPLES
                       ) -> tuple[float, float] | None:
    """95 % interval of sum(top) / sum(bottom), where top[i] and bottom[i] are one
    run's (resampled together): a pooled ratio's uncertainty over its runs. None with
    fewer than two runs."""
    pairs = _pairs_resampled(top, bottom, samples)
    if pairs is None:
        return None
    num, den = pairs[0].sum(axis=1), pairs[1].sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _interval(np.where(den > 0, num / den, np.nan))


def _pairs_resampled(first, second, samples: int):
    """(samples, n) resamples of the pairs (first[i], second[i]), pairs missing either
    value left out, both from one seeded draw of indices; None with fewer than two."""
    a, b = _floats(first), _floats(second)
    keep = ~(np.isnan(a) | np.isnan(b))
    a, b = a[keep], b[keep]
    if len(a) < 2:
        return None
    idx = np.random.default_rng(BOOTSTRAP_SEED).integers(0, len(a), (samples, len(a)))
    return a[idx], b[idx]
