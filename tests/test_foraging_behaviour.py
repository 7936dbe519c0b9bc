"""The foraging behaviour inside a real ForagingSim, end to end: the pheromone follower on
a laid trail, the deposit spacing driving home, deposits and sensing at the estimated
pose, and the evaporation and broadcast schedule.

Oracles are numbers derived by hand from the configured parameters and the numpy
references of taiphero.kernels.reference, never the sim's own output. Every run is a
single robot in an open 4 m x 2 m room, a few simulated seconds long.
"""

import math
from itertools import pairwise

import numpy as np
import pytest

from taiphero.core.config import load_scenario
from taiphero.core.robot import MAX_V
from taiphero.foraging.controller import State
from taiphero.foraging.sim import ForagingSim
from taiphero.kernels import reference as ref
from taiphero.robot.move_base import Status

DT = 0.1  # the control step (s)
STEP_M = MAX_V * DT  # the farthest a robot drives in one control step (0.022 m)

ROOM = """
name = "room"
duration_s = 60
[map]
walls = [[0, 0, 4.0, 0], [4.0, 0, 4.0, 2.0], [4.0, 2.0, 0, 2.0], [0, 2.0, 0, 0]]
[home]
x = 0.5
y = 1.0
radius = 0.3
[robots]
count = 1
start_delay_s = 0
[localization]
mode = "ground_truth"
[[resources]]
name = "R"
x = 3.4
y = 1.0
radius = 0.3
quality = 60
"""
HOME = (0.5, 1.0)
RESOURCE = (3.4, 1.0)
RESOURCE_RADIUS = 0.3


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    path = tmp_path_factory.mktemp("foraging") / "room.toml"
    path.write_text(ROOM)
    return str(path)


def make_sim(room, overrides=(), start=(1.2, 1.0, 0.0), seed=0):
    return ForagingSim(load_scenario(room, list(overrides)), seed=seed, start_poses=[start])


def cell(sim, x, y):
    """(iy, ix): the pheromone-grid row and column of world point (x, y)."""
    ix, iy = sim.map.frame.cell_of(x, y)
    return int(iy), int(ix)


def probe(sim):
    """Wrap sim.decide to record every decision of robot 0: its true pose and its
    estimate (asked of DriveSim itself, not taken from decide's arguments), the sector
    sums the pheromone sensor left, and the state the robot ended in."""
    rows = []
    decide = sim.decide

    def recorded(poses, est):
        true = sim.drive.poses()[0, 0].copy()
        guess = sim.drive.estimates_all(sim.drive.poses())[0, 0].copy()
        out = decide(poses, est)
        rows.append({"t": sim.t, "true": true, "est": guess,
                     "sums": sim.pheromone.sums[0, 0].copy(), "state": sim.world_states[0][0]})
        return out

    sim.decide = recorded
    return rows


def events(sim, kind):
    return [e for e in sim.recorders[0].events if e["event"] == kind]


# --- 1. the follower on a laid trail ------------------------------------------------------

TRAIL_X = (0.4, 3.7)  # along y = 1.0 from home past the resource, 3 cells wide


def lay_trail(sim, value):
    """A trail on the central map (what the sensor reads), its value(x) at each cell
    centre x (floored to the integer maps' values)."""
    frame = sim.map.frame
    central = np.zeros((1, 1, *frame.shape), np.float32)
    iy, first = cell(sim, TRAIL_X[0], 1.0)
    for ix in range(first, cell(sim, TRAIL_X[1], 1.0)[1] + 1):
        central[0, 0, iy - 1:iy + 2, ix] = math.floor(value(float(frame.cell_center(ix, iy)[0])))
    sim.pheromone.central.from_numpy(central)
    return central


def rising(x):  # 20 at home's end, 100 at the resource's
    return 20 + 80 * (x - TRAIL_X[0]) / (TRAIL_X[1] - TRAIL_X[0])


def run_until_found(sim, limit):
    while not events(sim, "resource_found") and sim.t < limit - 1e-9:
        sim.step()
    found = events(sim, "resource_found")
    return found[0]["t"] if found else None


