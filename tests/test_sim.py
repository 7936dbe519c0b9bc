"""Whole foraging runs, judged by their invariants, and the run folder."""

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from taiphero import scenarios
from taiphero.app.cli import main
from taiphero.core.config import load_scenario
from taiphero.core.maps import load_ros_map
from taiphero.foraging.sim import ForagingSim
from taiphero.world import walls

SMALL = """
name = "small"
duration_s = 150
[map]
walls = [[0, 0, 3.2, 0], [3.2, 0, 3.2, 2.2], [3.2, 2.2, 0.6, 2.2], [0.6, 2.2, 0, 1.6],
         [0, 1.6, 0, 0]]
[home]
x = 0.5
y = 0.5
radius = 0.3
[[resources]]
name = "R"
x = 2.3
y = 1.3
radius = 0.6
quality = 100
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("sc") / "small.toml"
    path.write_text(SMALL)
    return str(path)


# The invariants below are the thesis's rules, checked on what the run recorded and on
# the inputs of its decisions, with the geometry and qualities read from the scenario
# file itself (not from the simulator's config or its events' fields).
MAX_V = 0.22  # m/s: the Burger's top speed
SAMPLE_V = 0.25  # m/s: the most a robot moved between 1 Hz samples (pushes included)
# true pose vs the estimate the robots act on: amcl strays by up to about half a metre
# in the small room (measured: 0.56 m); the checks on true positions allow that much
LOCALIZATION_SLACK_M = 0.6


def scenario_facts(spec) -> tuple[tuple, dict]:
    """Home (x, y, radius) and the resources {name: (x, y, radius, quality)} of a
    scenario file."""
    with open(spec, "rb") as f:
        data = tomllib.load(f)
    h = data["home"]
    return (h["x"], h["y"], h["radius"]), {r["name"]: (r["x"], r["y"], r["radius"],
                                                      r["quality"])
                                          for r in data["resources"]}


XY_GOAL_TOLERANCE = 0.05  # m: dwa_local_planner_params_burger's xy_goal_tolerance


def home_reached(spec) -> str:
    """How a robot of the scenario file knows it is home: "goal" (the default: move_base
    reached the drive-home goal) or "disc"."""
    with open(spec, "rb") as f:
        return tomllib.load(f).get("behaviour", {}).get("home_reached", "goal")


class Watch:
    """The input of every decision in world 0, taken by wrapping the simulation's
    decide: t, true and estimated poses (n, 3), and each robot's state before it."""

    def __init__(self, sim):
        self.rows = []
        decide = sim.decide

        def watched(poses, est):
            self.rows.append((round(sim.t, 3), poses[0].copy(), est[0].copy(),
                              [state.value for state in sim.world_states[0]]))
            return decide(poses, est)

        sim.decide = watched

    def arrays(self):
        t, true, est, before = zip(*self.rows, strict=True)
        return np.array(t), np.array(true), np.array(est), np.array(before)


def watched_run(scenario, spec, duration=None, **kw):
    sim = ForagingSim(load_scenario(scenario, kw.pop("overrides", [])), **kw)
    watch = Watch(sim)
    sim.run(duration)
    sim.watch, sim.spec = watch, spec
    return sim


def _inside(xy, place) -> np.ndarray:
    return np.hypot(xy[..., 0] - place[0], xy[..., 1] - place[1]) <= place[2] + 1e-9


