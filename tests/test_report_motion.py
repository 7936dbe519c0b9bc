"""Findings (b2), (c) and (d) on hand-made trajectories and densities: wrong-way
following, density toward home along the path, scenario three's split; and the follow
counts and deliveries of runs `taiphero batch` recorded."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from taiphero.core.grid import GridFrame
from taiphero.core.maps import OccupancyMap
from taiphero.reports.density import Place
from taiphero.reports.following import FOLLOW, follow_motion, home_distance

HOME = Place("home", 0.5, 0.5, 0.3)
RES = Place("R", 3.5, 0.5, 0.3, 100.0)


def _map(wall=False) -> OccupancyMap:
    data = np.zeros((30, 40), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    if wall:
        data[:25, 20] = 100  # from the bottom to y = 2.5 m at x = 2.0 m
    return OccupancyMap(data, GridFrame(40, 30, 0.1, (0.0, 0.0, 0.0)))


def _traj(robot, rows):
    """rows: (t, x, y, state)."""
    return pd.DataFrame([{"t": t, "robot": robot, "x": x, "y": y, "state": s}
                         for t, x, y, s in rows])


def test_follow_motion_counts_steps_and_episodes_toward_home():
    occ = _map()
    dist = home_distance(occ, HOME)
    # robot 0 follows 20 s: 10 s toward home (0.1 m/s along y = 0.55), 10 s away
    r0 = [(float(t), 3.55 - 0.1 * t, 0.55, FOLLOW) for t in range(11)]
    r0 += [(float(t), 2.55 + 0.1 * (t - 10), 0.55, FOLLOW) for t in range(11, 21)]
    # robot 1: 5 s toward home, a random walk toward home (not counted), 3 s away
    r1 = [(float(t), 3.55 - 0.2 * t, 0.55, FOLLOW) for t in range(6)]
    r1 += [(float(t), 2.55 - 0.2 * (t - 5), 0.55, "random_walk") for t in range(6, 9)]
    r1 += [(float(t), 1.95 + 0.2 * (t - 9), 0.55, FOLLOW) for t in range(9, 13)]
    # robot 2: a missing sample (t = 3) breaks its follow span in two; each 1 s toward
    r2 = [(0.0, 3.05, 0.55, FOLLOW), (1.0, 2.85, 0.55, FOLLOW), (2.0, 2.65, 0.55, FOLLOW),
          (4.0, 2.25, 0.55, FOLLOW), (5.0, 2.05, 0.55, FOLLOW)]
    traj = pd.concat([_traj(0, r0), _traj(1, r1), _traj(2, r2)]).sample(frac=1.0,
                                                                         random_state=1)
    got = follow_motion(traj, dist, occ)
    assert got == {"steps": 20 + 5 + 3 + 3, "toward": 10 + 5 + 3, "away": 10 + 3,
                   "episodes": 1 + 2 + 2, "from_home": 0, "closer": 0 + 1 + 2}
    # with home given, none of them begins within its 0.3 m radius + 0.5 m
    assert follow_motion(traj, dist, occ, HOME) == got


def test_follow_episodes_that_begin_at_home_are_not_judged():
    """A robot leaving home along the trail cannot end closer to home: an episode whose
    first sample lies within home's radius + EXCLUDE_MARGIN_M (0.8 m here) of its centre
    is counted apart, whichever way it goes; one beginning just beyond is judged."""
    occ = _map()
    dist = home_distance(occ, HOME)
    out = [(float(t), 0.55 + 0.2 * t, 0.55, FOLLOW) for t in range(6)]  # from 0.05 m off
    back = [(float(t), 1.25 - 0.1 * t, 0.55, FOLLOW) for t in range(5)]  # 0.75 m, inside
    beyond = [(float(t), 1.35 - 0.1 * t, 0.55, FOLLOW) for t in range(5)]  # 0.85 m
    traj = pd.concat([_traj(0, out), _traj(1, back), _traj(2, beyond)])
    got = follow_motion(traj, dist, occ, HOME)
    assert (got["episodes"], got["from_home"], got["closer"]) == (3, 2, 1)
    assert follow_motion(traj, dist, occ)["closer"] == 2  # without home all are judged
    # the steps are counted all the same
    assert got["steps"] == 5 + 4 + 4 and got["toward"] == 8 and got["away"] == 5


def test_home_distance_is_geodesic_around_walls():
    open_map, walled = _map(), _map(wall=True)
    d, dw = home_distance(open_map, HOME), home_distance(walled, HOME)
    f = open_map.frame
    ix, iy = f.cell_of(2.55, 0.55)
    assert d[iy, ix] == pytest.approx(2.0, abs=0.11)  # straight along the floor
    assert dw[iy, ix] > 4.0  # up past the wall's end at y = 2.5 m and down again
    # moving up along the wall's right side: farther from home in a straight line, nearer
    # on the map
    up = _traj(0, [(float(t), 2.15, 0.55 + 0.2 * t, FOLLOW) for t in range(8)])
    assert follow_motion(up, dw, walled)["toward"] == 7
    assert follow_motion(up, d, open_map)["away"] == 7
    wx, wy = f.cell_of(2.05, 0.55)  # a wall cell takes its nearest free cell's distance
    assert np.isfinite(dw[wy, wx])


def test_wrong_way_finding_judges_the_share_of_episodes():
    from taiphero.reports.following import WRONG_WAY_SHARE, wrong_way

    occ = _map()

    class FakeRun:
        def __init__(self, traj):
            self._traj = traj

        def map(self):
            return occ

        def trajectory(self):
            return self._traj

    toward = [(float(t), 3.05 - 0.1 * t, 0.55, FOLLOW) for t in range(4)]  # cell centres
    away = [(float(t), 1.55 + 0.1 * t, 0.55, FOLLOW) for t in range(4)]
    # one run of one episode toward home and nine away: 10 % of episodes, at the threshold
    runs = [FakeRun(_traj(0, toward))] + [FakeRun(_traj(0, away)) for _ in range(9)]
    f = wrong_way({"one": runs}, {"one": (HOME, [RES])})
    assert f["id"] == "d" and f["holds"] is (0.1 >= WRONG_WAY_SHARE)
    assert "of 10 follow episodes 0 begin at home, and 1 of the 10 others (10.0 %)" \
        in f["lines"][1]
    assert "30 s following pheromone over 10 runs, 10.0 % of it moving toward home, 90.0 % " \
        "away" in f["lines"][1]
    f = wrong_way({"one": [FakeRun(_traj(0, away))] * 20}, {"one": (HOME, [RES])})
    assert f["holds"] is False and "0 of the 20 others" in f["lines"][1]
    # episodes from home are left out of the share: nine out of home and one back
    # toward it from beyond home's disc hold the finding (1 of 1)
    from_home = [(float(t), 0.55 + 0.1 * t, 0.55, FOLLOW) for t in range(4)]
    f = wrong_way({"one": [FakeRun(_traj(0, toward))] + [FakeRun(_traj(0, from_home))] * 9},
                  {"one": (HOME, [RES])})
    assert f["holds"] is True and "9 begin at home, and 1 of the 1 others (100.0 %)" \
        in f["lines"][1]
    assert "no quantitative analysis was conducted" in f["thesis"]


def test_path_coordinates_run_from_home_to_the_resource():
    from taiphero.reports.gradient import EXCLUDE_MARGIN_M, path_coordinates

    occ = _map()
    corridor, s = path_coordinates(occ, HOME, RES)
    f = occ.frame
    row = f.cell_of(0, 0.55)[1]
    xs = np.array([f.cell_center(ix, row)[0] for ix in range(40)])
    on = corridor[row]
    # the straight path's cells: in the corridor between the two excluded discs
    assert on[(xs > HOME.x + HOME.radius + EXCLUDE_MARGIN_M + 0.05)
              & (xs < RES.x - RES.radius - EXCLUDE_MARGIN_M - 0.05)].all()
    assert not on[np.abs(xs - HOME.x) <= HOME.radius + EXCLUDE_MARGIN_M].any()
    assert not on[np.abs(xs - RES.x) <= RES.radius + EXCLUDE_MARGIN_M].any()
    along = s[row][on]
    assert (np.diff(along) > 0).all()  # increasing away from home
    assert along[0] == pytest.approx((xs[on][0] - 0.55) / 3.0, abs=0.04)


def test_toward_home_compares_the_halves_and_ranks_the_bins():
    from taiphero.reports.gradient import path_coordinates, toward_home

    occ = _map()
    corridor, s = path_coordinates(occ, HOME, RES)
    falling = np.where(corridor, 1.0 - s, 0.0)
    got = toward_home(falling, corridor, s)
    assert got["rho"] == pytest.approx(-1.0) and got["ratio"] > 1.5
    flat = toward_home(np.where(corridor, 1.0, 0.0), corridor, s)
    assert flat["ratio"] == 1.0 and np.isnan(flat["rho"])
    rising = toward_home(np.where(corridor, s, 0.0), corridor, s)
    assert rising["rho"] == pytest.approx(1.0) and rising["ratio"] < 1


def test_toward_home_prints_each_part_of_the_path():
    """A density of 1 on the first 30 % of the path from home and 0.25 on the rest: the
    ten parts read 1, 1, 1 then 0.25 (none where the discs left a part empty), in the
    finding's line."""
    from taiphero.reports.gradient import _line, path_coordinates, toward_home

    occ = _map()
    corridor, s = path_coordinates(occ, HOME, RES)
    got = toward_home(np.where(corridor, np.where(s < 0.3, 1.0, 0.25), 0.0), corridor, s)
    filled = [v for v in got["bins"] if v == v]
    assert len(got["bins"]) == 10 and len(filled) >= 5
    for lo, v in zip(np.arange(10) / 10, got["bins"], strict=True):
        if v == v:
            assert v == (1.0 if lo < 0.25 else 0.25)
    line, ok = _line("one", RES, "pheromone", got, None)
    parts = line.split("from home: ")[1].split(" - ")[0].split(", ")
    assert ok is True and len(parts) == 10
    assert [p for p in parts if p != "none"] == [f"{v:.3g}" for v in filled]