@pytest.mark.parametrize("heading", [0.6, -0.6], ids=["left_of_trail", "right_of_trail"])
@pytest.mark.parametrize("mode", ["reactive", "nav_goal"])
def test_a_follower_at_the_weak_end_follows_the_trail_to_the_resource(room, mode, heading):
    """A robot at the trail's weak end (x = 0.9 m), heading 0.6 rad off it, sees the
    trail, turns onto it and follows it in FOLLOW to the resource 2.5 m away. Reactive:
    at most MAX_V, so the 2.2 m to the patch's edge take at least 2.2 / 0.22 = 10 s,
    and with the turn not much more; nav_goal (goals 0.5 m ahead, DWA) is slower."""
    x0 = 0.9
    sim = make_sim(room, [f"behaviour.follower_mode={mode}"], start=(x0, 1.0, heading))
    lay_trail(sim, rising)
    rows = probe(sim)
    limit = 14.0 if mode == "reactive" else 24.0
    t_found = run_until_found(sim, limit)
    assert t_found is not None, f"no resource found in {limit} s; at {rows[-1]['true']}"
    least = (RESOURCE[0] - RESOURCE_RADIUS - x0) / MAX_V
    assert t_found >= least - DT
    # the walk starts at t = 0; from the next decision on the robot follows, to the end
    states = [r["state"] for r in rows if r["t"] < t_found - 1e-9]
    assert states[0] is State.RANDOM_WALK and set(states[1:]) == {State.FOLLOW}
    xy = np.array([r["true"][:2] for r in rows])
    assert np.abs(xy[:, 1] - 1.0).max() < 0.3  # never far from the trail
    d = np.hypot(xy[:, 0] - RESOURCE[0], xy[:, 1] - RESOURCE[1])
    assert d[0] - d[-1] >= 2.1 and d[-1] <= RESOURCE_RADIUS + STEP_M
    if mode == "reactive":
        assert t_found <= least + 2.0
        after = xy[[r["t"] >= 1.0 for r in rows], 0]  # once turned onto the trail,
        assert (np.diff(after) >= -1e-3).all()  # it never backs toward home


@pytest.mark.parametrize("check", ["every_step", "goal_end"])
def test_the_trail_is_lost_at_once_or_only_between_follower_goals(room, check):
    """A robot follows a trail that ends at x = 2.0 m, 1.4 m short of the resource.
    With follow_lost_check "every_step" it walks again at the first decision that
    sees no pheromone, its follower goal still under way; with "goal_end" only at a
    decision where its navigator had no goal left (reached or aborted)."""
    sim = make_sim(room, [f"behaviour.follow_lost_check={check}"], start=(0.9, 1.0, 0.0))
    lay_trail(sim, lambda x: 60 if x <= 2.0 else 0)
    lost, decide = [], sim.decide

    def watched(poses, est):
        was, busy = sim.world_states[0][0], sim.drive.navs[0][0].status is Status.ACTIVE
        out = decide(poses, est)
        if was is State.FOLLOW and sim.world_states[0][0] is State.RANDOM_WALK:
            lost.append(busy)
        return out

    sim.decide = watched
    sim.run(20.0)
    assert lost, "the robot never lost the trail"
    if check == "every_step":
        assert lost[0], "lost only between goals: the loss did not end the goal"
    else:
        assert not any(lost)


@pytest.mark.parametrize("strong", ["resource", "home"])
@pytest.mark.parametrize("mode", ["reactive", "nav_goal"])
def test_a_follower_across_a_trail_turns_to_its_stronger_end(room, mode, strong):
    """A robot standing across the trail (heading +90 deg, at x = 2.0 m), the trail 100
    on one side of it and 25 on the other: the sector toward the strong side has about
    four times the weak side's sum, so the robot turns that way and follows the trail
    at least 0.6 m toward that end in 6 s (reactive: 0.22 m/s less a quarter turn)."""
    sim = make_sim(room, [f"behaviour.follower_mode={mode}"], start=(2.0, 1.0, math.pi / 2))
    east = strong == "resource"
    lay_trail(sim, lambda x: 100 if (x > 2.0) == east else 25)
    rows = probe(sim)
    sim.run(6.0)
    states = [r["state"] for r in rows]
    moved = rows[-1]["true"][0] - 2.0
    assert State.FOLLOW in states and State.RANDOM_WALK not in states[1:]
    assert (moved if east else -moved) >= 0.6, rows[-1]["true"]


