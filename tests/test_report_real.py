"""The report on a real results folder written by the simulator (`taiphero batch`,
tests/run_folders.py): scenario one's pheromone runs for 80 s and its baseline for
120 s, so the report cuts the baseline to 80 s from its real events.csv."""

from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest

from .run_folders import BASELINE_S, PHEROMONE_S, RUNS, recorded_batch


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    return recorded_batch(tmp_path_factory)


def _by_csv(folder, length):
    """total, deliveries and first detection up to `length`, read with the csv module."""
    total, n, first = 0.0, 0, None
    with open(folder / "events.csv", newline="") as f:
        for row in csv.DictReader(f):
            t = float(row["t"])
            if t > length:
                continue
            if row["event"] == "delivered":
                total += float(row["quality"])
                n += 1
            elif row["event"] == "resource_found":
                first = t if first is None else min(first, t)
    return total, n, first


@pytest.mark.slow
def test_recomputing_a_real_run_reproduces_its_summary_exactly(real):
    from taiphero.reports.runstats import figures_until

    folders = sorted(real.glob("runs/*/*"))
    assert {p.parent.name for p in folders} == {"one-pheromone", "one-baseline"}
    for folder in folders:
        s = json.loads((folder / "summary.json").read_text())
        got = figures_until(pd.read_csv(folder / "events.csv"), s["sim_time_s"])
        assert got["total"] == s["total_collected"]
        assert got["deliveries"] == s["deliveries"]
        assert got["first"] == s["time_to_first_detection_s"]
        assert got["rate"] == s["collection_rate_after_detection"]
        half = s["sim_time_s"] / 2
        cut = figures_until(pd.read_csv(folder / "events.csv"), half)
        total, n, first = _by_csv(folder, half)
        assert (cut["total"], cut["deliveries"], cut["first"]) == (total, n, first)
        if first is not None and half > first:
            assert cut["rate"] == total / (half - first)


def _median(values):
    v = sorted(values)
    return (v[0] + v[1]) / 2 if len(v) == 2 else v[len(v) // 2]


@pytest.mark.slow
def test_the_report_of_a_real_folder(real, tmp_path):
    """Tables 4.1-4.3 of the real folder against its events.csv and summary.json, read
    with the csv and json modules (two runs each: the median is the mean of the two,
    the quartiles the two values)."""
    from taiphero.reports.page import write_report

    assert RUNS == 2
    runs = {cond: [real / "runs" / cond / str(seed) for seed in range(RUNS)]
            for cond in ("one-pheromone", "one-baseline")}
    own = [json.loads((f / "summary.json").read_text()) for f in runs["one-pheromone"]]
    base = [json.loads((f / "summary.json").read_text()) for f in runs["one-baseline"]]
    assert [s["sim_time_s"] for s in own + base] == [PHEROMONE_S] * 2 + [BASELINE_S] * 2
    cut = [_by_csv(f, PHEROMONE_S) for f in runs["one-baseline"]]  # (total, n, first)
    whole = [_by_csv(f, BASELINE_S) for f in runs["one-baseline"]]
    assert [w[0] for w in whole] == [s["total_collected"] for s in base]
    assert sum(c[1] for c in cut) < sum(w[1] for w in whole)  # the cut drops deliveries
    assert all(s["deliveries"] > 0 for s in base)  # the baseline delivers

    rep = tmp_path / "report"
    report = write_report(real, rep)
    t41 = pd.read_csv(rep / "table_4_1.csv").iloc[0]
    totals, btotals = [s["total_collected"] for s in own], [c[0] for c in cut]
    assert (t41["runs"], t41["baseline runs"]) == (2, 2)
    assert (t41["total"], t41["total q1"], t41["total q3"]) == (_median(totals), min(totals),
                                                                max(totals))
    assert (t41["baseline"], t41["baseline q1"], t41["baseline q3"]) == (
        _median(btotals), min(btotals), max(btotals))
    assert t41["baseline length (s)"] == PHEROMONE_S
    if _median(btotals):
        assert t41["% of baseline"] == pytest.approx(100 * _median(totals) / _median(btotals))
    t42 = pd.read_csv(rep / "table_4_2.csv")
    for kind, firsts in (("pheromone", [s["time_to_first_detection_s"] for s in own]),
                         ("baseline", [c[2] for c in cut])):
        row = t42[(t42["scenario"] == "one") & (t42["kind"] == kind)].iloc[0]
        assert row["detected"] == sum(f is not None for f in firsts)
        if None in firsts:  # half the runs or more never detect: only >= the run length
            assert (row["tuR (s)"], bool(row["tuR censored"])) == (PHEROMONE_S, True)
        else:
            assert (row["tuR (s)"], bool(row["tuR censored"])) == (_median(firsts), False)
    t43 = pd.read_csv(rep / "table_4_3.csv").iloc[0]
    rates = [s["collection_rate_after_detection"] for s in own]
    brates = [c[0] / (PHEROMONE_S - c[2]) for c in cut if c[2] is not None]
    assert t43["rate (q/s)"] == pytest.approx(np.mean([r for r in rates if r is not None]))
    assert t43["baseline rate"] == pytest.approx(np.mean(brates), rel=1e-12)

    by = {f["id"]: f for f in report.findings}
    assert set(by) == {"a", "b", "b2", "c", "d"}
    for f in report.findings:
        for line in f["lines"]:
            if line == "no runs to judge this by":  # (c): no scenario-three runs here
                continue
            assert "\n" not in line and any(c.isdigit() for c in line), (f["id"], line)
    assert by["a"]["holds"] in (True, False)
    assert by["c"]["holds"] is None  # nothing to judge it by
    # the paths of the pheromone runs, as one block
    assert (rep / "fig_4_8_paths_one.png").is_file()
    md = (rep / "report.md").read_text()
    html = (rep / "report.html").read_text()
    for text in (md, html):
        assert "total 95% CI" in text and "(d) Robots follow the trail the wrong way" in text
        assert "no quantitative analysis was conducted" in text
    assert any("condition two-pheromone: no runs" == m for m in report.missing)
    tables = (rep / "tables.md").read_text()
    assert "baseline length (s)" in tables and "tuR censored" in tables


@pytest.mark.slow
def test_trail_shares_of_the_real_snapshots(real):
    """joined_share on the real pheromone snapshots: a share of the snapshots (every
    10 s) from the first detection to the run's end, none where nothing was detected."""
    from taiphero.reports.density import places
    from taiphero.reports.results import load
    from taiphero.reports.trails import joined_share

    for run in load(real).of("one-pheromone"):
        t, maps = run.pheromone()
        assert np.all(np.diff(t) > 0) and maps.shape[0] == len(t)
        home, (res,) = places(run.config())
        first = run.summary()["time_to_first_detection_s"]
        share, n = joined_share(t, maps, run.config(), run.map(), home, res, first,
                                PHEROMONE_S)
        if first is None:
            assert (share, n) == (None, 0)
        else:
            assert n == int(((t >= first) & (t <= PHEROMONE_S)).sum()) > 0
            assert 0.0 <= share <= 1.0 and share * n == pytest.approx(round(share * n))
