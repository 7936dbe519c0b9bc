"""Whole foraging runs, judged by their invariants, and the run folder."""

import json

import numpy as np
import pandas as pd
import pytest

from taiphero.app.cli import main
from taiphero.core.config import load_scenario
from taiphero.core.maps import load_ros_map
from taiphero.foraging.sim import ForagingSim
from taiphero.robot.dstar_lite import DStarLite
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


@pytest.fixture(scope="module")
def pheromone_run(small):
    sim = ForagingSim(load_scenario(small), seed=3)
    sim.run()
    return sim


def check_invariants(sim):
    ev = sim.recorders[0].events_frame()
    s = sim.summary(0)
    delivered = ev[ev.event == "delivered"]
    assert s["total_collected"] == pytest.approx(delivered.quality.sum())
    assert s["deliveries"] == len(delivered)
    found = ev[ev.event == "resource_found"]
    if len(delivered):
        assert found.t.min() < delivered.t.min()
        assert s["time_to_first_detection_s"] == pytest.approx(found.t.min())
    traj = sim.recorders[0].trajectory_frame()
    poses = traj[["x", "y", "theta"]].to_numpy()
    assert not walls.penetrates_wall(sim.map, poses).any()
    ix, iy = sim.map.frame.cell_of(traj.x.to_numpy(), traj.y.to_numpy())
    assert not sim.map.occupied_mask()[iy, ix].any()
    return ev, s


def test_pheromone_run_keeps_its_invariants(pheromone_run):
    ev, s = check_invariants(pheromone_run)
    assert s["deliveries"] >= 1  # the robots found the resource and brought it home
    central = pheromone_run.pheromone.central_numpy()[0]
    assert central.max() > 0  # robots laid a trail, and the central node took it
    assert set(ev[ev.event == "state"].state) >= {"random_walk", "drive_home"}


def test_latest_merge_is_the_clamped_sum_of_the_local_maps(small):
    sim = ForagingSim(load_scenario(small, ["pheromone.merge=latest"]), seed=3)
    sim.run()
    local = sim.pheromone.local_numpy()[0]
    central = sim.pheromone.central_numpy()[0]
    assert local.max() > 0
    np.testing.assert_array_equal(central, np.minimum(local.sum(axis=0), 100))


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


def test_baseline_run_keeps_its_invariants(small):
    sim = ForagingSim(load_scenario(small), seed=4, baseline=True)
    sim.run(120)
    ev, s = check_invariants(sim)
    assert s["deliveries"] >= 3 and s["baseline"] is True
    assert sim.pheromone.local_numpy().max() == 0  # the baseline lays no pheromone


def test_same_seed_same_run(small, pheromone_run):
    again = ForagingSim(load_scenario(small), seed=3)
    again.run()
    a, b = pheromone_run.summary(0), again.summary(0)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    pd.testing.assert_frame_equal(pheromone_run.recorders[0].trajectory_frame(),
                                  again.recorders[0].trajectory_frame())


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


def test_skipped_work_leaves_the_run_unchanged(small, pheromone_run, monkeypatch):
    """Costmaps recompute their inflation (one kernel for all robots) only after a scan
    changed their obstacle layer, and only where it changed, and the planner searches
    no path to a blocked goal: doing that work anyway (each costmap's whole grid in
    numpy at every scan) gives the same run."""
    from taiphero.engine import drive
    from taiphero.robot import move_base

    def update_everything(stack, costmaps, box):
        for cm in costmaps:
            cm.update()

    monkeypatch.setattr(drive, "update_stack", update_everything)
    plan = move_base.Navigator._plan

    def plan_always(self, x, y, t):  # search even toward a blocked goal
        goal = self._free_goal()
        if not np.isfinite(self.costmap.traversal_cost()[goal]):
            dstar = DStarLite(self.costmap.traversal_cost(), goal)
            assert dstar.plan(self._free_start(x, y)) is None
        return plan(self, x, y, t)

    monkeypatch.setattr(move_base.Navigator, "_plan", plan_always)
    sim = ForagingSim(load_scenario(small), seed=3)
    sim.run(60.0)
    ours = pheromone_run.recorders[0].trajectory_frame()
    pd.testing.assert_frame_equal(sim.recorders[0].trajectory_frame(), ours[ours.t <= 60.0])


def test_a_robot_out_of_the_map_or_a_bad_pheromone_value_is_an_error(small):
    from taiphero.core.errors import SimulationError

    sim = ForagingSim(load_scenario(small), seed=1)
    sim.run(2.0)
    assert sim.summary(0)["status"] == "ok" and sim.summary(0)["stuck_time_s"] >= 0
    sim.drive.worlds_physics[0].set_pose(1, 50.0, 1.0, 0.0)  # tunnelled far out of the 3.2 m room
    with pytest.raises(SimulationError, match="robot 1 left the map at t = 3"):
        sim.run(4.0)  # caught at the next 1 Hz sample
    central = sim.pheromone.central_numpy()
    central[0, 5, 5] = np.nan
    with pytest.raises(SimulationError, match="pheromone out of range"):
        sim._guard_pheromone(sim.t, central)


@pytest.mark.parametrize("name", ["one", "two", "three"])
def test_each_builtin_scenario_runs_briefly(name):
    sim = ForagingSim(load_scenario(name), seed=0)
    sim.run(30.0)
    check_invariants(sim)
    traj = sim.recorders[0].trajectory_frame()
    home = sim.scenario.home
    away = np.hypot(traj.x - home.x, traj.y - home.y).groupby(traj.robot).max()
    assert (away > 0.5).all()  # every robot left home on its random walk
    assert set(traj.state) >= {"random_walk"}


def test_the_baseline_of_scenario_one_finds_the_resource_at_once():
    sim = ForagingSim(load_scenario("one"), seed=0, baseline=True)
    sim.run(60.0)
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
