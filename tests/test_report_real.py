"""The report on a real results folder written by the simulator (`taiphero batch`):
scenario one's pheromone runs for 60 s and its baseline for 120 s, so the report
cuts the baseline to 60 s from its real events.csv."""

from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest

PHEROMONE_S, BASELINE_S = 60.0, 120.0


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    from taiphero.app.cli import main

    out = tmp_path_factory.mktemp("real")
    common = ["--runs", "1", "--worlds", "1", "--no-progress", "--out", str(out)]
    assert main(["batch", "one", "--duration", f"{PHEROMONE_S:g}", *common]) == 0
    assert main(["batch", "one", "--baseline", "--baseline-only", "--duration",
                 f"{BASELINE_S:g}", *common]) == 0
    return out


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


@pytest.mark.slow
def test_the_report_of_a_real_folder(real):
    from taiphero.reports.page import write_report

    base = real / "runs" / "one-baseline" / "0"
    s = json.loads((base / "summary.json").read_text())
    assert s["sim_time_s"] == BASELINE_S and s["deliveries"] > 0  # the baseline delivers
    report = write_report(real, real / "report")
    t41 = pd.read_csv(real / "report" / "table_4_1.csv")
    one = t41.iloc[0]
    total, _, first = _by_csv(base, PHEROMONE_S)
    assert one["baseline"] == total and one["baseline length (s)"] == PHEROMONE_S
    assert one["baseline runs"] == 1 and one["runs"] == 1
    assert total < s["total_collected"]  # the cut dropped deliveries after 60 s
    t42 = pd.read_csv(real / "report" / "table_4_2.csv")
    row = t42[(t42["scenario"] == "one") & (t42["kind"] == "baseline")].iloc[0]
    assert row["tuR (s)"] == (first if first is not None else PHEROMONE_S)
    t43 = pd.read_csv(real / "report" / "table_4_3.csv")
    assert t43.iloc[0]["baseline rate"] == pytest.approx(total / (PHEROMONE_S - first),
                                                         rel=1e-12)
    by = {f["id"]: f for f in report.findings}
    assert set(by) == {"a", "b", "b2", "c", "d"}
    for f in report.findings:
        for line in f["lines"]:
            if line == "no runs to judge this by":  # (c): no scenario-three runs here
                continue
            assert "\n" not in line and any(c.isdigit() for c in line), (f["id"], line)
    assert by["a"]["holds"] in (True, False)
    # the paths of the one pheromone run, as one 2 x 2 block
    assert (real / "report" / "fig_4_8_paths_one.png").is_file()
    md = (real / "report" / "report.md").read_text()
    html = (real / "report" / "report.html").read_text()
    for text in (md, html):
        assert "total 95% CI" in text and "(d) Robots follow the trail the wrong way" in text
        assert "no quantitative analysis was conducted" in text
    assert any("condition two-pheromone: no runs" == m for m in report.missing)
    tables = (real / "report" / "tables.md").read_text()
    assert "baseline length (s)" in tables and "tuR censored" in tables
    # trail shares from the real pheromone snapshots: a share in [0, 1] or none
    from taiphero.reports.density import places
    from taiphero.reports.results import load
    from taiphero.reports.trails import joined_share

    run = load(real).of("one-pheromone")[0]
    t, maps = run.pheromone()
    home, (res,) = places(run.config())
    share, n = joined_share(t, maps, run.config(), run.map(), home, res,
                            run.summary(0)["time_to_first_detection_s"], PHEROMONE_S)
    assert (share is None and n == 0) or (0.0 <= share <= 1.0 and n > 0)
    assert np.all(np.diff(t) > 0)