def test_density_toward_home_judges_positions_and_pheromone_separately():
    from taiphero.reports.gradient import density_toward_home, path_coordinates

    occ = _map()
    corridor, s = path_coordinates(occ, HOME, RES)
    pher = np.where(corridor, 1.0 - s, 0.0)
    # positions: 3 samples per second in the home half at x = 1.5, 1 in the resource half
    t = np.arange(0.0, 100.0)
    traj = pd.concat([pd.DataFrame({"t": t, "robot": r, "x": 1.45 if r < 3 else 2.55,
                                    "y": 0.55}) for r in range(4)])
    f = density_toward_home({"one": (occ, HOME, [RES], pher, None, [pher])}, {"one": [traj]})
    assert f["holds"] is True
    positions, pheromone = f["lines"][1], f["lines"][2]
    assert "robot positions" in positions and "holds" in positions
    assert pheromone.startswith("scenario one, home to R, pheromone:") and "- holds" in pheromone
    assert "rank correlation with the distance along the path -1.00" in pheromone
    rising = np.where(corridor, s, 0.0)
    f = density_toward_home({"one": (occ, HOME, [RES], rising, None, [rising])},
                            {"one": [traj]})
    assert f["holds"] is False and "does not hold" in f["lines"][2]
    assert "95 % interval over the runs not defined" in f["lines"][2]  # one run


