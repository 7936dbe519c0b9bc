"""The report's headline statistics on hand-made inputs: figures of a run cut short,
baselines cut to the compared scenario's length, censored medians, bootstrap
intervals."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from taiphero.reports.bootstrap import (
    censored_median,
    censored_values,
    interval,
    ratio_interval,
)
from taiphero.reports.runstats import figures_until
from taiphero.runs.batch import write_summary

from .run_folders import box_scenario, write_synthetic_run


def _events(found, deliveries, quality=100.0):
    rows = [{"t": 0.5, "robot": 0, "event": "state", "state": "random_walk", "resource": "",
             "quality": None}]
    rows += [{"t": t, "robot": 1, "event": "resource_found", "state": "", "resource": "R",
              "quality": quality} for t in found]
    rows += [{"t": t, "robot": 2, "event": "delivered", "state": "", "resource": "R",
              "quality": quality} for t in deliveries]
    return pd.DataFrame(rows, columns=["t", "robot", "event", "state", "resource", "quality"])


def test_figures_until_cuts_at_the_length_inclusive():
    ev = _events([5.0, 12.0], [10.0, 30.0, 40.0, 40.5, 55.0])
    got = figures_until(ev, 40.0)
    assert got == {"total": 300.0, "deliveries": 3, "first": 5.0, "rate": 300.0 / 35.0,
                   "length": 40.0}
    full = figures_until(ev, 60.0)
    assert (full["total"], full["deliveries"], full["rate"]) == (500.0, 5, 500.0 / 55.0)
    never = figures_until(_events([45.0], [50.0]), 40.0)
    assert never == {"total": 0.0, "deliveries": 0, "first": None, "rate": None,
                     "length": 40.0}


# two-baseline runs of 60 s compared with scenario two's 40 s: (found, deliveries)
BASE = [([7.0], [10.0, 30.0, 45.0, 55.0]), ([45.0], [55.0]), ([3.0], [20.0, 39.9, 40.0, 41.0]),
        ([42.0], [50.0])]
TWO = [([10.0], [20.0]), ([15.0], [25.0, 35.0]), ([None], [])]


def _run(out, cond, seed, found, deliveries, length):
    """A run folder by the run writer: found and delivered events of resource R."""
    name, kind = cond.rsplit("-", 1)
    scenario = box_scenario(name, [{"name": "R", "x": 3.5, "y": 2.5, "radius": 0.3,
                                    "quality": 100.0}], length)
    events = [(t, 1, "resource_found", "R") for t in found if t is not None]
    events += [(t, 2, "delivered", "R") for t in deliveries]
    write_synthetic_run(out, scenario, seed, kind == "baseline", events)


@pytest.fixture()
def cut(tmp_path):
    from taiphero.reports.results import load

    for seed, (found, deliveries) in enumerate(BASE):
        _run(tmp_path, "two-baseline", seed, found, deliveries, 60.0)
    for seed, (found, deliveries) in enumerate(TWO):
        _run(tmp_path, "two-pheromone", seed, found, deliveries, 40.0)
        _run(tmp_path, "three-pheromone", seed, found, deliveries, 60.0)
    write_summary(tmp_path)
    return load(tmp_path)


def test_a_longer_baseline_is_cut_to_the_scenario_it_is_compared_with(cut):
    from taiphero.reports.tables import reproduction_tables

    problems = []
    tables = reproduction_tables(cut, problems)
    assert problems == []
    two, three = tables["4.1 total collected"][1:]
    # cut at 40 s: 200 (10, 30), 0, 300 (20, 39.9, 40), 0; whole: 400, 100, 400, 100
    assert (two["baseline"], two["baseline length (s)"], two["baseline runs"]) == (100.0, 40.0,
                                                                                   4)
    assert (two["baseline q1"], two["baseline q3"]) == (0.0, 250.0)
    assert (three["baseline"], three["baseline length (s)"]) == (250.0, 60.0)
    assert two["% of baseline"] == pytest.approx(100.0 * 100.0 / 100.0)
    rows = {(r["scenario"], r["kind"]): r for r in
            tables["4.2 time until a resource is detected"]}
    # cut: 7, never (40), 3, never (40): half censored -> ">= 40"
    b2 = rows[("two", "baseline")]
    assert (b2["tuR (s)"], b2["tuR censored"], b2["detected"], b2["runs"]) == (40.0, True, 2, 4)
    b3 = rows[("three", "baseline")]  # whole: 7, 45, 3, 42
    assert (b3["tuR (s)"], b3["tuR censored"], b3["detected"]) == (24.5, False, 4)
    p2 = rows[("two", "pheromone")]  # 10, 15, never (40)
    assert (p2["tuR (s)"], p2["tuR censored"], p2["detected"]) == (15.0, False, 2)
    assert p2["% of experiment"] == pytest.approx(100 * 15.0 / 40.0)
    r2, r3 = tables["4.3 collection rate after detection"][1:]
    assert r2["baseline rate"] == pytest.approx((200 / 33 + 300 / 37) / 2, rel=1e-12)
    assert r3["baseline rate"] == pytest.approx(np.mean([400 / 53, 100 / 15, 400 / 57,
                                                         100 / 18]), rel=1e-12)
    assert r2["baseline runs"] == 4


def test_a_bare_frame_cannot_be_cut_and_says_so(cut):
    from taiphero.reports.tables import reproduction_tables

    problems = []
    tables = reproduction_tables(cut.frame, problems)
    assert tables["4.1 total collected"][1]["baseline"] == 250.0  # whole runs
    assert len(problems) == 4 and "not cut to 40 s (no events.csv)" in problems[0]


def test_the_report_writes_intervals_as_lo_hi_columns(cut, tmp_path):
    from taiphero.reports.tables import reproduction_markdown, reproduction_tables, write_csv

    tables = reproduction_tables(cut)
    write_csv(tables, tmp_path)
    t41 = pd.read_csv(tmp_path / "table_4_1.csv")
    row = t41.iloc[2]
    lo, hi = row["baseline 95% CI lo"], row["baseline 95% CI hi"]
    assert (lo, hi) == interval([400.0, 100.0, 400.0, 100.0])
    assert lo <= row["baseline"] <= hi
    assert np.isnan(t41.iloc[0]["total 95% CI lo"])  # no runs of scenario one
    md = reproduction_markdown(tables)
    assert "total 95% CI" in md and f"[{lo:.3g}, {hi:.3g}]" in md


def _km_median(times, lengths):
    """Kaplan-Meier median (the smallest time at which survival is at most a half),
    None when it never gets there."""
    t = np.array([np.inf if v is None else v for v in times])
    c = np.where(np.isinf(t), lengths, t)
    event = np.isfinite(t)
    surv, at_risk = 1.0, len(t)
    for time in np.unique(c):
        d = int(((c == time) & event).sum())
        if d:
            surv *= 1 - d / at_risk
            if surv <= 0.5:
                return float(time)
        at_risk -= int((c == time).sum())
    return None


def test_censored_median_is_kaplan_meiers_when_censoring_is_at_the_end():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 16)) * 2 + 1  # odd: the sample median is one of the runs
        t = rng.uniform(0, 150, n)
        times = [None if v > 100 else float(v) for v in t]
        med, censored = censored_median(times, [100.0] * n)
        km = _km_median(times, np.full(n, 100.0))
        if km is None:
            assert censored and med == 100.0
        else:
            assert not censored and med == km


def test_censored_median_known_answers():
    assert censored_median([None, 10.0, 20.0], [100.0] * 3) == (20.0, False)
    assert censored_median([None, None, 10.0], [100.0] * 3) == (100.0, True)
    assert censored_median([None, None, 10.0, 20.0], [100.0] * 4) == (100.0, True)
    assert censored_median([None, 5.0, None, 1.0, 2.0], [90.0, 1, 80.0, 1, 1]) == (5.0, False)
    assert censored_median([None, None, 1.0], [90.0, 80.0, 100.0]) == (80.0, True)
    assert censored_median([], []) == (None, False)
    assert list(censored_values([None, 3.0], [50.0, 50.0])) == [50.0, 3.0]


def test_bootstrap_interval_covers_the_true_median_and_is_deterministic():
    rng = np.random.default_rng(7)
    sample = rng.normal(10.0, 1.0, 31)
    ci = interval(sample)
    assert ci[0] < 10.0 < ci[1] and ci[0] < np.median(sample) < ci[1]
    assert interval(sample) == ci  # the same on every call
    assert interval(list(sample[:8]))[1] - interval(list(sample[:8]))[0] > ci[1] - ci[0]
    assert interval([5.0, 5.0, 5.0]) == (5.0, 5.0)
    assert interval([5.0]) is None and interval([None, 1.0]) is None
    mean = interval(sample, "mean")
    assert mean[0] < sample.mean() < mean[1]
    # coverage over many samples of a known distribution: near 95 %
    hits = sum(lo <= 10.0 <= hi for lo, hi in
               (interval(rng.normal(10.0, 1.0, 31)) for _ in range(200)))
    assert 0.88 <= hits / 200 <= 0.995


def test_ratio_interval_resamples_both_groups():
    rng = np.random.default_rng(11)
    base = rng.normal(100.0, 10.0, 31)
    half = rng.normal(50.0, 5.0, 31)
    lo, hi = ratio_interval(half, base)
    assert lo < 50.0 < hi and hi - lo < 20
    assert ratio_interval(half, base) == (lo, hi)
    assert ratio_interval([1.0, 2.0], [0.0, 0.0]) is None  # the baseline median is 0
    assert ratio_interval([1.0], base) is None


def test_a_paired_difference_of_runs_of_the_same_seeds_tells_a_shift_from_noise():
    from taiphero.reports.bootstrap import difference_interval

    rng = np.random.default_rng(1)
    base = rng.normal(100, 30, 16)  # wide run-to-run noise
    same, shifted = base.copy(), base + 5  # the same seeds: no change, a small shift
    assert difference_interval(same, base, paired=True) == (0.0, 0.0)
    lo, hi = difference_interval(shifted, base, paired=True)
    assert lo == pytest.approx(5) and hi == pytest.approx(5)
    lo, hi = difference_interval(shifted, base)  # unpaired: the noise hides the shift
    assert lo < 0 < hi
    nan = np.r_[np.nan, shifted[1:]]  # a pair missing a value is left out
    assert difference_interval(nan, base, paired=True) == pytest.approx((5.0, 5.0))
