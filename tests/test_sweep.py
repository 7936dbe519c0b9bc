"""`taiphero sweep`: the spec, its grid, its checks, the table it writes, resuming."""

import html.parser
import json

import numpy as np
import pandas as pd
import pytest

from taiphero.app.cli import main
from taiphero.core.errors import InputError
from taiphero.runs import sweep

SPEC = """name = "tiny"
scenarios = ["one"]
kinds = ["pheromone"]
seeds = "0-1"
duration_s = 20
[parameters]
"robots.count" = [1, 2]
"pheromone.evaporation" = [0.001, 0.004]
"""


def write(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_the_spec_reads_as_written(tmp_path):
    spec = sweep.load_spec(write(tmp_path, SPEC))
    assert spec.name == "tiny" and spec.scenarios == ("one",) and spec.kinds == ("pheromone",)
    assert spec.seeds == (0, 1) and spec.duration_s == 20.0 and spec.design == "grid"
    assert [(a.key, a.values, a.scaled) for a in spec.axes] == [
        ("robots.count", (1, 2), False), ("pheromone.evaporation", (0.001, 0.004), False)]
    # the command line's seeds and duration win
    other = sweep.load_spec(write(tmp_path, SPEC), seeds="5,7", duration_s=9)
    assert other.seeds == (5, 7) and other.duration_s == 9.0


def test_a_grid_is_the_product_of_its_values(tmp_path):
    spec = sweep.load_spec(write(tmp_path, SPEC.replace("[1, 2]", "[1, 2, 3]")))
    got = sweep.points(spec, "one")
    assert len(got) == 3 * 2
    assert {(p["robots.count"][0], p["pheromone.evaporation"][0]) for p in got} == {
        (n, e) for n in (1, 2, 3) for e in (0.001, 0.004)}
    assert sweep.overrides(spec, got[0]) == ["robots.count=1", "pheromone.evaporation=0.001",
                                             "duration_s=20"]


def test_one_at_a_time_varies_each_key_alone_around_the_scenarios_values(tmp_path):
    text = SPEC.split("[parameters]")[0] + '''design = "one-at-a-time"
[parameters]
"robots.count" = [2, 3, 5]
"pheromone.evaporation" = { scale = [0.5, 1, 2] }
'''
    spec = sweep.load_spec(write(tmp_path, text))
    got = sweep.points(spec, "one")
    # the shared point (3 robots, scale 1, from one.toml: 3 robots, evaporation 0.002),
    # then robots 2 and 5 alone, then scales 0.5 and 2 alone
    assert got[0] == {"robots.count": (3, None), "pheromone.evaporation": (0.002, 1)}
    assert [p["robots.count"][0] for p in got] == [3, 2, 5, 3, 3]
    assert [p["pheromone.evaporation"] for p in got[3:]] == [(0.001, 0.5), (0.004, 2)]
    tasks, columns = sweep.plan(spec, tmp_path / "out")
    assert len(tasks) == 5 * 2
    assert [c["varied"] for c in columns.values()] == [
        "none", "robots.count", "robots.count", "pheromone.evaporation",
        "pheromone.evaporation"]


HEAD = {"name": 'name = "bad"', "scenarios": 'scenarios = ["one"]',
        "kinds": 'kinds = ["pheromone"]', "seeds": 'seeds = "0-1"'}


def spec_text(head=None, parameters='"robots.count" = [1, 2]'):
    lines = {**HEAD, **(head or {})}
    return "\n".join(v for v in lines.values() if v) + "\n[parameters]\n" + parameters + "\n"


# (head changes, parameters) -> (the field named, words of the message)
BAD = [
    ({"seeds": 'seed = "0-1"'}, None, "seed", 'did you mean "seeds"'),
    ({"kinds": 'kinds = ["pheromon"]'}, None, "kinds", 'did you mean "pheromone"'),
    ({"scenarios": 'scenarios = ["onee"]'}, None, "scenarios", 'did you mean "one"'),
    ({"name": ""}, None, "name", "missing"),
    (None, '"robots.count" = []', "parameters.robots.count", "empty"),
    (None, '"robots.count" = 3', "parameters.robots.count", "must be a list"),
    (None, '"robots.count" = [0, 2]', "parameters.robots.count", ">= 1"),
    (None, '"robots.count" = [2, 5000]', "parameters.robots.count", "do not fit"),
    (None, '"pheromone.evaporaton" = [0.1]', "parameters.pheromone.evaporaton",
     'did you mean "evaporation"'),
    (None, '"behaviour.follower_mode" = { scale = [2] }',
     "parameters.behaviour.follower_mode", "scale needs a number"),
    (None, "", "parameters", "the grid is empty"),
]


@pytest.mark.parametrize("head, parameters, field, words", BAD)
def test_a_bad_spec_is_one_line_naming_file_and_key_and_nothing_runs(
        tmp_path, capsys, head, parameters, field, words):
    text = spec_text(head) if parameters is None else spec_text(head, parameters)
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["sweep", path, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"taiphero: error: {path}: {field}: "), err
    assert words in err[0]
    assert not out.exists()


def test_an_empty_grid_is_refused(tmp_path):
    with pytest.raises(InputError, match="the grid is empty") as e:
        sweep.load_spec(write(tmp_path, SPEC.split("[parameters]")[0] + "[parameters]\n"))
    assert e.value.field == "parameters"


def test_built_in_studies_are_listed_and_valid(capsys):
    assert main(["sweep", "--list"]) == 0
    listed = capsys.readouterr().out
    assert "swarm-size" in listed and "sensitivity" in listed
    size = sweep.load_spec("swarm-size")
    assert size.axes[0].values == (1, 2, 3, 5, 8, 13, 21) and len(size.seeds) == 16
    assert set(size.scenarios) == {"one", "two"} and set(size.kinds) == {"pheromone", "baseline"}
    sens = sweep.load_spec("sensitivity")
    assert sens.design == "one-at-a-time" and len(sens.axes) == 5
    # twice the diffusion would be unstable at the default update period
    assert all(a.scaled and a.values == ((0.5, 1, 1.5) if a.key == "pheromone.diffusion"
                                         else (0.5, 1, 2)) for a in sens.axes)
    assert len(sweep.points(sens, "two")) == 1 + 5 * 2
    # the calibrations: one scenario each, on seeds no reproduction or held-out range uses
    reproduced = set(range(31)) | set(range(100, 131)) | set(range(300, 331))
    for name, scenario, key in (("calibrate-walk", "one", "behaviour.levy_min_step_m"),
                                ("calibrate-resource-one", "one", "resources.R.radius"),
                                ("calibrate-trail", "one", "pheromone.update_period_s"),
                                ("calibrate-trail-three", "three",
                                 "pheromone.update_period_s"),
                                ("calibrate-resource-a", "three", "resources.A.x")):
        assert name in listed
        cal = sweep.load_spec(name)
        assert cal.scenarios == (scenario,) and [a.key for a in cal.axes] == [key]
        assert len(cal.seeds) >= 16 and not set(cal.seeds) & reproduced


class _Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, SPEC)
    out = tmp / "out"
    assert main(["sweep", path, "--out", str(out), "--no-progress", "--jobs", "1"]) == 0
    return path, out