# --- 2. deposit spacing -------------------------------------------------------------------

# single-cell deposits (blob 1 x 1 of the quality) that never fade and stay on the
# robot's local map ("latest" keeps the local maps; no evaporation, no diffusion)
KEEP_DEPOSITS = ["pheromone.blob_size=1", "pheromone.merge=latest", "pheromone.evaporation=0",
                 "pheromone.diffusion=0"]


def expected_deposits(rows, spacing, at="est", turn=math.inf):
    """Replay of 'drive home, deposit every spacing m (or on turning `turn` rad)': the
    positions of the decisions at which a deposit is due, from the recorded decision
    poses. The first decision in DRIVE_HOME (the robot is on the resource) sets the
    start; a decision that ends the drive (at home) lays nothing."""
    out, last, prev = [], None, None
    for r in rows:
        p = r[at]
        if r["state"] is State.DRIVE_HOME and prev is not State.DRIVE_HOME:
            last = p
        elif r["state"] is State.DRIVE_HOME and (
                math.hypot(*(p[:2] - last[:2])) >= spacing
                or abs(math.remainder(p[2] - last[2], 2 * math.pi)) >= turn):
            out.append(p[:2])
            last = p
        prev = r["state"]
    return np.array(out)


def deposit_cells(sim):
    local = sim.pheromone.local_numpy()[0, 0]
    iy, ix = np.nonzero(local)
    return local, {(int(a), int(b)) for a, b in zip(iy, ix, strict=True)}


@pytest.mark.parametrize("spacing", [0.1, 0.25])
def test_driving_home_deposits_every_spacing(room, spacing):
    """From the resource to home, one deposit of the quality (60) every spacing m along
    the path: the local map's marked cells are those of the replayed deposit poses,
    each holding one deposit, and neighbours along the path lie spacing apart (within
    a cell diagonal, plus one step's 0.022 m beyond)."""
    sim = make_sim(room, KEEP_DEPOSITS + ["behaviour.deposit_trigger=distance",
                                          f"behaviour.deposit_spacing_m={spacing}"],
                   start=(3.4, 1.0, math.pi))
    rows = probe(sim)
    while not events(sim, "delivered") and sim.t < 25.0:
        sim.step()
    assert events(sim, "delivered"), "the robot did not get home"
    due = expected_deposits(rows, spacing)
    path = sum(math.hypot(*(b["true"][:2] - a["true"][:2])) for a, b in pairwise(rows)
               if b["state"] is State.DRIVE_HOME)
    # each gap is spacing plus less than one step: about 2.6 m / 0.11 m or / 0.264 m
    assert path / (spacing + STEP_M) - 1 <= len(due) <= path / spacing
    gaps = np.hypot(*np.diff(due, axis=0).T)
    assert (gaps >= spacing - 1e-9).all() and (gaps < spacing + STEP_M + 1e-6).all()
    local, marked = deposit_cells(sim)
    assert marked == {cell(sim, x, y) for x, y in due}
    assert set(np.unique(local[local > 0])) == {60.0}  # one deposit per cell, none doubled
    # the map alone: cell centres in path order (westward) spaced as configured
    frame = sim.map.frame
    iy, ix = np.array(sorted(marked, key=lambda c: -c[1])).T
    cx, cy = frame.cell_center(ix, iy)
    along = np.hypot(np.diff(cx), np.diff(cy))
    slack = math.sqrt(2) * frame.resolution
    assert (along >= spacing - slack).all() and (along <= spacing + STEP_M + slack).all()


def assert_blobs_at(sim, due, quality=60):
    """The local map holds quality per blob at each due cell (clamped at 100), nothing
    elsewhere."""
    local, marked = deposit_cells(sim)
    cells = [cell(sim, x, y) for x, y in due]
    assert marked == set(cells)
    for c in marked:
        assert local[c] == min(100.0, quality * cells.count(c))


