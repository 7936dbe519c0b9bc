"""The report (taiphero.reports.page) on a small synthetic results folder with known
numbers (written by the run writer): tables, figures, the HTML page, findings, missing
conditions and the CLI; and reading a real folder that `taiphero batch` recorded."""

from __future__ import annotations

import base64
import csv
import json

import cv2
import numpy as np
import pandas as pd
import pytest

from taiphero.runs.batch import write_summary
from taiphero.world.arena import scenario_map

from .run_folders import RUNS, box_scenario, recorded_batch, write_synthetic_run

DURATION = 40.0
HOME = (0.5, 0.5)
FAR = (3.5, 2.5)  # the resource of scenarios one and two, B in three
NEAR = (3.5, 0.6)  # A in scenario three


def _resources(name):
    if name == "three":
        return [{"name": "A", "x": NEAR[0], "y": NEAR[1], "radius": 0.3, "quality": 15.0},
                {"name": "B", "x": FAR[0], "y": FAR[1], "radius": 0.3, "quality": 100.0}]
    return [{"name": "R", "x": FAR[0], "y": FAR[1], "radius": 0.3, "quality": 100.0}]


def _scenario(name):
    return box_scenario(name, _resources(name), DURATION)


def _map():
    return scenario_map(_scenario("one"))


def _run(out, name, baseline, seed, deliveries, found):
    """A run folder, written by the run writer: deliveries [(t, resource)], the first
    detection at `found` (None: never); robots shuttle home -> FAR."""
    scenario = _scenario(name)
    events = [(found, 0, "resource_found", "R" if name != "three" else "A")] if found else []
    events += [(t, i % 3, "delivered", r) for i, (t, r) in enumerate(deliveries)]
    poses = []
    for t in range(int(DURATION) + 1):
        rows = []
        for r in range(3):
            s = (t / 10 + r / 3) % 1.0
            rows.append((HOME[0] + s * (FAR[0] - HOME[0]), HOME[1] + s * (FAR[1] - HOME[1]),
                         "random_walk"))
        poses.append((float(t), rows))
    f = scenario_map(scenario).frame
    maps = np.zeros((5, *f.shape))
    if not baseline:  # a trail along the segment home -> FAR
        for s in np.linspace(0, 1, 200):
            ix, iy = f.cell_of(HOME[0] + s * (FAR[0] - HOME[0]), HOME[1] + s * (FAR[1] - HOME[1]))
            maps[1:, iy - 1:iy + 2, ix - 1:ix + 2] = 60
    write_synthetic_run(out, scenario, seed, baseline, events, poses,
                        list(zip(np.arange(5) * 10.0, maps, strict=True)))


# (totals as delivery counts, detection times) per condition
ONE = ([1, 3, 2, 5, 4], [12.0, 8.0, 20.0, 16.0, 4.0])
ONE_BASE = ([8, 10, 9, 7], [2.0, 3.0, 4.0, 5.0])
TWO = ([2, 2, 1], [10.0, 30.0, 20.0])
TWO_BASE = ([6, 7, 8], [3.0, 4.0, 5.0])
THREE = [[(5.0, "A"), (9.0, "A"), (13.0, "A"), (30.0, "B")], [(20.0, "A"), (25.0, "A")],
         [(15.0, "B"), (35.0, "B")]]


def _condition(out, name, baseline, spec):
    counts, found = spec
    for seed, (n, f) in enumerate(zip(counts, found, strict=True)):
        _run(out, name, baseline, seed, [(f + 1.0 + k, "R") for k in range(n)], f)


def make_results(out, scenarios=("one", "two", "three")):
    if "one" in scenarios:
        _condition(out, "one", False, ONE)
        _condition(out, "one", True, ONE_BASE)
    if "two" in scenarios:
        _condition(out, "two", False, TWO)
        _condition(out, "two", True, TWO_BASE)
    if "three" in scenarios:
        for seed, deliveries in enumerate(THREE):
            _run(out, "three", False, seed, deliveries, 4.0 + seed)
    write_summary(out)
    return out


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    from taiphero.reports.page import write_report

    out = make_results(tmp_path_factory.mktemp("results"))
    return write_report(out, out / "report")