def test_density_toward_home_gives_the_ratios_interval_over_the_runs():
    """Two runs of positions: one with 3 samples in the home half to 1 in the resource
    half, one even. Per cell (the halves hold k = resource cells / home cells of them)
    the runs' ratios are 3k and k and the pooled one 2k; resampling the two runs gives
    k (the even run twice), 2k or 3k, so the 95 % interval runs from k to 3k."""
    from taiphero.reports.bootstrap import sum_ratio_interval
    from taiphero.reports.gradient import density_toward_home, path_coordinates

    occ = _map()
    corridor, s = path_coordinates(occ, HOME, RES)
    k = (corridor & (s >= 0.5)).sum() / (corridor & (s < 0.5)).sum()
    t = np.arange(0.0, 100.0)

    def run(home_robots):
        return pd.concat([pd.DataFrame({"t": t, "robot": r, "x": 1.45 if r < home_robots
                                        else 2.55, "y": 0.55}) for r in range(home_robots + 1)])

    f = density_toward_home({"one": (occ, HOME, [RES], None, None, [])},
                            {"one": [run(3), run(1)]})
    line = f["lines"][1]
    assert "robot positions" in line
    assert f"({2 * k:.2f} x; 95 % interval over the runs {k:.2f}-{3 * k:.2f})" in line, line
    assert sum_ratio_interval([6.0, 6.0], [4.0, 4.0]) == (1.5, 1.5)
    assert sum_ratio_interval([1.0], [1.0]) is None
    assert sum_ratio_interval([1.0, 10.0], [1.0, 10.0]) == (1.0, 1.0)  # runs kept whole
    lo, hi = sum_ratio_interval([1.0, 2.0, 1.5, 3.0], [1.0, 1.0, 1.0, 1.0])
    assert 1.0 <= lo < 7.5 / 4 < hi <= 3.0