def test_pose_update_lays_a_blob_per_amcl_filter_update(room):
    """deposit_trigger "pose_update" with amcl: a blob at the estimate of every decision
    in DRIVE_HOME at which amcl had just filtered (its update count rose since the
    decision before), and at no other: about one per update_min_d (0.2 m) driven,
    and more while turning round on the resource (update_min_a, 0.2 rad)."""
    sim = make_sim(room, KEEP_DEPOSITS + ["localization.mode=amcl",
                                          "behaviour.deposit_trigger=pose_update"],
                   start=(3.4, 1.0, 0.0))  # facing away from home: it turns round
    rows, decide = [], sim.decide

    def recorded(poses, est):
        out = decide(poses, est)
        rows.append({"est": est[0, 0].copy(), "state": sim.world_states[0][0],
                     "updates": int(sim.drive.amcl.updates[0, 0])})
        return out

    sim.decide = recorded
    while not events(sim, "delivered") and sim.t < 30.0:
        sim.step()
    assert events(sim, "delivered"), "the robot did not get home"
    due = [r["est"][:2] for prev, r in pairwise(rows)
           if r["state"] is State.DRIVE_HOME and r["updates"] > prev["updates"]]
    path = 3.4 - 0.5 - 0.3  # resource centre to home's disc
    assert len(due) >= path / 0.2 + 3  # the straight run, plus the turn's updates
    assert_blobs_at(sim, due)


def test_pose_update_without_amcl_uses_amcls_motion_thresholds(room):
    """Without amcl ("odometry" localization) the pose_update trigger lays a blob after
    update_min_d of motion or update_min_a of turning since the last blob; here 0.3 m
    and 0.5 rad, so that the replay, not amcl's defaults, decides."""
    sim = make_sim(room, KEEP_DEPOSITS + ["localization.mode=odometry",
                                          "localization.update_min_d=0.3",
                                          "localization.update_min_a=0.5",
                                          "behaviour.deposit_trigger=pose_update"],
                   start=(3.4, 1.0, 0.0))
    rows = probe(sim)
    while not events(sim, "delivered") and sim.t < 30.0:
        sim.step()
    assert events(sim, "delivered"), "the robot did not get home"
    due = expected_deposits(rows, 0.3, turn=0.5)
    assert len(due) >= 2.6 / 0.3 + 2  # the turn (pi rad) adds some
    assert_blobs_at(sim, due)


# --- 3. deposits and sensing at the estimated pose ----------------------------------------


def offset_odometry(sim, dx, dy):
    """Shift the robot's odometry (its estimate in mode "odometry") by (dx, dy) m from
    the truth; its later motion follows the true one, with odometry noise."""
    od = sim.drive.odometries[0]
    true = sim.drive.poses()[0]
    od.reset(true, true + np.array([dx, dy, 0.0]))


def test_deposits_land_at_the_estimated_pose(room):
    """The robot believes it is on the resource (odometry offset by (+0.4, -0.2) m) while
    truly 0.45 m away from its centre: it drives home at its estimate and lays its
    deposits at the estimated poses' cells, none at the true poses' cells."""
    sim = make_sim(room, KEEP_DEPOSITS + ["localization.mode=odometry",
                                          "behaviour.deposit_trigger=distance",
                                          "behaviour.deposit_spacing_m=0.2"],
                   start=(3.0, 1.2, math.pi))
    offset_odometry(sim, 0.4, -0.2)
    rows = probe(sim)
    sim.run(6.0)
    assert events(sim, "resource_found")[0]["t"] == pytest.approx(DT)  # the first walk step
    assert rows[1]["state"] is State.DRIVE_HOME
    est, true = rows[1]["est"], rows[1]["true"]  # on the patch as believed, off it truly
    assert math.hypot(est[0] - RESOURCE[0], est[1] - RESOURCE[1]) <= RESOURCE_RADIUS
    assert math.hypot(true[0] - RESOURCE[0], true[1] - RESOURCE[1]) > RESOURCE_RADIUS
    due_est = expected_deposits(rows, 0.2, at="est")
    due_true = np.array([r["true"][:2] for r in rows
                         if any((r["est"][:2] == p).all() for p in due_est)])
    assert len(due_est) >= 3
    err = np.hypot(*(due_est - due_true).T)
    assert (np.abs(err - math.hypot(0.4, 0.2)) < 0.05).all()  # the offset, 9 cells
    _, marked = deposit_cells(sim)
    assert marked == {cell(sim, x, y) for x, y in due_est}
    assert not marked & {cell(sim, x, y) for x, y in due_true}