def check_invariants(sim):
    """Invariants of a watched run (watched_run) in world 0."""
    home, resources = scenario_facts(sim.spec)
    ev = sim.recorders[0].events_frame()
    s = sim.summary(0)
    traj = sim.recorders[0].trajectory_frame().sort_values(["robot", "t"], kind="stable")
    poses = traj[["x", "y", "theta"]].to_numpy()
    assert not walls.penetrates_wall(sim.map, poses).any()
    ix, iy = sim.map.frame.cell_of(traj.x.to_numpy(), traj.y.to_numpy())
    assert not sim.map.occupied_mask()[iy, ix].any()

    # the watched decisions saw the poses the trajectory recorded
    t, true, est, before = sim.watch.arrays()
    step = {v: k for k, v in enumerate(t)}
    seen = traj[traj.t.round(3).isin(list(step))]
    k = seen.t.round(3).map(step).to_numpy()
    np.testing.assert_allclose(true[k, seen.robot.to_numpy(), :2], seen[["x", "y"]], atol=1e-9)

    # pick-ups and deliveries: exactly when a robot's estimate enters a resource while
    # not carrying (the baseline: its resource of the highest quality), and home while
    # carrying
    names = list(resources)
    if sim.baseline:
        names = [max(names, key=lambda n: resources[n][3])]
    free = np.isin(before, ["to_resource"] if sim.baseline else ["random_walk",
                                                                  "follow_pheromone"])
    in_res = np.zeros(before.shape, bool)
    for name in names:
        in_res |= _inside(est, resources[name])
    want_found = {(t[k], i) for k, i in zip(*np.nonzero(free & in_res), strict=True)}
    carrying = before == "drive_home"
    if home_reached(sim.spec) == "goal":
        # move_base reports the goal reached when, at the last control step, the
        # estimate lay within its xy_goal_tolerance of home's centre; a robot that
        # enters the disc without that is not home
        near = np.zeros(before.shape, bool)
        near[1:] = _inside(est[:-1], (home[0], home[1], XY_GOAL_TOLERANCE))
        arrived = carrying & near
    else:
        arrived = carrying & _inside(est, home)
    want_delivered = {(t[k], i) for k, i in zip(*np.nonzero(arrived), strict=True)}
    got = {kind: {(round(e.t, 3), e.robot) for e in ev[ev.event == kind].itertuples()}
           for kind in ("resource_found", "delivered")}
    assert got["resource_found"] == want_found
    assert got["delivered"] == want_delivered
    first = min(v for v, _ in want_found) if want_found else None
    assert s["time_to_first_detection_s"] == first
    for e in ev[ev.event == "resource_found"].itertuples():
        assert _inside(est[step[round(e.t, 3)], e.robot, :2], resources[e.resource])

    # each robot alternates pick-up, delivery, pick-up, ...; a delivery is of the
    # resource picked up
    picks = ev[ev.event.isin(["resource_found", "delivered"])]
    for i in range(sim.n):
        mine = picks[picks.robot == i]
        kinds = mine.event.tolist()
        assert kinds == ["resource_found", "delivered"] * (len(kinds) // 2) + \
            ["resource_found"] * (len(kinds) % 2), (i, kinds)
        found, delivered = mine.resource.tolist()[::2], mine.resource.tolist()[1::2]
        assert delivered == found[:len(delivered)]

    # ... and the truth was there too: the true position at the event's time, bounded
    # from the 1 Hz samples around it, lies within the place, up to amcl's error
    for e in picks.itertuples():
        place = home if e.event == "delivered" else resources[e.resource]
        g = traj[(traj.robot == e.robot) & ((traj.t - e.t).abs() <= 1.0)]
        bound = np.hypot(g.x - place[0], g.y - place[1]) + SAMPLE_V * (g.t - e.t).abs()
        assert bound.min() <= place[2] + LOCALIZATION_SLACK_M, (e, bound.min())

    # the figures, from the 1 Hz states alone: a delivery is a drive-home span that
    # ended, of the resource nearest where the span began, at the file's quality
    collected = dict.fromkeys(resources, 0.0)
    deliveries = 0
    for i, g in traj.groupby("robot"):
        state = g.state.to_numpy()
        home_now = state == "drive_home"
        ends = np.flatnonzero(home_now[:-1] & ~home_now[1:])
        starts = np.flatnonzero(~home_now[:-1] & home_now[1:]) + 1
        assert len(ends) == len(ev[(ev.robot == i) & (ev.event == "delivered")])
        for k in starts[:len(ends)]:
            x, y = g.x.to_numpy()[k], g.y.to_numpy()[k]
            name = min(resources, key=lambda n: math.hypot(x - resources[n][0],
                                                           y - resources[n][1]))
            r = resources[name]
            assert math.hypot(x - r[0], y - r[1]) <= r[2] + LOCALIZATION_SLACK_M + SAMPLE_V
            collected[name] += r[3]
            deliveries += 1
    assert s["deliveries"] == deliveries
    assert s["total_collected"] == pytest.approx(sum(collected.values()))
    assert s["collected_by_resource"] == pytest.approx(collected)

    # no robot finds a resource before it could have driven there in a straight line
    # (home's radius allows for amcl's error; in the small room amcl sometimes strays by
    # 1.5 m in the first second of driving, and then this fails: not with these seeds)
    if first is not None:
        gap = min(math.hypot(r[0] - home[0], r[1] - home[1]) - r[2] - home[2]
                  for r in resources.values())
        assert first >= gap / MAX_V
    return ev, s


@pytest.fixture(scope="module")
def pheromone_run(small):
    return watched_run(small, small, seed=3)


@pytest.mark.slow
def test_pheromone_run_keeps_its_invariants(pheromone_run):
    ev, s = check_invariants(pheromone_run)
    assert s["deliveries"] >= 1  # the robots found the resource and brought it home
    central = pheromone_run.pheromone.central_numpy()[0]
    assert central.max() > 0  # robots laid a trail, and the central node took it
    assert set(ev[ev.event == "state"].state) >= {"random_walk", "drive_home"}


@pytest.mark.slow
def test_latest_merge_is_the_clamped_sum_of_the_local_maps(small):
    sim = ForagingSim(load_scenario(small, ["pheromone.merge=latest"]), seed=3)
    sim.run()
    local = sim.pheromone.local_numpy()[0]
    central = sim.pheromone.central_numpy()[0]
    assert local.max() > 0
    np.testing.assert_array_equal(central, np.minimum(local.sum(axis=0), 100))


@pytest.mark.slow
def test_accumulated_central_map_follows_the_schedule(small):
    """merge "accumulate": deposits reach the central map at the broadcast after them,
    and it evaporates (diffuses) at each update, replayed here with the numpy
    references from the same deposits."""
    from taiphero.kernels import reference as ref

    sc = load_scenario(small, ["pheromone.update_period_s=2", "pheromone.evaporation=0.05"])
    sim = ForagingSim(sc, seed=3)
    pc = sim.scenario.pheromone
    free = sim.pheromone.free.to_numpy()
    laid = []  # the local maps just before each broadcast
    orig_broadcast, orig_evaporate = sim.pheromone.broadcast, sim.pheromone.evaporate

    def broadcast():
        laid.append(("add", sim.pheromone.local_numpy().copy()))
        orig_broadcast()

    def evaporate():
        laid.append(("evaporate", None))
        orig_evaporate()

    sim.pheromone.broadcast, sim.pheromone.evaporate = broadcast, evaporate
    sim.run()
    assert sum(kind == "add" and m.any() for kind, m in laid) >= 2  # trails were laid
    central = np.zeros_like(sim.pheromone.central_numpy())[:, None]
    for kind, maps in laid:
        if kind == "add":
            ref.accumulate(maps, central, pc.integer)
        else:
            central = ref.evaporate_diffuse(central, free, pc.evaporation, pc.diffusion,
                                            pc.update_period_s, pc.integer)
    np.testing.assert_array_equal(sim.pheromone.central_numpy(), central[:, 0])


@pytest.mark.slow
def test_baseline_run_keeps_its_invariants(small):
    sim = watched_run(small, small, 120, seed=4, baseline=True)
    ev, s = check_invariants(sim)
    assert s["deliveries"] >= 3 and s["baseline"] is True
    assert sim.pheromone.local_numpy().max() == 0  # the baseline lays no pheromone


@pytest.mark.slow
def test_with_a_home_disc_robots_are_home_on_entering_it(tmp_path):
    """behaviour.home_reached = "disc": a delivery comes exactly when a carrying
    robot's estimate enters the home disc (check_invariants reads the rule from the
    file), and sooner than move_base's goal would have it."""
    spec = tmp_path / "disc.toml"
    spec.write_text(SMALL + '[behaviour]\nhome_reached = "disc"\n')
    sim = watched_run(str(spec), str(spec), 120, seed=4, baseline=True)
    _, s = check_invariants(sim)
    assert s["deliveries"] >= 3
    t, _, est, _ = sim.watch.arrays()
    step = {v: k for k, v in enumerate(t)}
    home, _ = scenario_facts(str(spec))
    ev = sim.recorders[0].events_frame()
    gaps = [math.hypot(*(est[step[round(e.t, 3)], e.robot, :2] - home[:2]))
            for e in ev[ev.event == "delivered"].itertuples()]
    assert max(gaps) > XY_GOAL_TOLERANCE  # at the disc's rim, not at its centre


@pytest.mark.slow
def test_same_seed_same_run(small, pheromone_run):
    again = ForagingSim(load_scenario(small), seed=3)
    again.run()
    a, b = pheromone_run.summary(0), again.summary(0)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    pd.testing.assert_frame_equal(pheromone_run.recorders[0].trajectory_frame(),
                                  again.recorders[0].trajectory_frame())


@pytest.mark.slow
def test_run_command_writes_the_run_folder(small, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", small, "--seed", "5", "--duration", "40", "--no-progress",
                 "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    names = {p.name for p in out.iterdir()}
    assert names == {"summary.json", "events.csv", "trajectory.csv", "pheromone.npz",
                     "map.yaml", "map.pgm", "config.json"}
    summary = json.loads((out / "summary.json").read_text())
    for key in ("total_collected", "deliveries", "time_to_first_detection_s",
                "collection_rate_after_detection", "collected_by_resource", "sim_time_s",
                "wall_time_s", "robots", "seed", "scenario", "baseline"):
        assert key in summary
    traj = pd.read_csv(out / "trajectory.csv")
    assert list(traj.columns) == ["t", "robot", "x", "y", "theta", "x_est", "y_est",
                                  "theta_est", "state"]
    assert len(traj) == 3 * 41 and traj.t.tolist()[::3] == pytest.approx(list(range(41)))
    events = pd.read_csv(out / "events.csv")
    assert list(events.columns)[:3] == ["t", "robot", "event"]
    snaps = np.load(out / "pheromone.npz")
    assert snaps["maps"].dtype == np.uint8 and snaps["t"].tolist() == [0, 10, 20, 30, 40]
    assert load_ros_map(out / "map.yaml").data.shape == snaps["maps"].shape[1:]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["seed"] == 5 and cfg["scenario"]["name"] == "small" and cfg["versions"]["taichi"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no leftovers


@pytest.mark.slow
def test_skipped_work_leaves_the_run_unchanged(small, pheromone_run, monkeypatch):
    """Costmaps recompute their inflation (one kernel for all robots) only after a scan
    changed their obstacle layer, and only where it changed: doing that work anyway
    (each costmap's whole grid in numpy at every scan) gives the same run. (The
    planner's skipped search toward a goal the costmap blocks is checked in
    test_navigation: such a run has none in its first 60 s.)"""
    from taiphero.engine import drive

    def update_everything(stack, costmaps, box):
        for cm in costmaps:
            cm.update()

    monkeypatch.setattr(drive, "update_stack", update_everything)
    sim = ForagingSim(load_scenario(small), seed=3)
    sim.run(60.0)
    ours = pheromone_run.recorders[0].trajectory_frame()
    pd.testing.assert_frame_equal(sim.recorders[0].trajectory_frame(), ours[ours.t <= 60.0])


def test_a_robot_out_of_the_map_or_a_bad_pheromone_value_is_an_error(small):
    from taiphero.core.errors import SimulationError

    sim = ForagingSim(load_scenario(small), seed=1)
    sim.run(2.0)
    assert sim.summary(0)["status"] == "ok" and sim.summary(0)["stuck_time_s"] >= 0
    sim.drive.physics.set_pose(0, 1, 50.0, 1.0, 0.0)  # tunnelled far out of the 3.2 m room
    with pytest.raises(SimulationError, match="robot 1 left the map at t = 3"):
        sim.run(4.0)  # caught at the next 1 Hz sample
    central = sim.pheromone.central_numpy()
    central[0, 5, 5] = np.nan
    with pytest.raises(SimulationError, match="pheromone out of range"):
        sim._guard_pheromone(sim.t, central)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["one", "two", "three"])
def test_each_builtin_scenario_runs_briefly(name):
    sim = watched_run(name, scenarios.path(name), 30.0, seed=0)
    check_invariants(sim)
    traj = sim.recorders[0].trajectory_frame()
    home = sim.scenario.home
    away = np.hypot(traj.x - home.x, traj.y - home.y).groupby(traj.robot).max()
    assert (away > 0.5).all()  # every robot left home on its random walk
    assert set(traj.state) >= {"random_walk"}


@pytest.mark.slow
def test_the_baseline_of_scenario_one_finds_the_resource_at_once():
    sim = watched_run("one", scenarios.path("one"), 60.0, seed=0, baseline=True)
    check_invariants(sim)
    first = sim.summary(0)["time_to_first_detection_s"]
    assert first is not None and first < 60  # thesis: median 36 s


def test_a_swarm_too_large_for_memory_is_an_input_error(small, tmp_path, capsys,
                                                         monkeypatch):
    """Planners and costmaps that cannot fit are refused up front, naming robots.count."""
    from taiphero.foraging import sim as sim_module

    monkeypatch.setattr(sim_module, "_available_memory", lambda: 1024)
    assert main(["run", small, "--seed", "1", "--no-progress", "--out",
                 str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robots.count" in err[0] and "GiB" in err[0], err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_each_phase_is_timed_apart(small, monkeypatch):
    """DriveSim and ForagingSim time their phases apart: known sleeps injected into amcl's
    update, the decision and the recorder land in "localize", "decide" and "record"
    (at least the sleeps, counted per call), and no other phase takes them in: each
    stays below its value in an identical run without the sleeps plus half a sleep
    total. Both runs are timed from t = 3 s on, after every kernel has compiled."""
    import time

    from taiphero.foraging.recorder import Recorder
    from taiphero.robot.amcl import AMCL

    sleep = {"localize": 0.1, "decide": 0.05, "record": 0.4}

    def run(inject):
        sim = ForagingSim(load_scenario(small), seed=1)
        sim.run(3.0)  # the robots started at 2 s and planned: everything compiled
        sim.drive.timing = dict.fromkeys(sim.drive.timing, 0.0)
        calls = dict.fromkeys(sleep, 0)

        def slow(phase, f):
            def wrapped(*a, **k):
                calls[phase] += 1
                time.sleep(sleep[phase])
                return f(*a, **k)
            return wrapped

        if inject:
            monkeypatch.setattr(AMCL, "update", slow("localize", AMCL.update))
            monkeypatch.setattr(Recorder, "pose", slow("record", Recorder.pose))
            sim.decide = slow("decide", sim.decide)
        sim.run(6.0)
        monkeypatch.undo()
        return dict(sim.drive.timing), {p: calls[p] * sleep[p] for p in calls}

    plain, _ = run(False)
    timed, injected = run(True)
    assert set(timed) == {"sense", "localize", "decide", "plan+control", "act", "stigmergy",
                          "record"}
    # 3 s: a scan every 0.2 s, a decision every 0.1 s, a sample at t = 4, 5 and 6 s
    assert injected == pytest.approx({"localize": 15 * 0.1, "decide": 30 * 0.05,
                                      "record": 3 * 0.4})
    margin = 0.5 * min(injected.values())
    for phase, took in timed.items():
        assert took >= injected.get(phase, 0.0), phase
        assert took < plain[phase] + injected.get(phase, 0.0) + margin, (phase, took,
                                                                         plain[phase])


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_robots_start_apart_at_home_or_on_the_lattice(n):
    """Up to what the home disk holds, robots start on a ring inside it, facing out,
    their centres at least two circumscribed radii apart, so that none touches another
    even turning on the spot; more robots start on the lattice, just as far apart."""
    from taiphero.core import robot
    from taiphero.foraging.sim import start_at_home
    from taiphero.world.arena import scenario_map

    sc = load_scenario("two")
    start = start_at_home(sc, scenario_map(sc), n)
    assert start.shape == (n, 3)
    d = np.hypot(*(start[:, None, :2] - start[None, :, :2]).transpose(2, 0, 1))
    assert (d[~np.eye(n, dtype=bool)] > 2 * robot.CIRCUMSCRIBED_RADIUS).all()
    at_home = np.hypot(start[:, 0] - sc.home.x, start[:, 1] - sc.home.y) <= sc.home.radius
    assert at_home.all() == (n <= 5)
    if 1 < n <= 5:  # facing away from home's centre
        out = np.arctan2(start[:, 1] - sc.home.y, start[:, 0] - sc.home.x)
        np.testing.assert_allclose(np.cos(start[:, 2] - out), 1.0)


def test_a_script_that_ends_with_a_live_simulation_exits_quietly(small):
    """A simulation holds its pymunk spaces in reference cycles, collected only as Python
    shuts down, after pymunk's globals are gone: pymunk's finalizer then failed with an
    "Exception ignored ... spacefree" traceback per world. They are freed before that."""
    script = ("from taiphero.core.config import load_scenario\n"
              "from taiphero.foraging.sim import ForagingSim\n"
              f"sim = ForagingSim(load_scenario({small!r}), seeds=[0, 1])\n"
              "sim.run(0.5)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0 and "Exception ignored" not in done.stderr, done.stderr[-2000:]


def test_the_readmes_python_example_runs():
    """README, "From Python": its script runs as printed, only shorter, and prints a
    line per world with the figures it names."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    script = readme.split("### From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert '"duration_s=300"' in script
    script = script.replace('"duration_s=300"', '"duration_s=4"')
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1], timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [line.split() for line in done.stdout.splitlines()]
    assert [int(seed) for seed, *_ in lines] == [0, 1, 2]
    assert all(float(total) == 0.0 and first == "None" for _, total, first in lines)
