"""Batches: worker processes give the same runs, resume skips finished ones."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from taiphero.app.cli import main
from taiphero.core import portable
from taiphero.runs import batch

from .test_sim import SMALL


@pytest.mark.slow
def test_batch_in_two_processes_equals_one_process_and_resumes(tmp_path, capsys):
    """Runs are the same in one process or two, and alone or as the worlds of a batch."""
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    one, two = tmp_path / "one", tmp_path / "two"
    args = [str(spec), "--baseline", "--runs", "2", "--duration", "20", "--no-progress"]
    assert main(["batch", *args, "--jobs", "1", "--out", str(one)]) == 0  # 2 worlds a sim
    # two processes, each run alone in its simulation
    assert main(["batch", *args, "--jobs", "2", "--worlds", "1", "--out", str(two)]) == 0
    a = pd.read_csv(one / "summary.csv").drop(columns="wall_time_s")
    pd.testing.assert_frame_equal(a, pd.read_csv(two / "summary.csv").drop(columns="wall_time_s"))
    # each batch prints its results digest: the same runs, the same digest
    printed = [line.rsplit(" ", 1)[-1] for line in capsys.readouterr().out.splitlines()
               if line.startswith("results digest")]
    assert printed == [batch.results_digest(one / "summary.csv")] * 2
    assert len(a) == 4 and set(a.condition) == {"small-pheromone", "small-baseline"}
    assert a.deliveries.sum() > 0  # the runs did something worth comparing
    for run in one.glob("runs/*/*"):
        twin = two / run.relative_to(one)
        for name in ("trajectory.csv", "events.csv"):
            assert (run / name).read_text() == (twin / name).read_text()
    worlds = [json.loads((out / "runs/small-baseline/0/config.json").read_text())[
        "batch_worlds"] for out in (one, two)]
    assert worlds == [2, 1]
    # resume: nothing left to do, nothing rewritten
    before = {p: p.stat().st_mtime_ns for p in one.glob("runs/*/*/summary.json")}
    assert main(["batch", *args, "--jobs", "1", "--out", str(one), "--resume"]) == 0
    assert {p: p.stat().st_mtime_ns for p in one.glob("runs/*/*/summary.json")} == before
    # a lost run folder is run again, and summary.csv follows the folders
    lost = one / "runs" / "small-pheromone" / "1"
    for f in lost.iterdir():
        f.unlink()
    lost.rmdir()
    assert len(batch.write_summary(one)) == 3
    assert main(["batch", *args, "--jobs", "1", "--out", str(one), "--resume"]) == 0
    again = pd.read_csv(one / "summary.csv").drop(columns="wall_time_s")
    pd.testing.assert_frame_equal(again, a)
    s = json.loads((one / "runs" / "small-baseline" / "0" / "summary.json").read_text())
    assert s["baseline"] is True and s["seed"] == 0


def test_groups_leave_no_worker_idle_and_keep_each_condition_together(tmp_path):
    """A condition's runs go `worlds` at a time; with several workers a group is halved
    while that shortens the batch: fewer groups than workers are split until each
    worker has one (where runs allow), never further than that helps, and a group
    never mixes conditions or reorders runs."""
    one = batch.plan(["one"], 31, tmp_path)  # 1800 s a run
    two = batch.plan(["two"], 31, tmp_path, baseline=True, pheromone=False)  # 2400 s

    def sizes(work):
        for g in work:
            assert len({(t.scenario, t.baseline) for t in g}) == 1
        return [len(g) for g in work]

    assert sizes(batch.groups(one, 32)) == [31]
    assert sizes(batch.groups(one, 32, workers=2)) == [16, 15]
    assert sizes(batch.groups(one, 32, workers=4)) == [8, 8, 8, 7]
    # 10, 10, 10, 1 would end with one worker alone on a group of 10: one is halved
    assert sizes(batch.groups(one, 10, workers=2)) == [5, 5, 10, 10, 1]
    assert sizes(batch.groups(one + two, 32, workers=2)) == [31, 31]
    # three workers: the longer runs (two's) are halved first
    assert sizes(batch.groups(one + two, 32, workers=3)) == [31, 16, 15]
    assert sizes(batch.groups(one[:2], 32, workers=4)) == [1, 1]  # no run to split
    assert batch.groups([], 32, workers=2) == []  # a resumed batch with nothing left
    tasks = one + two
    assert [t for g in batch.groups(tasks, 32, workers=5) for t in g] == tasks


def test_makespan_hands_the_longest_group_to_the_first_free_worker():
    def group(scenario, n):
        return [batch.Task(scenario, (), False, seed, "") for seed in range(n)]

    # 10-s runs of 1 robot: 4, 2 and 2 worlds, each simulation 7.5 robots dearer:
    # 115 on one worker, then 95 and 95 on the other
    one = {("a", ()): (10.0, 1)}
    assert batch.makespan([group("a", 4), group("a", 2), group("a", 2)], one, 2) == 190.0
    assert batch.makespan([group("a", 2), group("a", 4), group("a", 2)], one, 1) == \
        8 * 10.0 + 3 * 75.0
    # robot-seconds order the groups: 2 worlds of 5 robots before 4 of 2, then 3 of 1
    shape = {("a", ()): (10.0, 5), ("b", ()): (10.0, 2), ("c", ()): (20.0, 1)}
    work = [group("c", 3), group("b", 4), group("a", 2)]
    assert batch.longest_first(work, shape) == [work[2], work[1], work[0]]


def test_groups_weigh_a_condition_by_its_robots(tmp_path):
    """Two conditions of 16 runs each on two workers, one of 21 robots a world and one
    of 3: by their worlds they would balance as they are; by their robots the larger
    swarm's runs are halved first, then the small one's to fill the other worker."""
    big = batch.plan(["one"], 16, tmp_path, overrides=["robots.count=21"])
    small = batch.plan(["one"], 16, tmp_path, baseline=True, pheromone=False)
    work = batch.groups(big + small, 32, workers=2)
    assert [(g[0].baseline, len(g)) for g in work] == [(False, 8), (False, 8), (True, 8),
                                                        (True, 8)]


def test_the_thesis_matrix_on_two_workers_ends_with_both_busy(tmp_path):
    """The reproduction's 155 runs in simulations of up to 32 worlds on two local
    processes: as whole conditions, longest first, one process would run alone for
    the last 18 % of the batch (scenario one's baseline, started last); with the
    split, the two end within 3 % of each other (each group's cost counted by its
    world-seconds, as a first-free-worker schedule gives them)."""
    from taiphero.reports.thesis import experiment_matrix

    tasks = [task for name, baseline, duration in experiment_matrix()
             for task in batch.plan([name], 31, tmp_path, baseline=baseline,
                                    pheromone=not baseline,
                                    overrides=[f"duration_s={duration:g}"] if duration else [])]

    def ends(work):  # the two processes' finishing times, in world-seconds
        seconds = sorted((batch.world_seconds(g) for g in work), reverse=True)
        free = [0.0, 0.0]
        for s in seconds:
            free[free.index(min(free))] += s
        return sorted(free)

    whole = [tasks[k:k + 31] for k in range(0, len(tasks), 31)]
    early, late = ends(whole)
    assert late - early > 0.15 * late
    work = batch.groups(tasks, 32, workers=2)
    assert [t for g in work for t in g] == tasks
    early, late = ends(work)
    assert late - early < 0.03 * late
    assert len(work) == 6  # one condition halved, no more


def test_a_batch_hands_its_executor_a_group_per_worker(tmp_path):
    class Recorder:  # an executor of two workers that only records what it is given
        jobs = 2

        def run(self, work, done, progress=None):
            self.work = work

    ex = Recorder()
    batch.run_batch(batch.plan(["one"], 5, tmp_path), tmp_path, executor=ex)
    assert [[t.seed for t in g] for g in ex.work] == [[0, 1, 2], [3, 4]]


def test_results_digest_leaves_out_wall_times_and_is_the_readmes(tmp_path):
    """Two machines' summaries of the same runs differ only in wall time: one digest.
    Any other column changes it. The README's one-line command gives the same digest
    (its tables are checked by it)."""
    runs = pd.DataFrame({"condition": ["one-pheromone"] * 2, "seed": [0, 1],
                         "total_collected": [1200.0, 900.0], "wall_time_s": [61.2, 58.9]})
    paths = {}
    for name, frame in {"here": runs, "slower": runs.assign(wall_time_s=[97.0, 88.4]),
                        "other": runs.assign(total_collected=[1200.0, 905.0])}.items():
        paths[name] = tmp_path / f"{name}.csv"
        frame.to_csv(paths[name], index=False)
    digest = {name: batch.results_digest(path) for name, path in paths.items()}
    assert digest["here"] == digest["slower"] != digest["other"]
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    command = re.search(r"```sh\n(python -c .*hashlib.*) (\S+summary\.csv)\n```", readme)
    assert command, "the README's digest command is gone"
    python, flag, code = shlex.split(command.group(1))
    assert (python, flag) == ("python", "-c")
    done = subprocess.run([sys.executable, "-c", code, str(paths["here"])],
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip() == digest["here"]


def test_reproduction_tables_put_ours_next_to_the_thesis():
    from taiphero.reports.tables import reproduction_tables

    frame = pd.DataFrame([
        {"condition": "one-pheromone", "total_collected": 2000.0,
         "time_to_first_detection_s": 300.0, "collection_rate_after_detection": 1.5},
        {"condition": "one-pheromone", "total_collected": 1000.0,
         "time_to_first_detection_s": 500.0, "collection_rate_after_detection": 0.5},
        {"condition": "one-baseline", "total_collected": 8000.0,
         "time_to_first_detection_s": 40.0, "collection_rate_after_detection": 4.0},
    ])
    tables = reproduction_tables(frame)
    row = tables["4.1 total collected"][0]
    assert row["scenario"] == "one" and row["total"] == 1500.0 and row["baseline"] == 8000.0
    assert row["% of baseline"] == 1500.0 / 80.0 and row["thesis total"] == 1900.0
    assert tables["4.2 time until a resource is detected"][0]["% of experiment"] == \
        400.0 / 18.0
    assert tables["4.3 collection rate after detection"][0]["rate (q/s)"] == 1.0
    assert tables["4.1 total collected"][1]["runs"] == 0  # scenario two: no runs yet


@pytest.mark.slow
def test_a_failing_run_is_recorded_and_the_batch_goes_on(tmp_path, monkeypatch, capsys):
    from taiphero.foraging import sim as sim_module

    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    out = tmp_path / "b"
    args = ["batch", str(spec), "--runs", "3", "--duration", "5", "--worlds", "1",
            "--no-progress", "--out", str(out)]
    run = sim_module.ForagingSim.run

    def failing(self, *a, **k):
        if self.seeds[0] == 1:
            raise RuntimeError("boom")
        return run(self, *a, **k)

    monkeypatch.setattr(sim_module.ForagingSim, "run", failing)
    assert main(args) == 1
    frame = pd.read_csv(out / "summary.csv")
    assert list(frame.status) == ["ok", "error", "ok"]
    assert frame.error[1] == "RuntimeError: boom"
    assert "small-pheromone seed 1 failed: RuntimeError: boom" in capsys.readouterr().err
    monkeypatch.setattr(sim_module.ForagingSim, "run", run)
    assert main([*args, "--resume"]) == 0  # only the failed run again
    frame = pd.read_csv(out / "summary.csv")
    assert list(frame.status) == ["ok"] * 3 and not (out / "runs/small-pheromone/1/error.json"
                                                     ).exists()


# `taiphero batch` whose writer stalls inside the temporary folder of one run, after its
# summary.json and before its config.json, and says so in a marker file: the moment to kill
STALLING_BATCH = """
import os, sys, time
from pathlib import Path
from taiphero.runs import record
marker, seed = Path(os.environ["STALL_MARKER"]), os.environ["STALL_SEED"]
save = record.save_ros_map
def stalling(robot_map, path):
    save(robot_map, path)
    if Path(path).parent.name.startswith("." + seed + "."):
        marker.write_text(str(path))
        time.sleep(3600)
record.save_ros_map = stalling
from taiphero.app.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:  # a zombie no one reaps (PID 1 of a container may not) is gone too
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not __import__("os").path.isdir("/proc/self"), reason="needs /proc")
def test_the_workers_end_with_a_killed_batch(tmp_path):
    """SIGKILL the batch process alone (not its group): its worker processes notice
    within seconds and end, instead of simulating on and writing run folders."""
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    proc = subprocess.Popen([sys.executable, "-m", "taiphero.app.cli", "batch", str(spec),
                             "--runs", "2", "--jobs", "2", "--worlds", "1", "--duration", "600",
                             "--no-progress", "--out", str(tmp_path / "b")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(_children(proc.pid)) < 2:  # the two workers (and the resource tracker)
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
        time.sleep(2.0)  # the workers are up and simulating
        workers = _children(proc.pid)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 15
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in workers if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, "worker processes outlived the batch"
    assert not list((tmp_path / "b" / "runs").glob("*/[0-9]*"))  # none finished a run


@pytest.mark.slow
def test_a_killed_batch_resumes_to_every_run_exactly_once(tmp_path):
    import contextlib
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    out, marker = tmp_path / "b", tmp_path / "stalled"
    args = ["batch", str(spec), "--runs", "4", "--duration", "15", "--worlds", "1",
            "--no-progress", "--out", str(out)]
    # under the environment the `taiphero` command of the resume below re-executes in
    env = {**portable.environment(), "STALL_MARKER": str(marker), "STALL_SEED": "2"}
    log = tmp_path / "stderr.txt"
    with open(log, "wb") as err:
        proc = subprocess.Popen([sys.executable, "-c", STALLING_BATCH, *args], env=env,
                                start_new_session=True, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 600
        while not marker.exists():
            assert proc.poll() is None, log.read_text()[-2000:]
            assert time.monotonic() < deadline, "the batch never reached run 2's writing"
            time.sleep(0.05)
    finally:
        with contextlib.suppress(ProcessLookupError):  # gone already: the assert says why
            os.killpg(proc.pid, signal.SIGKILL)  # in the middle of writing run 2's folder
        proc.wait()
    # killed with runs 0 and 1 whole, run 2 half-written under a temporary name
    runs = out / "runs" / "small-pheromone"
    assert sorted(p.name for p in runs.iterdir() if not p.name.startswith(".")) == ["0", "1"]
    (partial,) = [p for p in runs.iterdir() if p.name.startswith(".2.")]
    assert (partial / "summary.json").is_file() and not (partial / "config.json").exists()
    stalled = json.loads((partial / "summary.json").read_text())
    stalled_trajectory = (partial / "trajectory.csv").read_bytes()
    assert sorted(pd.read_csv(out / "summary.csv").seed) == [0, 1]
    mtimes = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/[01]/*")}
    cmd = [sys.executable, "-m", "taiphero.app.cli", *args, "--resume"]
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    folders = sorted(p.name for p in runs.iterdir())
    assert folders == ["0", "1", "2", "3"]  # every run exactly once, no temporary leftovers
    assert not list(out.rglob(".*"))
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes  # finished runs untouched
    frame = pd.read_csv(out / "summary.csv")
    assert sorted(frame.seed) == [0, 1, 2, 3] and (frame.status == "ok").all()
    for seed in range(4):
        s = json.loads((runs / str(seed) / "summary.json").read_text())
        row = frame[frame.seed == seed].iloc[0]
        assert row.total_collected == s["total_collected"] and s["sim_time_s"] == 15.0
        assert (runs / str(seed) / "config.json").is_file()
    # run 2 was run again whole, and came out as the killed process had it
    again = json.loads((runs / "2" / "summary.json").read_text())
    stalled.pop("wall_time_s"), again.pop("wall_time_s")
    assert again == stalled
    assert (runs / "2" / "trajectory.csv").read_bytes() == stalled_trajectory


@pytest.mark.slow
def test_the_order_of_runs_does_not_change_them(tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    forward, backward = tmp_path / "f", tmp_path / "b"
    tasks = batch.plan([str(spec)], 3, forward, overrides=["duration_s=6"])
    batch.run_batch(tasks, forward, worlds=2)  # seeds (0, 1) together, then 2
    tasks = batch.plan([str(spec)], 3, backward, overrides=["duration_s=6"])
    batch.run_batch(tasks[::-1], backward, worlds=2)  # (2, 1) together, then 0
    for run in forward.glob("runs/*/*"):
        twin = backward / run.relative_to(forward)
        assert (run / "trajectory.csv").read_bytes() == (twin / "trajectory.csv").read_bytes()