def reference_sums(sim, central, pose):
    """The numpy reference's sector sums on `central` at world pose (x, y, theta)."""
    frame, sensor = sim.map.frame, sim.scenario.sensor
    cx, cy = frame.world_to_cell(pose[0], pose[1])
    pc = np.array([[[cx, cy, frame.heading_to_grid(pose[2])]]], np.float32)
    return ref.sector_sums(central, pc, sensor.sectors, sensor.radius_m, frame.resolution,
                           sensor.angle_deg)[0, 0]


def test_the_pheromone_sensor_reads_at_the_estimated_odometry_pose(room):
    """A patch of pheromone 0.1-0.4 m ahead of where the robot believes it is (odometry
    offset by +1 m) and 1.1 m ahead of where it truly is: the sector sums it decides on
    are the numpy reference's at the estimate (at the truth they are 0), and they send
    it following."""
    sim = make_sim(room, ["localization.mode=odometry", "behaviour.follower_mode=reactive"],
                   start=(1.5, 1.0, 0.0))
    offset_odometry(sim, 1.0, 0.0)
    central = np.zeros((1, 1, *sim.map.frame.shape), np.float32)
    (y0, x0), (y1, x1) = cell(sim, 2.6, 0.8), cell(sim, 2.9, 1.2)
    central[0, 0, y0:y1 + 1, x0:x1 + 1] = 20.0
    sim.pheromone.central.from_numpy(central)
    rows = probe(sim)
    for _ in range(5):
        sim.step()
    for r in rows:
        at_est = reference_sums(sim, central, r["est"])
        np.testing.assert_allclose(r["sums"], at_est, rtol=1e-6)
        assert at_est.max() >= sim.scenario.behaviour.detection_threshold
        assert reference_sums(sim, central, r["true"]).max() == 0
    assert [r["state"] for r in rows] == [State.RANDOM_WALK] + [State.FOLLOW] * 4


@pytest.mark.slow
def test_the_pheromone_sensor_reads_at_the_amcl_estimate(room):
    """amcl restarted from a pose 0.36 m and 0.15 rad off the truth, on a random pheromone
    field: over 3 s (with filter updates in between) every decision's sector sums are the
    numpy reference's at amcl's estimate of that moment, not those at the true pose."""
    sim = make_sim(room, ["localization.mode=amcl", "behaviour.follower_mode=reactive",
                          "localization.update_min_d=0.02", "localization.update_min_a=0.05"],
                   start=(1.5, 1.0, 0.0), seed=2)
    true = sim.drive.poses()
    sim.drive.amcl.reset(true + np.array([0.3, -0.2, 0.15]), sim.drive.odometry_poses())
    rng = np.random.default_rng(7)
    central = rng.integers(0, 30, (1, 1, *sim.map.frame.shape)).astype(np.float32)
    sim.pheromone.central.from_numpy(central)
    rows = probe(sim)
    sim.run(3.0)
    assert sim.drive.amcl.updates[0, 0] >= 3  # the filter ran: estimates after updates
    for r in rows:
        np.testing.assert_allclose(r["sums"], reference_sums(sim, central, r["est"]),
                                   rtol=1e-6)
        assert not np.allclose(r["sums"], reference_sums(sim, central, r["true"]))
    err = [math.hypot(*(r["est"][:2] - r["true"][:2])) for r in rows]
    assert err[0] == pytest.approx(math.hypot(0.3, 0.2)) and min(err) < 0.1  # amcl corrects


# --- 4. the evaporation and broadcast schedule --------------------------------------------

# broadcast every 0.75 s, update every 1.0 s, at the first control step at or after each
# multiple (the schedule does not drift): by hand, t = 0.8, 1.5, 2.3, 3.0 and 1.0, 2.0, 3.0
SCHEDULE = ["pheromone.broadcast_period_s=0.75", "pheromone.update_period_s=1.0",
            "pheromone.evaporation=0.05", "pheromone.diffusion=0.05"]
BROADCASTS = {8, 15, 23, 30}  # control steps (t = step / 10)
UPDATES = {10, 20, 30}
STILL = ["robots.start_delay_s=1000"]  # the robot never starts: no motion, no deposits