def test_tables_have_exact_medians_quartiles_and_ratios(full):
    t41 = pd.read_csv(full.folder / "table_4_1.csv")
    one = t41.iloc[0]
    # totals 100 200 300 400 500 (hinges 150, 450); baseline 700 800 900 1000
    assert (one["scenario"], one["runs"], one["baseline runs"]) == ("one", 5, 4)
    assert (one["total"], one["total q1"], one["total q3"]) == (300.0, 150.0, 450.0)
    assert (one["baseline"], one["baseline q1"], one["baseline q3"]) == (850.0, 750.0, 950.0)
    assert one["% of baseline"] == pytest.approx(100 * 300 / 850, rel=1e-12)
    assert one["total / thesis"] == pytest.approx(300 / 1900, rel=1e-12)
    assert one["baseline / thesis"] == pytest.approx(850 / 8300, rel=1e-12)
    assert one["thesis %"] == pytest.approx(100 * 1900 / 8300, rel=1e-12)
    three = t41.iloc[2]  # its baseline is scenario two's: 600 700 800
    assert (three["runs"], three["baseline runs"], three["baseline"]) == (3, 3, 700.0)
    assert three["total"] == 145.0  # 145, 30, 200

    t42 = pd.read_csv(full.folder / "table_4_2.csv")
    assert list(t42["kind"]) == ["pheromone", "baseline"] * 3
    row = t42.iloc[0]  # detection 4 8 12 16 20 of a 40 s experiment
    assert (row["tuR (s)"], row["tuR q1"], row["tuR q3"], row["detected"]) == (12.0, 6.0, 18.0,
                                                                             5)
    assert row["% of experiment"] == pytest.approx(30.0)
    assert row["tuR / thesis"] == pytest.approx(12.0 / 378.95)
    assert t42.iloc[5]["tuR (s)"] == 4.0  # three's baseline row: two's baseline, 3 4 5

    t43 = pd.read_csv(full.folder / "table_4_3.csv")
    rates = [100 * n / (DURATION - f) for n, f in zip(*ONE, strict=True)]
    base = [100 * n / (DURATION - f) for n, f in zip(*ONE_BASE, strict=True)]
    row = t43.iloc[0]
    assert row["rate (q/s)"] == pytest.approx(np.mean(rates))
    assert row["rate median"] == pytest.approx(np.median(rates))
    assert row["baseline rate"] == pytest.approx(np.mean(base))
    assert row["% of baseline"] == pytest.approx(100 * np.mean(rates) / np.mean(base))
    assert row["rate / thesis"] == pytest.approx(np.mean(rates) / 1.467)
    md = (full.folder / "tables.md").read_text()
    assert "### Table 4.1 total collected" in md and "| one " in md


def test_every_figure_is_a_png_of_its_size_and_embedded_in_the_page(full):
    from taiphero.reports.figures import SIZES
    from taiphero.reports.page import FIGURES
    from taiphero.reports.paths import paths_size

    page = (full.folder / "report.html").read_text()
    md = (full.folder / "report.md").read_text()
    runs = {"4.8": len(ONE[0]), "4.9": len(TWO[0]), "4.10": len(THREE)}
    for number, (name, _) in FIGURES.items():
        path = full.folder / name
        img = cv2.imread(str(path))
        size = SIZES[number] if number in SIZES else paths_size(_map(), runs[number])
        assert img is not None and img.shape == (size[1], size[0], 3), name
        assert img.std() > 0  # not blank
        assert base64.b64encode(path.read_bytes()).decode() in page, name
        assert f"]({name})" in md
    assert full.missing == []
    assert "pheromone" in page and '"evaporation": 0.002' in page  # the configuration
    assert "taiphero" in page and "matplotlib" in page  # the versions


def test_findings_hold_with_their_numbers(full):
    by = {f["id"]: f for f in full.findings}
    assert by["a"]["holds"] is True
    assert "scenario one: median total 300 is 35.3 % of the baseline's 850" in by["a"]["lines"][0]
    assert by["b"]["holds"] is True  # the synthetic trail runs along home -> resource
    assert by["c"]["holds"] is True
    assert by["c"]["lines"][0].startswith("deliveries from A (q 15): 5, from B (q 100): 3")
    assert "2 of 3" in by["c"]["lines"][1]
    page = (full.folder / "report.html").read_text()
    assert "(c) Scenario three: about half the runs stick to the poorer resource A: holds" \
        in page


def test_a_folder_lacking_conditions_reports_what_it_can(tmp_path, capsys):
    from taiphero.app.cli import main

    out = make_results(tmp_path / "res", scenarios=("one",))
    assert main(["report", str(out), "--out", str(tmp_path / "rep")]) == 0
    err = capsys.readouterr().err.splitlines()
    for cond in ("two-pheromone", "two-baseline", "three-pheromone"):
        assert f"taiphero: missing: condition {cond}: no runs" in err
    assert any("4.7 and 4.10" in line for line in err)
    written = {p.name for p in (tmp_path / "rep").iterdir()}
    assert {"fig_4_1_total.png", "fig_4_4_collection.png", "fig_4_5_density_one.png",
            "fig_4_8_paths_one.png", "report.html", "report.md", "table_4_1.csv"} <= written
    assert "fig_4_6_density_two.png" not in written
    assert "condition two-pheromone: no runs" in (tmp_path / "rep" / "report.md").read_text()
    t41 = pd.read_csv(tmp_path / "rep" / "table_4_1.csv")
    assert t41.iloc[1]["runs"] == 0 and np.isnan(t41.iloc[1]["total"])


def test_cli_report_of_no_runs_is_one_line_error(tmp_path, capsys):
    from taiphero.app.cli import main

    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("taiphero: error: ") and "no runs" in err
    assert main(["report", str(tmp_path / "absent")]) == 2