def test_two_groups_is_the_best_split_of_the_sorted_totals():
    from taiphero.reports.bias import two_groups

    values = [1000.0, 130.0, 100.0, 900.0, 120.0, 1100.0, 115.0]
    got = two_groups(values)
    assert (got["lower"], got["lower max"], got["upper min"], got["runs"]) == (4, 130.0,
                                                                                900.0, 7)
    v = np.array(values)
    lo, hi = v[v < 500], v[v > 500]
    within = ((lo - lo.mean()) ** 2).sum() + ((hi - hi.mean()) ** 2).sum()
    assert got["explained"] == pytest.approx(1 - within / ((v - v.mean()) ** 2).sum())
    assert two_groups([5.0, 5.0]) is None and two_groups([1.0]) is None


def test_poor_resource_bias_counts_runs_sticking_to_a():
    from taiphero.reports.bias import A_RUN_SHARE, near_share, poor_resource_bias

    a, b = Place("A", 3.5, 0.6, 0.3, 15.0), Place("B", 3.5, 2.5, 0.3, 100.0)

    class FakeRun:
        def __init__(self, n_a, n_b, at):
            self.n_a, self.n_b, self.at = n_a, n_b, at

        def has(self, name):
            return name in ("events.csv", "trajectory.csv")

        def events(self):
            return pd.DataFrame({"t": np.arange(self.n_a + self.n_b, dtype=float),
                                 "event": "delivered",
                                 "resource": ["A"] * self.n_a + ["B"] * self.n_b})

        def trajectory(self):
            return pd.DataFrame({"t": [0.0, 1.0], "robot": 0, "x": [self.at.x, 1.0],
                                 "y": [self.at.y, 1.0]})

    runs = [FakeRun(5, 1, a), FakeRun(0, 3, b), FakeRun(2, 2, a), FakeRun(4, 0, a)]
    assert near_share([r.trajectory() for r in runs], a) == 3 / 8
    f = poor_resource_bias(runs, [b, a], [200.0, 300.0, 230.0, 60.0])
    assert f["lines"][0] == "deliveries from A (q 15): 11, from B (q 100): 6 over 4 runs"
    assert "2 of 4 (50 %; 4 delivered at all) - holds" in f["lines"][1]
    assert f["holds"] is (A_RUN_SHARE[0] <= 50 <= A_RUN_SHARE[1])
    assert "A's disc: 37.5 %, of B's: 12.5 %" in f["lines"][2]
    assert "1 lower runs (up to 60)" in f["lines"][3]
    f = poor_resource_bias([FakeRun(5, 0, a)] * 4, [a, b])
    assert f["holds"] is False and "4 of 4 (100 %" in f["lines"][1]
    f = poor_resource_bias([FakeRun(0, 0, a)] * 4, [a, b])
    assert f["holds"] is None and "cannot be judged" in f["lines"][1]


