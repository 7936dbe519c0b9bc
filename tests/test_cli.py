"""The command line: listing, checking, benchmarking, and one-line errors with exit code 2."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from taiphero.app.cli import main
from taiphero.core.maps import load_ros_map

GOOD = """
name = "box"
duration_s = 60
[map]
walls = [[0, 0, 3, 0], [3, 0, 3, 2], [3, 2, 0, 2], [0, 2, 0, 0]]
[home]
x = 0.5
y = 0.5
radius = 0.3
[[resources]]
name = "R"
x = 2.5
y = 1.5
radius = 0.3
quality = 100
"""


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "taiphero", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_scenarios_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("one", "two", "three"):
        assert f"\n{name} " in "\n" + out


def test_check_prints_the_resolved_config_with_overrides(capsys):
    assert main(["check", "one", "--json", "--set", "pheromone.evaporation=0.02",
                 "--set", "robots.count=5"]) == 0
    cfg = json.loads(capsys.readouterr().out)
    assert cfg["pheromone"]["evaporation"] == 0.02 and cfg["robots"]["count"] == 5
    assert cfg["name"] == "one"


def test_check_saves_a_ros_map(tmp_path, capsys):
    target = tmp_path / "one.yaml"
    assert main(["check", "one", "--save-map", str(target)]) == 0
    assert "map 150 x 102 cells" in capsys.readouterr().out
    m = load_ros_map(target)
    assert m.data.shape == (102, 150) and m.frame.resolution == pytest.approx(0.05)
    assert bool(m.is_free_at(0.6, 0.6)) and not bool(m.is_free_at(3.0, 0.0))


@pytest.mark.parametrize("text,expect", [
    (GOOD.replace("radius = 0.3\n[[", "radus = 0.3\n[["),
     'home.radus: unknown key (did you mean "radius"?)'),
    (GOOD.replace("duration_s = 60", "duration_s = -1"), "duration_s"),
    (GOOD.replace("x = 2.5", "x = 9.5"), "resources.0"),
    (GOOD.replace("[map]", "[map\n"), "invalid TOML"),
    (GOOD.replace("walls = [[0, 0, 3, 0], [3, 0, 3, 2], [3, 2, 0, 2], [0, 2, 0, 0]]",
                  'yaml = "missing.yaml"'), "map.yaml"),
])
def test_bad_scenarios_give_one_line_and_exit_2(tmp_path, text, expect):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = run_cli("check", str(path), cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert lines[0].startswith("taiphero: error: ") and expect in lines[0], lines[0]
    assert str(path) in lines[0] or "bad.toml" in lines[0]


def test_bad_map_file_is_named(tmp_path):
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 0.05\n"
                                        "origin: [0, 0, 0]\nnegate: 0\n"
                                        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    (tmp_path / "room.pgm").write_bytes(b"P5\n10 10\n255\n" + b"\xfe" * 30)  # truncated
    (tmp_path / "s.toml").write_text(GOOD.replace(
        "walls = [[0, 0, 3, 0], [3, 0, 3, 2], [3, 2, 0, 2], [0, 2, 0, 0]]", 'yaml = "room.yaml"'))
    out = run_cli("check", "s.toml", cwd=tmp_path)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "room.yaml" in out.stderr and "image" in out.stderr


def test_bad_flags_give_one_line_and_exit_2(tmp_path):
    for args in (["nonsense"], ["check", "one", "--set", "pheromone.diffusion=0.9"],
                 ["check", "onee"], ["bench", "--arch", "tpu"], ["bench", "--worlds", "0"]):
        out = run_cli(*args, cwd=tmp_path)
        assert out.returncode == 2, (args, out.stderr)
        assert len(out.stderr.strip().splitlines()) == 1, (args, out.stderr)
        assert "Traceback" not in out.stderr


@pytest.mark.parametrize("args, fragment", [
    (["batch", "one", "--seeds", "5-3"], "empty"),
    (["batch", "one", "--seeds", "a-b"], "range like 100-130"),
    (["batch", "one", "--seeds", "1,,2"], "range like 100-130"),
    (["batch", "one", "--seeds", "-4"], "range like 100-130"),
    (["reproduce", "--seeds", "0-3", "--runs", "4"], "not both"),
])
def test_bad_seeds_give_one_line_and_exit_2(tmp_path, args, fragment):
    out = run_cli(*args, "--out", str(tmp_path / "b"), "--no-progress", cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and fragment in out.stderr, out.stderr
    assert out.stderr.startswith("taiphero: error: --seeds") and not (tmp_path / "b").exists()


def test_seeds_name_the_runs(tmp_path):
    from taiphero.runs.batch import parse_seeds, plan

    assert parse_seeds("100-130") == list(range(100, 131))
    assert parse_seeds("1,5,9") == [1, 5, 9]
    assert parse_seeds("0-2,7,1") == [0, 1, 2, 7]  # each once, in order
    spec = tmp_path / "box.toml"
    spec.write_text(GOOD)
    tasks = plan([str(spec)], [7, 3], tmp_path / "b", baseline=True)
    assert [(t.baseline, t.seed) for t in tasks] == [(False, 7), (False, 3), (True, 7),
                                                      (True, 3)]
    assert tasks[0].folder.endswith("box-pheromone/7")
    only = plan([str(spec)], 2, tmp_path / "b", baseline=True, pheromone=False)
    assert [(t.baseline, t.seed) for t in only] == [(True, 0), (True, 1)]


def test_reproduce_plans_the_thesis_matrix(tmp_path, monkeypatch):
    """Scenarios one and two with their baselines and three, on the seeds asked for;
    two's baseline runs for three's 3000 s (the thesis cuts it to 2400 s for two)."""
    from taiphero.app import cli, commands
    from taiphero.core.config import load_scenario

    planned = []

    def fake_batch(tasks, out, jobs, resume, no_progress, worlds):
        planned.extend(tasks)
        raise SystemExit(0)  # nothing to simulate here

    monkeypatch.setattr(commands, "_batch", fake_batch)
    with pytest.raises(SystemExit):
        cli.main(["reproduce", "--seeds", "100-102", "--out", str(tmp_path / "r")])
    by = {}
    for t in planned:
        sc = load_scenario(t.scenario, t.overrides)
        by.setdefault((sc.name, t.baseline), []).append((t.seed, sc.duration_s))
    assert set(by) == {("one", False), ("one", True), ("two", False), ("two", True),
                       ("three", False)}
    assert by[("two", True)] == [(100, 3000.0), (101, 3000.0), (102, 3000.0)]
    assert by[("two", False)] == [(100, 2400.0), (101, 2400.0), (102, 2400.0)]
    assert by[("one", True)] == [(100, 1800.0), (101, 1800.0), (102, 1800.0)]
    assert [s for s, _ in by[("three", False)]] == [100, 101, 102]


@pytest.mark.slow
def test_bench_quick_writes_json_records(tmp_path, capsys):
    target = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--parts", "kernels,profile", "--no-progress", "--json",
                 str(target)]) == 0
    records = json.loads(target.read_text())
    assert records and all({"name", "impl", "value", "unit"} <= set(r) for r in records)
    names = {(r["name"], r["impl"]) for r in records}
    for impl in ("taichi", "cv2", "scipy", "numpy"):
        assert ("stencil 120x200", impl) in names
    assert ("raycast 30 robots", "taichi") in names and ("sector sums 3 robots", "taichi") in names
    # Taichi's own copies can be none in a window without a pheromone update, and a kernel
    # of a few launches of little work can time at 0 (the pheromone's _accumulate_boxes
    # did on a loaded machine): both are checked with the profile below
    rated = [r for r in records if not r["impl"].startswith(("Taichi's own", "kernel "))]
    assert all(r["value"] > 0 for r in rated), [(r["name"], r["impl"]) for r in rated
                                                 if not r["value"] > 0]
    assert "| stencil 120x200" in capsys.readouterr().out
    # the compiled planner is benchmarked beside the Python one
    assert {("D* Lite first plan, scenario two", i) for i in ("python", "taichi")} <= names
    # the profile: each kernel's time per robot-second, by Taichi's profiler
    from taiphero.app.bench import kernel_names

    profile = [r for r in records if r["name"].startswith("profile scenario one")]
    parts = {r["impl"]: r for r in profile if r["unit"] == "us per robot-s"}
    assert {"kernel weigh", "kernel _scan", "kernel inflate_boxes", "all kernels"} <= set(parts)
    kernels = {k.removeprefix("kernel "): r for k, r in parts.items() if k.startswith("kernel ")}
    assert set(kernels) <= set(kernel_names())  # real kernels of taiphero.kernels
    assert all(r["launches"] > 0 and r["value"] >= 0 for r in kernels.values())
    assert all(kernels[k]["value"] > 0 for k in ("weigh", "_scan", "inflate_boxes"))
    own = parts["Taichi's own kernels (copies, fills)"]["value"]
    assert own >= -1e-6  # no launch counted twice (the profiler matches name prefixes)
    # the kernels ran inside the wall time, on one thread: less than all of it
    assert 0 < parts["all kernels"]["share_pct"] < 100
    rest = next(r for k, r in parts.items() if k.startswith("the rest"))
    assert rest["value"] > 0
    # (the simulation's own phase timing is checked against injected sleeps in
    # tests/test_sim.py::test_each_phase_is_timed_apart)


def test_bench_simulation_reports_the_rate_and_the_phases(monkeypatch):
    """The simulation part (left out of the quick bench above, to keep the suite
    short): one world of scenario one for 0.5 s after a 1 s warm-up, and the per-core
    headline, here 2 worlds in a process of one thread."""
    from taiphero.app import bench

    monkeypatch.setattr(bench, "WARMUP_S", 1.0)
    records = bench.bench_simulation(0.5, [1], lambda what: None, per_core_worlds=2)
    core = [r for r in records if r["name"].endswith("2 worlds on one thread")]
    assert {r["impl"] for r in core} >= {"robot-seconds per second", "sense share"}
    rate = next(r for r in core if r["impl"] == "robot-seconds per second")
    assert rate["value"] > 0 and rate["worlds"] == 2 and rate["sim_s"] == 0.5
    start = {r["impl"].split(" simulation")[0]: r for r in core if r["unit"] == "s"}
    assert set(start) == {"start-up of the first", "start-up of the next"}
    assert all(r["value"] > 0 for r in start.values())
    records = [r for r in records if r not in core]
    assert {r["name"] for r in records} == {"simulation scenario one, 3 robots, 1 world in "
                                            "one process"}  # each size named apart
    by = {r["impl"]: r for r in records}
    rate, factor = by["robot-seconds per second"], by["real-time factor per world"]
    assert rate["value"] > 0 and rate["worlds"] == 1 and rate["robots"] == 3
    assert rate["value"] == pytest.approx(3 * factor["value"])
    shares = [r["value"] for r in records if r["impl"].endswith(" share")]
    assert len(shares) == len(bench.PHASES) and sum(shares) == pytest.approx(100.0)


def test_bench_compare_puts_each_figure_beside_the_earlier_one(tmp_path, monkeypatch, capsys):
    """--compare FILE: each figure beside the same (name, impl, unit) of an earlier
    --json file, with now / before; a figure the earlier file lacks stands alone."""
    from taiphero.app import bench

    def rec(name, impl, value, unit):
        return {"name": name, "impl": impl, "value": value, "unit": unit}

    earlier = [rec("simulation one", "robot-seconds per second", 200.0, "robot-s/s"),
               rec("amcl update 3 robots", "taichi", 4.0, "ms"),
               rec("simulation one", "robot-seconds per second", 9.0, "x")]  # another unit
    now = [rec("simulation one", "robot-seconds per second", 300.0, "robot-s/s"),
           rec("amcl update 3 robots", "taichi", 5.0, "ms"),
           rec("stencil 120x200", "taichi", 7.0, "GB/s")]
    (tmp_path / "before.json").write_text(json.dumps(earlier))
    asked = {}

    def measure(**kw):
        asked.update(kw)
        return [dict(r) for r in now]

    monkeypatch.setattr(bench, "run", measure)
    assert main(["bench", "--compare", str(tmp_path / "before.json"), "--json",
                 str(tmp_path / "after.json"), "--parts", "simulation", "--worlds", "4,8"]) == 0
    assert asked["parts"] == ["simulation"] and asked["worlds"] == [4, 8]
    rows = {r["name"]: r for r in json.loads((tmp_path / "after.json").read_text())}
    assert (rows["simulation one"]["before"], rows["simulation one"]["x before"]) == (200.0, 1.5)
    assert (rows["amcl update 3 robots"]["before"],
            rows["amcl update 3 robots"]["x before"]) == (4.0, 1.25)
    assert "before" not in rows["stencil 120x200"]
    header = capsys.readouterr().out.splitlines()[0]
    assert [c.strip() for c in header.strip("|").split("|")] == [
        "name", "impl", "value", "before", "x before", "unit"]


@pytest.mark.parametrize("text, fragment", [
    ("{", "not a bench record file"), ('{"name": "x"}', "a JSON list"),
    ('[{"name": "x", "impl": "y", "unit": "s"}]', 'record 0: no "value"'),
    ('[{"name": "x", "impl": "y", "unit": "s", "value": "fast"}]', "record 0.value"),
])
def test_bench_compare_refuses_a_bad_file_before_measuring(tmp_path, monkeypatch, capsys,
                                                            text, fragment):
    from taiphero.app import bench

    def never(**kw):
        raise AssertionError("measured before the file to compare with was read")

    monkeypatch.setattr(bench, "run", never)
    path = tmp_path / "before.json"
    path.write_text(text)
    assert main(["bench", "--compare", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and fragment in err[0], err
    assert main(["bench", "--compare", str(tmp_path / "missing.json")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_skips_a_swarm_too_large_for_memory(shared_maps_dir, monkeypatch, caplog):
    from taiphero.app import bench
    from taiphero.foraging import sim as sim_module

    monkeypatch.setattr(sim_module, "_available_memory", lambda: 2 ** 30)  # 1 GiB
    monkeypatch.setattr(bench, "WARMUP_S", 1.0)
    records = bench.bench_swarm([10, 1000], 0.5, lambda what: None, str(shared_maps_dir))
    assert {r["robots"] for r in records if "robots" in r} == {10}
    assert "1000 robots skipped" in caplog.text and "robots.count" not in caplog.text
    # each size in a process of its own: its memory per robot, from that process's peak
    memory = next(r for r in records if r["impl"] == "memory per robot")
    assert memory["unit"] == "MiB" and 0 < memory["value"] * 10 < memory["peak_mib"]


@pytest.mark.slow
def test_drive_reports_every_goal(tmp_path, capsys):
    import pandas as pd

    target = tmp_path / "goals.csv"
    assert main(["drive", "one", "--robots", "2", "--goals", "2", "--seed", "3",
                 "--no-progress", "--localization", "ground_truth", "--out", str(target)]) == 0
    assert "4 of 4 goals reached" in capsys.readouterr().out
    rows = pd.read_csv(target)
    assert len(rows) == 4 and set(rows["status"]) == {"succeeded"}
    assert (rows["final_error_m"] <= 0.05).all() and sorted(rows["robot"].unique()) == [0, 1]
    assert (rows["estimate_error_m"] == 0).all()
    # the scenario's default, amcl: arrival by the estimate, true error of centimetres
    assert main(["drive", "one", "--robots", "2", "--goals", "2", "--seed", "3",
                 "--no-progress", "--out", str(target)]) == 0
    rows = pd.read_csv(target)
    assert set(rows["status"]) == {"succeeded"} and (rows["final_error_m"] < 0.2).all()
    assert (rows["estimate_error_m"] > 0).all()


@pytest.mark.slow
def test_map_records_a_ros_map_and_robots_can_use_one(tmp_path, capsys):
    target = tmp_path / "maps" / "one.yaml"
    assert main(["map", "one", "--out", str(target), "--seed", "1"]) == 0
    assert "agree with the true map" in capsys.readouterr().out
    recorded = load_ros_map(target)
    assert recorded.data.shape == (102, 150) and bool(recorded.is_free_at(0.6, 0.6))
    assert main(["drive", "one", "--robots", "1", "--goals", "2", "--no-progress",
                 "--localization", "amcl", "--set", "localization.recorded_map=true"]) == 0
    assert "2 of 2 goals reached" in capsys.readouterr().out


def test_the_bench_finds_the_shared_maps_beside_the_repository(shared_maps_dir, monkeypatch):
    """Without TAIPHERO_SHARED_MAPS the bench's real-map cases (the depot swarm, the
    warehouse stencil) read ../shared/maps beside the repository, as the tests do."""
    from taiphero.app.bench_kernels import shared_maps_dir as bench_maps_dir

    monkeypatch.delenv("TAIPHERO_SHARED_MAPS", raising=False)
    monkeypatch.chdir("/")
    assert Path(bench_maps_dir()).resolve() == shared_maps_dir.resolve()