@pytest.mark.slow
def test_a_two_by_two_sweep_writes_its_table_and_report(swept):
    _, out = swept
    frame = pd.read_csv(out / "summary.csv")
    assert len(frame) == 2 * 2 * 2 and (frame["status"] == "ok").all()
    # the swept columns, named as in the spec, agree with the runs' own records
    for _, row in frame.iterrows():
        assert row["robots"] == row["robots.count"]
        folder = out / "runs" / row["condition"] / str(row["seed"])
        config = json.loads((folder / "config.json").read_text())["scenario"]
        assert config["pheromone"]["evaporation"] == row["pheromone.evaporation"]
        assert config["robots"]["count"] == row["robots.count"]
        assert config["duration_s"] == 20 and row["sim_time_s"] == pytest.approx(20)
    assert sorted(set(zip(frame["robots.count"], frame["pheromone.evaporation"],
                          strict=True))) == [(1, 0.001), (1, 0.004), (2, 0.001), (2, 0.004)]
    page = _Page()
    page.feed((out / "report.html").read_text())
    images = [a for t, a in page.tags if t == "img"]
    # a figure per metric and key
    assert len(images) == 6 * 2 and all(a["src"].startswith("data:image/png;base64,")
                                         for a in images)
    assert (out / "fig_total_collected_robots_count.png").stat().st_size > 1000
    assert "robots.count" in (out / "report.md").read_text()