def square(sim, x, y, half, value):
    H, W = sim.map.frame.shape
    out = np.zeros((1, 1, H, W), np.float32)
    iy, ix = cell(sim, x, y)
    out[0, 0, iy - half:iy + half + 1, ix - half:ix + half + 1] = value
    return out


@pytest.mark.parametrize("merge", ["accumulate", "latest"])
def test_maps_evaporate_and_broadcast_exactly_on_schedule(room, merge):
    """A deposit on the robot's local map at t = 0 and another at t = 1.6 s: every
    control step the central and local maps equal a numpy replay of the hand-derived
    schedule (evaporate at each update, then merge at each broadcast), and the central
    map changes exactly at the steps the schedule says, never in between."""
    sim = make_sim(room, SCHEDULE + STILL + [f"pheromone.merge={merge}"])
    free = sim.pheromone.free.to_numpy()
    pc = sim.scenario.pheromone
    first, second = square(sim, 1.5, 1.0, 2, 80.0), square(sim, 2.5, 0.8, 1, 90.0)
    local = first.copy()
    central = np.zeros_like(local)
    sim.pheromone.set_local(local)
    changed = []
    for k in range(1, 36):
        if k == 17:  # t = 1.6: a second deposit, after the broadcast at 1.5
            local = local + second
            sim.pheromone.set_local(sim.pheromone.local_numpy() + second)
        before = sim.pheromone.central_numpy()
        sim.step()
        assert sim.t == pytest.approx(k * DT)
        if k in UPDATES:
            if merge == "accumulate":
                central = ref.evaporate_diffuse(central, free, pc.evaporation, pc.diffusion,
                                                pc.update_period_s, pc.integer)
            else:
                local = ref.evaporate_diffuse(local, free, pc.evaporation, pc.diffusion,
                                              pc.update_period_s, pc.integer)
        if k in BROADCASTS:
            if merge == "accumulate":
                ref.accumulate(local, central, pc.integer)
            else:
                central = ref.merge(local)
        np.testing.assert_array_equal(sim.pheromone.central_numpy(), central[:, 0],
                                      err_msg=f"central map at step {k}")
        np.testing.assert_array_equal(sim.pheromone.local_numpy(), local,
                                      err_msg=f"local map at step {k}")
        if (sim.pheromone.central_numpy() != before).any():
            changed.append(k)
    if merge == "accumulate":
        # the first deposit arrives at 0.8, the second at 2.3; the central map itself
        # evaporates at 1.0, 2.0 and 3.0; the broadcast at 1.5 brings nothing new
        assert changed == [8, 10, 20, 23, 30]
        assert sim.pheromone.local_numpy().max() == 0  # sent maps are emptied
    else:
        # the central map is the sum of the local maps as of each broadcast only
        assert changed == [8, 15, 23, 30]
    assert sim.drive.poses()[0, 0, :2] == pytest.approx([1.2, 1.0], abs=1e-6)


@pytest.mark.parametrize("merge,period,first_broadcast", [
    ("accumulate", 0.75, 0.8), ("latest", 0.75, 0.8), ("accumulate", 1.0, 1.0),
    ("latest", 0.3, 0.3)])
def test_a_robot_senses_a_deposit_only_after_the_broadcast(room, merge, period,
                                                           first_broadcast):
    """Pheromone on the robot's own local map, all around it, is not seen until the
    central node broadcasts it: the robot walks until the first broadcast (the first
    control step at or after broadcast_period_s) and follows from the decision after."""
    sim = make_sim(room, [f"pheromone.merge={merge}", f"pheromone.broadcast_period_s={period}"])
    sim.pheromone.set_local(square(sim, 1.2, 1.0, 20, 10.0))  # 2 m x 2 m (walls cut)
    rows = probe(sim)
    sim.run(1.5)
    follow = [e["t"] for e in events(sim, "state") if e["state"] == State.FOLLOW.value]
    assert follow and follow[0] == pytest.approx(first_broadcast)
    for r in rows:
        seen = r["sums"].max() >= sim.scenario.behaviour.detection_threshold
        assert seen == (r["t"] >= first_broadcast - 1e-9), r["t"]