# ------------------------------------------------- runs `taiphero batch` recorded


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    from .run_folders import recorded_batch

    return recorded_batch(tmp_path_factory)


def _follow_spans(path):
    """Per robot, the follow-pheromone samples of trajectory.csv (read with the csv
    module) as maximal runs of consecutive seconds: [(robot, [(t, x, y), ...])]."""
    import csv

    by_robot = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            by_robot.setdefault(int(row["robot"]), []).append(
                (float(row["t"]), float(row["x"]), float(row["y"]), row["state"]))
    spans = []
    for robot, rows in by_robot.items():
        rows.sort()
        span = []
        for t, x, y, state in rows + [(math.inf, 0.0, 0.0, "")]:
            if state == FOLLOW and (not span or t - span[-1][0] <= 1.5):
                span.append((t, x, y))
                continue
            if len(span) >= 2:
                spans.append((robot, span))
            span = [(t, x, y)] if state == FOLLOW else []
    return spans


@pytest.mark.slow
def test_follow_motion_of_real_runs(real):
    """follow_motion and finding (d) on the real pheromone runs: the steps and episodes
    counted here from trajectory.csv, each step judged by the geodesic distance of its
    two samples' cells."""
    from taiphero.reports.density import places
    from taiphero.reports.following import MOVE_EPS_M, wrong_way
    from taiphero.reports.gradient import EXCLUDE_MARGIN_M
    from taiphero.reports.results import load

    runs = load(real).of("one-pheromone")
    occ = runs[0].map()
    home, resources = places(runs[0].config())
    dist = home_distance(occ, home)
    f = occ.frame
    x0, y0, _ = f.origin

    assert f.yaw == 0

    def d(x, y):  # the geodesic distance of the cell holding (x, y)
        return dist[math.floor((y - y0) / f.resolution), math.floor((x - x0) / f.resolution)]

    keys = ("steps", "toward", "away", "episodes", "from_home", "closer")
    total = dict.fromkeys(keys, 0)
    for run in runs:
        want = dict.fromkeys(keys, 0)
        for _, span in _follow_spans(run.folder / "trajectory.csv"):
            want["episodes"] += 1
            sx, sy = span[0][1:]
            if math.dist((sx, sy), (home.x, home.y)) <= home.radius + EXCLUDE_MARGIN_M:
                want["from_home"] += 1
            else:
                want["closer"] += d(*span[-1][1:]) < d(sx, sy) - MOVE_EPS_M
            for (_, xa, ya), (_, xb, yb) in zip(span[:-1], span[1:], strict=True):
                change = d(xb, yb) - d(xa, ya)
                want["steps"] += 1
                want["toward"] += change < -MOVE_EPS_M
                want["away"] += change > MOVE_EPS_M
        assert follow_motion(run.trajectory(), dist, occ, home) == want
        for k, v in want.items():
            total[k] += v
    assert total["steps"] > 0  # the robots followed trails
    line = wrong_way({"one": runs}, {"one": (home, resources)})["lines"][1]
    assert line.startswith(f"scenario one: {total['steps']} s following pheromone over "
                           f"{len(runs)} runs")
    assert f"of {total['episodes']} follow episodes {total['from_home']} begin at home, " \
        f"and {total['closer']} of the {total['episodes'] - total['from_home']} others" in line


@pytest.mark.slow
def test_deliveries_by_resource_of_real_runs(real, tmp_path):
    """bias.deliveries counts a real run's deliveries from its events.csv, and from its
    summary.json where events.csv is missing: both the run's own count."""
    import json
    import shutil

    from taiphero.reports.bias import deliveries
    from taiphero.reports.density import places
    from taiphero.reports.results import Run, load

    for run in load(real).of("one-pheromone") + load(real).of("one-baseline"):
        _, resources = places(run.config())
        own = json.loads((run.folder / "summary.json").read_text())["deliveries"]
        assert deliveries(run, resources) == {"R": float(own)}
        bare = tmp_path / run.condition / str(run.seed)
        shutil.copytree(run.folder, bare)
        (bare / "events.csv").unlink()
        assert deliveries(Run(run.condition, run.seed, bare), resources) == {"R": float(own)}