@pytest.mark.slow
def test_report_writes_a_sweep_folders_own_report_anew(swept, capsys):
    _, out = swept
    (out / "report.md").unlink()
    assert main(["report", str(out)]) == 0
    assert "robots.count" in (out / "report.md").read_text()
    assert not (out / "report" / "report.md").exists()  # not the thesis's report
    assert main(["report", str(out), "--out", str(out / "elsewhere")]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.slow
def test_resume_repeats_nothing_and_refuses_another_sweep(swept, tmp_path, capsys):
    path, out = swept
    folders = sorted((out / "runs").glob("*/*"))
    stamps = {f: (f / "summary.json").stat().st_mtime_ns for f in folders}
    lost = folders[3]
    import shutil

    shutil.rmtree(lost)
    before = pd.read_csv(out / "summary.csv")
    assert main(["sweep", path, "--out", str(out), "--no-progress", "--resume"]) == 0
    after = pd.read_csv(out / "summary.csv")
    for f in folders:
        if f != lost:
            assert (f / "summary.json").stat().st_mtime_ns == stamps[f], f
    assert (lost / "summary.json").is_file()
    keep = [c for c in before.columns if c != "wall_time_s"]
    pd.testing.assert_frame_equal(before[keep], after[keep])
    other = write(tmp_path, SPEC.replace("[1, 2]", "[1, 3]"), "other.toml")
    assert main(["sweep", other, "--out", str(out), "--no-progress", "--resume"]) == 2
    assert "holds another sweep" in capsys.readouterr().err


@pytest.mark.slow
def test_a_dask_run_gives_an_equal_summary(swept, tmp_path):
    path, out = swept
    dask = tmp_path / "dask"
    assert main(["sweep", path, "--out", str(dask), "--no-progress", "--jobs", "2",
                 "--scheduler", "local", "--seeds", "1"]) == 0
    a, b = pd.read_csv(out / "summary.csv"), pd.read_csv(dask / "summary.csv")
    a = a[a["seed"] == 1].reset_index(drop=True)
    keep = [c for c in a.columns if c != "wall_time_s"]
    assert len(b) == 4
    pd.testing.assert_frame_equal(a[keep], b[keep])


def test_the_swarm_size_headline_reads_the_medians():
    # a hand-made table: per-robot rate 1.0, 1.5, 1.2 at 1, 2, 4 robots; totals grow
    # by 100 %, 60 % and then 2 % (stops growing at 4 -> 8)
    from taiphero.reports.sweep import swarm_size

    rows = []
    for n, rate, total in ((1, 1.0, 100), (2, 1.5, 200), (4, 1.2, 320), (8, 0.6, 326)):
        for kind, f in (("pheromone", 1.0), ("baseline", 4.0)):
            rows.append({"scenario": "one", "kind": kind, "robots": n,
                         "total_collected": total * f, "rate_per_robot": rate * f})
    lines = swarm_size(pd.DataFrame(rows))
    assert "pheromone: per-robot rate peaks at 2 robots" in lines[0]
    assert "stops growing (< +5% to the next size) at 4 robots" in lines[0]
    assert lines[2].endswith("1: 25 %, 2: 25 %, 4: 25 %, 8: 25 %.")


def _one_at_a_time_table():
    """A hand-made one-at-a-time table of 16 runs a point: key "a" halves and doubles
    the total (50 / 150 around 100), key "b" leaves it alone; at a x0.5 no run detects
    within its 600 s, which counts as 600 s, not as a missing run."""
    rng = np.random.default_rng(3)
    rows = []
    for varied, scale, total, first in (("none", 1, 100, 300), ("a", 0.5, 50, None),
                                        ("a", 2, 150, 200), ("b", 0.5, 100, 300),
                                        ("b", 2, 100, 300)):
        for seed in range(16):
            rows.append({"scenario": "one", "kind": "pheromone", "varied": varied, "seed": seed,
                         "a scale": scale if varied == "a" else 1,
                         "b scale": scale if varied == "b" else 1,
                         "total_collected": total + rng.normal(0, 10),
                         "time_to_first_detection_s": first and first + rng.normal(0, 5),
                         "collection_rate_after_detection": 0.1, "sim_time_s": 600.0})
    points = {"keys": ["a", "b"], "scaled": ["a", "b"], "design": "one-at-a-time"}
    return pd.DataFrame(rows), points


def test_the_sensitivity_headline_ranks_the_keys_and_tells_noise_apart():
    from taiphero.reports.sweep import sensitivity

    total, first, _ = sensitivity(*_one_at_a_time_table())
    ranked = total.split(": ", 1)[1].split("; ")
    assert ranked[0].startswith("a x0.5 ") and ranked[1].startswith("b x0.5 ")
    assert ranked[0].count("beyond noise") == 2 and "beyond noise" not in ranked[1]
    assert first.split(": ", 1)[1].startswith("a x0.5 600 (")  # censored at the run's length


def test_the_sensitivity_headline_sees_a_value_that_is_best_where_it_is():
    # key "a" at both ends collects half of the shared point: no change from end to
    # end, yet a move of -50 % beyond noise at each
    from taiphero.reports.sweep import sensitivity

    frame, points = _one_at_a_time_table()
    frame.loc[frame["varied"] == "a", "total_collected"] = 50.0
    total = sensitivity(frame, points)[0]
    a = total.split(": ", 1)[1].split("; ")[0]
    assert a.startswith("a x0.5 50 (-50 %") and "x2 50 (-50 %" in a
    assert a.count("beyond noise") == 2


def test_the_sensitivity_overview_puts_every_key_against_its_scale(tmp_path):
    from taiphero.reports.sweep import overview_figure, overview_lines

    frame, points = _one_at_a_time_table()
    lines = overview_lines(frame, points)
    a = lines[("one", "total_collected", "a")]
    assert list(a.index) == [0.5, 1.0, 2.0] and a[1.0] == 100
    assert 40 < a[0.5] < 60 and 140 < a[2.0] < 160
    assert 90 < lines[("one", "total_collected", "b")][2.0] < 110
    assert lines[("one", "time_to_first_detection_s", "a")][0.5] == pytest.approx(
        100 * 600 / frame[frame["varied"] == "none"]["time_to_first_detection_s"].median())
    assert overview_figure(frame, points, tmp_path / "o.png").stat().st_size > 1000
    assert overview_figure(frame, {**points, "design": "grid"}, tmp_path / "g.png") is None