@pytest.mark.slow
def test_reproduce_ends_by_writing_the_report(tmp_path, monkeypatch, capsys):
    """`taiphero reproduce` writes tables.md and then the report; the simulations are
    replaced by the synthetic folder."""
    from taiphero.app import cli, commands

    def fake_batch(tasks, out, jobs, resume, no_progress, worlds):
        from taiphero.runs.batch import summary_rows

        make_results(out)
        return summary_rows(out)

    monkeypatch.setattr(commands, "_batch", fake_batch)
    out = tmp_path / "repro"
    assert cli.main(["reproduce", "--runs", "1", "--jobs", "1", "--out", str(out)]) == 0
    assert (out / "tables.md").is_file() and (out / "report" / "report.html").is_file()
    assert "report in" in capsys.readouterr().out


# ------------------------------------------------- a folder `taiphero batch` recorded


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    return recorded_batch(tmp_path_factory)


def _csv_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow  # the recorded batch: about 20 s, once a session
def test_load_reads_every_file_of_a_recorded_batch(real):
    """results.load on a real batch folder: each run's files as the csv and json
    modules read them."""
    from taiphero.reports.results import load

    results = load(real)
    assert list(results.runs) == ["one-baseline", "one-pheromone"]
    frame = results.frame
    assert len(frame) == 2 * RUNS and set(frame["status"]) == {"ok"}
    for cond, runs in results.runs.items():
        assert [r.seed for r in runs] == list(range(RUNS))
        for run in runs:
            own = json.loads((run.folder / "summary.json").read_text())
            assert run.summary() == own
            row = frame[(frame["condition"] == cond) & (frame["seed"] == run.seed)].iloc[0]
            for key in ("total_collected", "deliveries", "sim_time_s", "baseline"):
                assert row[key] == own[key], (cond, key)
            assert row["collected_R"] == own["collected_by_resource"]["R"]
            rows = _csv_rows(run.folder / "events.csv")
            ev = run.events()
            assert ev["event"].tolist() == [r["event"] for r in rows]
            assert ev["t"].tolist() == [float(r["t"]) for r in rows]
            delivered = [r for r in rows if r["event"] == "delivered"]
            assert own["deliveries"] == len(delivered) and own["total_collected"] == sum(
                float(r["quality"]) for r in delivered)
            traj, rows = run.trajectory(), _csv_rows(run.folder / "trajectory.csv")
            assert len(traj) == len(rows) == 3 * (int(own["sim_time_s"]) + 1)
            np.testing.assert_allclose(traj["x"], [float(r["x"]) for r in rows])
            assert traj["state"].tolist() == [r["state"] for r in rows]
            t, maps = run.pheromone()
            assert t.tolist() == list(np.arange(0.0, own["sim_time_s"] + 1, 10.0))
            assert maps.dtype == np.uint8 and maps.shape[1:] == run.map().frame.shape
            cfg = run.config()
            assert (cfg["scenario"]["name"], cfg["seed"], cfg["baseline"]) == (
                "one", run.seed, cond == "one-baseline")
    assert results.configs["one-pheromone"]["scenario"]["resources"][0]["name"] == "R"
    # the pheromone runs delivered and laid trails; the baseline lays none
    assert frame[frame["condition"] == "one-pheromone"]["deliveries"].sum() > 0
    assert max(int(r.pheromone()[1].max()) for r in results.of("one-pheromone")) > 0
    assert max(int(r.pheromone()[1].max()) for r in results.of("one-baseline")) == 0


@pytest.mark.slow
def test_cli_report_of_a_recorded_batch(real, tmp_path, capsys):
    """`taiphero report` on a real batch folder: what it lacks on stderr, every figure
    it has data for as a PNG, embedded in the page."""
    from taiphero.app.cli import main
    from taiphero.reports.figures import SIZES
    from taiphero.reports.page import FIGURES
    from taiphero.reports.paths import paths_size
    from taiphero.reports.results import load

    out = tmp_path / "rep"
    assert main(["report", str(real), "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    for cond in ("two-pheromone", "two-baseline", "three-pheromone"):
        assert f"taiphero: missing: condition {cond}: no runs" in err
    page = (out / "report.html").read_text()
    occ = load(real).of("one-pheromone")[0].map()
    for number in ("4.1", "4.2", "4.3", "4.4", "4.5", "4.8"):
        name = FIGURES[number][0]
        img = cv2.imread(str(out / name))
        size = SIZES[number] if number in SIZES else paths_size(occ, RUNS)
        assert img is not None and img.shape == (size[1], size[0], 3) and img.std() > 0, name
        assert base64.b64encode((out / name).read_bytes()).decode() in page, name
    assert not (out / FIGURES["4.6"][0]).exists()  # no scenario-two runs
    t41 = pd.read_csv(out / "table_4_1.csv")
    assert t41["scenario"].tolist() == ["one", "two", "three"]
    assert (t41.iloc[0]["runs"], t41.iloc[0]["baseline runs"]) == (RUNS, RUNS)
    assert t41.iloc[1]["runs"] == 0
    assert "| one " in (out / "tables.md").read_text()
