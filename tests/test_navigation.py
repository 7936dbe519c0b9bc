"""move_base behaviour: reaching goals, timeouts, no path, recoveries, robots passing."""

import math

import numpy as np
import pytest

from taiphero.core.config import load_scenario
from taiphero.core.maps import load_ros_map
from taiphero.core.robot import FOOTPRINT
from taiphero.engine.drive import DriveSim
from taiphero.engine.goals import random_goals
from taiphero.robot import reference
from taiphero.robot.control_step import control_batch
from taiphero.robot.costmap import Costmap
from taiphero.robot.dwa import arcs
from taiphero.robot.move_base import Navigator, PlanRequest, Status
from taiphero.robot.nav_params import NavParams
from taiphero.world import starts, walls
from taiphero.world.arena import scenario_map


def drive_to_goals(m, home, n_goals, seed):
    start = starts.grid_start_poses(m, 1, home)
    sim = DriveSim(m, start, seed=seed)
    goals = random_goals(m, tuple(start[0, :2]), n_goals, seed)
    reached, deepest = 0, False
    for gx, gy in goals:
        sim.navs[0][0].set_goal(gx, gy, sim.t, timeout_s=120)
        while sim.navs[0][0].status is Status.ACTIVE:
            sim.step()
            deepest |= bool(walls.penetrates_wall(m, sim.physics.poses()[0]).any())
        pose = sim.physics.poses()[0][0]
        if sim.navs[0][0].status is Status.SUCCEEDED:
            assert math.hypot(pose[0] - gx, pose[1] - gy) <= 0.05 + 1e-9
            reached += 1
    return reached, deepest


@pytest.mark.slow
@pytest.mark.parametrize("name", ["one", "two"])
def test_reaches_50_random_goals_in_builtin_arenas(name):
    sc = load_scenario(name)
    reached, deep = drive_to_goals(scenario_map(sc), (sc.home.x, sc.home.y), 50, seed=3)
    assert reached == 50
    assert not deep  # no footprint more than 2 cm into a wall, at any step


@pytest.mark.slow
def test_reaches_50_random_goals_in_turtlebot3_world(shared_maps_dir):
    m = load_ros_map(shared_maps_dir / "turtlebot3_world.yaml")
    reached, deep = drive_to_goals(m, (-2.0, -0.5), 50, seed=4)
    assert reached == 50
    assert not deep


def test_two_robots_crossing_in_the_corridor_both_arrive():
    m = scenario_map(load_scenario("two"))
    a, b = (3.3, 2.2, math.pi / 2), (3.3, 5.2, -math.pi / 2)  # the corridor: x 2.8..3.8
    sim = DriveSim(m, [a, b], seed=5)
    sim.navs[0][0].set_goal(3.3, 5.2, 0.0, timeout_s=120)
    sim.navs[0][1].set_goal(3.3, 2.2, 0.0, timeout_s=120)
    saw_other = False
    while any(n.status is Status.ACTIVE for n in sim.navs[0]):
        sim.step()
        p = sim.physics.poses()[0]
        assert not walls.penetrates_wall(m, p).any()
        gap = math.hypot(*(p[0, :2] - p[1, :2]))
        if sim.steps % sim.scan_every == 1 and gap < 2.0:
            # robot 0's beam toward robot 1 ends near robot 1, not at a wall behind it
            bearing = math.atan2(p[1, 1] - p[0, 1], p[1, 0] - p[0, 0]) - p[0, 2]
            k = round((bearing % (2 * math.pi)) / (2 * math.pi) * 360) % 360
            saw_other |= abs(float(sim.ranges[0, 0, k]) - gap) < 0.15
    assert [n.status for n in sim.navs[0]] == [Status.SUCCEEDED, Status.SUCCEEDED]
    assert saw_other


def test_the_true_poses_follow_every_step_and_placement():
    """DriveSim.poses() is read once per physics state: it is each world's physics
    poses after every step and every set_pose, and read-only (a step shares it)."""
    m = scenario_map(load_scenario("one"))
    sim = DriveSim(m, [[(0.6, 0.6, 0.0)], [(1.5, 1.0, 1.0)]], seeds=[0, 1])
    for nav, goal in zip((sim.navs[0][0], sim.navs[1][0]), ((3.0, 2.0), (4.0, 1.0)),
                         strict=True):
        nav.set_goal(*goal, 0.0)
    for _ in range(5):
        before = sim.poses().copy()
        sim.step()
        now = sim.poses()
        np.testing.assert_array_equal(now, sim.physics.poses())
        assert (now != before).any()
    with pytest.raises(ValueError):
        now[0, 0, 0] = 0.0
    sim.physics.set_pose(1, 0, 2.0, 2.0, 0.5)
    np.testing.assert_array_equal(sim.poses()[1, 0], (2.0, 2.0, 0.5))
    np.testing.assert_array_equal(sim.poses()[0], now[0])


def test_unreachable_goal_and_timeout_are_reported():
    m = scenario_map(load_scenario("one"))
    sim = DriveSim(m, [(0.6, 0.6, 0.0)])
    nav = sim.navs[0][0]
    nav.set_goal(3.0, 0.0, 0.0)  # on the bottom wall: the map itself blocks it
    sim.run_until_done(10)
    # aborted at the first control step (t = 0), without waiting for planner patience
    assert (nav.status, nav.reason) == (Status.ABORTED, "no path")
    assert sim.steps == 1 and sim.t == pytest.approx(0.1)
    start = sim.physics.poses()[0][0].copy()
    np.testing.assert_allclose(start[:2], (0.6, 0.6), atol=0.01)  # it stood still
    nav.set_goal(6.0, 3.5, sim.t, timeout_s=3.0)  # 6.2 m away: 3 s are not enough
    sim.run_until_done(10)
    assert (nav.status, nav.reason) == (Status.ABORTED, "timeout")
    # the deadline is t = 0.1 + 3.0 = 3.1 s: the control step at 3.1 s (the 32nd) aborts
    assert sim.steps == 32 and sim.t == pytest.approx(3.2)
    pose = sim.physics.poses()[0][0]
    before, after = (math.hypot(6.0 - p[0], 3.5 - p[1]) for p in (start, pose))
    # it drove toward the goal meanwhile (at most 0.22 m/s for 3 s), far from arriving
    assert 0.2 < before - after <= 0.22 * 3.1 + 1e-6 and after > 5.0


def test_stuck_robot_recovers_then_aborts():
    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m), NavParams(patience_s=1.0, max_recoveries=2))
    nav.set_goal(5.0, 3.0, 0.0, timeout_s=1000)
    pose, t, commands = np.array([2.0, 2.0, 0.0]), 0.0, []
    # a ring of sensed obstacles 0.3 m around the robot: no arc is valid
    ang = np.linspace(0, 2 * math.pi, 360, endpoint=False)
    ranges = np.full(360, 0.3)
    while nav.status is Status.ACTIVE and t < 200:
        reference.observe(nav, pose, ranges, ang, 3.5)
        commands.append(reference.control(nav, pose, (0.0, 0.0), t))
        t += 0.1  # the robot never moves
    cmds = np.array(commands)
    assert nav.status is Status.ABORTED and nav.reason.startswith("stuck")
    rotating = (cmds[:, 0] == 0) & (cmds[:, 1] == nav.p.rotate_speed)
    starts = np.flatnonzero(rotating[1:] & ~rotating[:-1]) + 1
    assert len(starts) == 2  # one full in-place turn per recovery, then it gave up
    assert rotating.sum() >= 2 * 60
    assert (cmds[:, 0] < 0).sum() == 0  # no backing off into the ring behind it
    # it was stuck all along, to within the steps where a phase begins or ends
    assert nav.stuck_time_s == pytest.approx(0.1 * len(cmds), abs=0.35)


def test_controller_respects_limits_and_slows_near_obstacles():
    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m))
    nav.set_goal(6.0, 2.3, 0.0)
    pose = np.array([1.0, 2.3, 0.0])
    ang = np.arange(360) * (2 * math.pi / 360)
    reference.observe(nav, pose, np.full(360, np.inf), ang, 3.5)
    v, w = reference.control(nav, pose, (0.2, 0.0), 0.0)
    assert 0.15 < v <= 0.22 + 1e-12 and abs(w) <= 2.75  # v_lo + (v_hi - v_lo) x 1 rounds
    ahead = np.abs((ang + math.pi) % (2 * math.pi) - math.pi) < 0.3
    reference.observe(nav, pose, np.where(ahead, 0.25, np.inf), ang, 3.5)
    v_near, _ = reference.control(nav, pose, (0.2, 0.0), 0.1)
    assert v_near < 0.1


def test_arcs_are_unicycle_motion():
    x, y, th = arcs(np.array([0.2, 0.2]), np.array([0.0, 1.0]), np.array([1.0]))
    assert (x[0, 0], y[0, 0], th[0, 0]) == pytest.approx((0.2, 0.0, 0.0))
    assert (x[1, 0], y[1, 0]) == pytest.approx((0.2 * math.sin(1.0), 0.2 * (1 - math.cos(1.0))))


@pytest.mark.slow
def test_navigating_on_odometry_drifts_and_truth_does_not():
    from taiphero.engine.goals import goal_run

    sc = load_scenario("one")
    m = scenario_map(sc)
    truth = goal_run(m, (sc.home.x, sc.home.y), 1, 3, seed=2)
    odom = goal_run(m, (sc.home.x, sc.home.y), 1, 3, seed=2, localization="odometry")
    assert all(r["estimate_error_m"] == 0 for r in truth)
    assert all(r["final_error_m"] <= 0.05 for r in truth)
    # the robot believes it arrived; the truth is elsewhere, and more so over time
    assert odom[-1]["estimate_error_m"] > 0.05
    assert odom[-1]["final_error_m"] > 0.05
    assert abs(odom[-1]["final_error_m"] - odom[-1]["estimate_error_m"]) < 0.06
    again = goal_run(m, (sc.home.x, sc.home.y), 1, 3, seed=2, localization="odometry")
    assert again == odom  # seeded: the same drift


def test_a_robot_in_a_walls_inflated_zone_still_plans_and_drives_out():
    m = scenario_map(load_scenario("one"))
    wide = NavParams(inscribed_radius=0.105)  # an inscribed zone wider than a cell
    nav = Navigator(Costmap(m, inscribed_radius=0.105), wide)
    pose = np.array([3.0, 0.12, math.pi / 2])  # 12 cm from the bottom wall: inscribed zone
    assert int(nav.costmap.cost_at(pose[0], pose[1])) >= 253
    nav.set_goal(3.0, 2.0, 0.0)
    v, w = reference.control(nav, pose, (0.0, 0.0), 0.0)
    assert nav.status is Status.ACTIVE and nav.path is not None
    assert v > 0  # the escape arc: straight out, into the room
    sim = DriveSim(m, [(3.0, 0.13, math.pi / 2)], nav=wide)
    sim.navs[0][0].set_goal(3.0, 2.0, 0.0, timeout_s=30)
    sim.run_until_done(30)
    assert sim.navs[0][0].status is Status.SUCCEEDED


def test_a_robot_that_believes_it_is_in_a_wall_may_drive_out():
    """amcl off by a few cm in a crowd: the estimate lies in a wall cell. Every arc
    would start in a lethal cell, so none may be refused for it."""
    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m))
    pose = np.array([3.0, -0.01, math.pi / 2])  # the bottom wall's cells
    assert int(nav.costmap.cost_at(pose[0], pose[1])) == 254
    nav.set_goal(3.0, 2.0, 0.0)
    v, _ = reference.control(nav, pose, (0.0, 0.0), 0.0)
    assert nav.status is Status.ACTIVE and v > 0


def bottom_wall_face(m, x: float) -> float:
    """The y of the bottom wall's inner face at x, from the costmap's lethal cells."""
    f = m.frame
    ix, _ = f.cell_of(x, 0.0)
    rows = np.flatnonzero(Costmap(m).static_lethal[:, int(ix)])
    return float(f.cell_center(int(ix), int(rows[rows < f.height // 2].max()))[1]
                 + f.resolution / 2)


def test_footprint_check_refuses_swinging_the_rear_into_a_wall():
    """DWA's footprint check: a Burger driving along a wall with its side 2 cm off it
    may go on straight, but not turn toward the wall on the spot (its rear corner, 0.148
    m from the centre, would sweep into the wall); its centre's cells are free either
    way. The kernel and the numpy scoring agree."""
    from taiphero.robot.dwa import Step, best_arcs

    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m))
    y = bottom_wall_face(m, 3.0) + 0.02 + 0.105  # the wall's face, 2 cm, half the width
    nav.set_goal(5.0, y, 0.0)
    reference.control(nav, np.array([3.0, y, 0.0]), (0.0, 0.0), 0.0)  # plans
    # rotation only, counter-clockwise: the rear right corner swings down into the wall
    q = nav._query(Step(3.0, y, 0.0, 0.0, 0.0, 0.1))
    spin = q._replace(row=(*q.row[:3], 0.0, 0.0, 1.7, 2.0, *q.row[7:]))
    assert reference.best_arc(nav, spin) is None and best_arcs([nav], [spin]) == [None]
    # the same without the footprint check: the centre's cells alone allow it
    nav.footprint_cost = 300.0
    assert reference.best_arc(nav, spin) is not None
    nav.footprint_cost = Navigator(Costmap(m)).footprint_cost
    # straight on along the wall is fine
    ahead = q._replace(row=(*q.row[:3], 0.1, 0.2, -0.05, 0.05, *q.row[7:]))
    got = reference.best_arc(nav, ahead)
    assert got is not None and got[0] > 0 and best_arcs([nav], [ahead]) == [got]


def test_a_robot_nose_to_a_wall_backs_away():
    """turtlebot3's DWA samples down to min_vel_x -0.22: a Burger facing a wall 2 cm
    off, its goal behind it, can neither drive on nor turn on the spot (its corners
    would swing into the wall), so the best arc backs away (the kernel and the numpy
    scoring agree), and it drives to its goal without a moment stuck. With
    min_vel_x 0 it stands until move_base's no-progress recovery backs it off."""
    from taiphero.robot.dwa import Step, best_arcs

    m = scenario_map(load_scenario("one"))
    y = bottom_wall_face(m, 3.0) + 0.02 + float(FOOTPRINT[:, 0].max())  # front 2 cm off
    nav = Navigator(Costmap(m))
    nav.set_goal(3.0, 2.0, 0.0)
    reference.control(nav, np.array([3.0, y, -math.pi / 2]), (0.0, 0.0), 0.0)  # plans
    q = nav._query(Step(3.0, y, -math.pi / 2, 0.0, 0.0, 0.1))
    got = reference.best_arc(nav, q)
    assert best_arcs([nav], [q]) == [got] and got[0] < 0
    stuck = {}
    for min_v in (-0.22, 0.0):
        sim = DriveSim(m, [(3.0, y, -math.pi / 2)], nav=NavParams(min_v=min_v))
        sim.navs[0][0].set_goal(3.0, 2.0, 0.0, timeout_s=60)
        sim.run_until_done(60)
        assert sim.navs[0][0].status is Status.SUCCEEDED
        stuck[min_v] = sim.navs[0][0].stuck_time_s
    assert stuck[-0.22] == 0.0
    assert stuck[0.0] >= 10.0  # the oscillation timeout's window, then the recovery


def test_a_window_across_zero_samples_standing_still():
    """DWA's velocity iterator puts a 0 between the negative and positive samples: a
    robot at rest whose window spans -0.22..0.22 may turn (nearly) on the spot toward a
    goal straight behind it in an open room, at a turn rate of at least min_vel_theta
    (1.37 rad/s); turning slower, it may not stand or creep (|v| < min_vel_trans
    0.11), as DWA's trajectory generator refuses it, and the best arc drives. The kernel
    and the numpy scoring agree."""
    from taiphero.robot.dwa import Step, best_arcs

    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m))
    nav.set_goal(1.0, 2.3, 0.0)
    pose = np.array([3.0, 2.3, 0.0])
    reference.control(nav, pose, (0.0, 0.0), 0.0)
    q = nav._query(Step(3.0, 2.3, 0.0, 0.0, 0.0, 0.1))
    assert q.row[3] < 0 < q.row[4]
    for w, spins in ((1.5, True), (-1.5, True), (1.0, False), (-1.0, False)):
        at = q._replace(row=(*q.row[:5], w, w, *q.row[7:]))
        got = reference.best_arc(nav, at)
        assert best_arcs([nav], [at]) == [got]
        assert (abs(got[0]) < nav.p.min_vel_trans) is spins, (w, got)
    assert best_arcs([nav], [q]) == [reference.best_arc(nav, q)]


def test_dwa_refuses_every_sample_slower_than_both_minimums():
    """min_vel_trans 0.11 and min_vel_theta 1.37 (dwa_local_planner_params_burger): a
    window holding only slow samples has no valid arc (the robot stops, and move_base
    counts it toward its patience), where with both minimums 0 it creeps."""
    from taiphero.robot.dwa import Step, best_arcs

    m = scenario_map(load_scenario("one"))
    for mins, valid in (((0.11, 1.37), False), ((0.0, 0.0), True)):
        nav = Navigator(Costmap(m), params=NavParams(min_vel_trans=mins[0],
                                                     min_vel_theta=mins[1]))
        nav.set_goal(4.0, 2.3, 0.0)
        reference.control(nav, np.array([3.0, 2.3, 0.0]), (0.0, 0.0), 0.0)
        q = nav._query(Step(3.0, 2.3, 0.0, 0.0, 0.0, 0.1))
        slow = q._replace(row=(*q.row[:3], 0.0, 0.1, -1.0, 1.0, *q.row[7:]))
        got = reference.best_arc(nav, slow)
        assert best_arcs([nav], [slow]) == [got]
        assert (got is not None) is valid, (mins, got)


def test_near_its_goal_a_robot_drives_on_instead_of_backing_off():
    """DWAPlanner drops its alignment costs within forward_point_distance of the goal:
    a robot at 0.11 m/s (DWA's least speed) 8 cm short of its goal, straight ahead,
    drives on; scoring the nose's heading there (align_off_near_goal false), every
    forward arc overshoots and faces back, and the best arc reverses: the forward-back
    oscillation that stalled robots at their goals' doorstep. Kernel and numpy agree."""
    from taiphero.robot.dwa import Step, best_arcs

    m = scenario_map(load_scenario("one"))
    for off, forward in ((True, True), (False, False)):
        nav = Navigator(Costmap(m), params=NavParams(align_off_near_goal=off))
        nav.set_goal(3.08, 2.3, 0.0)
        reference.control(nav, np.array([3.0, 2.3, 0.0]), (0.0, 0.0), 0.0)
        q = nav._query(Step(3.0, 2.3, 0.0, 0.11, 0.0, 0.1))
        got = reference.best_arc(nav, q)
        assert best_arcs([nav], [q]) == [got]
        assert (got[0] > 0) is forward, (off, got)


def test_levy_goal_leaves_an_inflated_zone():
    from taiphero.foraging import levy

    m = scenario_map(load_scenario("one"))
    cm = Costmap(m)

    def fits(xs, ys):
        return cm.cost_at(xs, ys) < 253

    gen = np.random.default_rng(0)
    goals = [levy.levy_goal(gen, 3.0, 0.12, fits, 2.0, 0.2, 5.0, 0.05) for _ in range(20)]
    assert all(fits(np.array([g[0]]), np.array([g[1]]))[0] for g in goals)
    assert all(math.hypot(g[0] - 3.0, g[1] - 0.12) >= 0.2 - 1e-9 for g in goals)


def test_arc_kernel_scores_as_numpy():
    """kernels.arcs.best_arcs (all robots in one launch) picks the same (v, w) as the
    numpy scoring for each robot, on its own costmap, with sensed obstacles, poses
    near walls and in inscribed cells, carrots anywhere and windows at any speed."""
    from taiphero.robot.costmap import CostmapStack, costmap_stack
    from taiphero.robot.dwa import Step, best_arcs

    occ = scenario_map(load_scenario("two"))
    gen = np.random.default_rng(0)
    layers = CostmapStack(1, 3, occ.frame.shape)
    stacked = layers.cost[0]
    navs = []
    for i in range(3):
        cm = Costmap(occ, stack=layers, at=(0, i))
        cm.sensed[gen.random(cm.shape) < 0.01] = True
        cm.update()
        nav = Navigator(cm)
        nav.goal = (5.0, 5.0)
        navs.append(nav)
    stack, which = costmap_stack([navs[2].costmap, navs[0].costmap])
    assert stack.base is layers.cost and which.tolist() == [2, 0]  # views: no copy
    fy, fx = np.nonzero(stacked[0] <= 253)
    queries, owners = [], []
    for k in range(600):
        nav = navs[k % 3]
        j = gen.integers(len(fy))
        x, y = occ.frame.cell_center(fx[j], fy[j]) + gen.uniform(-0.02, 0.02, 2)
        nav.front_clearance = gen.uniform(0.0, 3.0)
        nav.path = np.array([[x, y], [x + gen.uniform(-1, 1), y + gen.uniform(-1, 1)]])
        queries.append(nav._query(Step(float(x), float(y), gen.uniform(-4, 4),
                                       gen.uniform(0, 0.22), gen.uniform(-2.8, 2.8), 0.0)))
        owners.append(nav)
    got = best_arcs(owners, queries)
    want = [reference.best_arc(nav, q) for nav, q in zip(owners, queries, strict=True)]
    assert got == want
    assert any(w is None for w in want) and sum(w is not None for w in want) > 500


def test_a_failed_plan_is_retried_with_patience_then_the_costmap_cleared():
    """move_base's planner patience: boxed in by sensed obstacles (other robots, say),
    the robot stands and replans at 5 Hz for 5 s, then clears its costmap and drives."""
    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m))
    pose = np.array([2.0, 2.0, 0.0])
    ang = np.linspace(0, 2 * math.pi, 360, endpoint=False)
    reference.observe(nav, pose, np.full(360, 1.0), ang, 3.5)  # a closed ring of marks 1 m around
    nav.set_goal(5.0, 3.0, 0.0, timeout_s=1000)
    tried = []
    prepare = nav._prepare_plan  # every plan, batched or not, begins here
    nav._prepare_plan = lambda x, y, t: tried.append(t) or prepare(x, y, t)
    cmds = [reference.control(nav, pose, (0.0, 0.0), k / 10) for k in range(51)]  # 0 .. 5 s
    assert all(c == (0.0, 0.0) for c in cmds[:-1]) and nav.status is Status.ACTIVE
    np.testing.assert_allclose(np.diff(tried[:-1]), 0.2)  # the retries, at 5 Hz
    assert tried[-1] == tried[-2] == 5.0  # the last retry fails, the cleared map's plan works
    assert cmds[-1] != (0.0, 0.0) and not nav.costmap.sensed.any()
    assert nav.stuck_time_s == pytest.approx(5.0)


def test_a_batch_of_navigators_steps_each_as_it_would_alone(monkeypatch):
    """control_batch runs every robot's searches, scorings, fresh plans (no valid arc)
    and last plans (planner patience spent) in shared launches; each robot must get
    the commands and outcome it gets when stepped alone."""
    from taiphero.robot import control_step

    m = scenario_map(load_scenario("one"))
    ang = np.linspace(0, 2 * math.pi, 360, endpoint=False)
    # boxed in by marks 1 m around (patience, then the last plan), ringed at 0.3 m at
    # every scan (recoveries), free (plans and drives), and one without a goal
    cases = [((2.0, 2.0, 0.0), 1.0, (5.0, 3.0)), ((2.0, 2.0, 0.0), 0.3, (5.0, 3.0)),
             ((1.0, 2.3, 0.0), np.inf, (6.0, 2.3)), ((1.0, 1.0, 0.0), np.inf, None)]
    # the free robot finds no valid arc at every 10th step's first scoring, as a robot
    # meeting another does: move_base's fresh plan and second scoring follow
    blind: set = set()
    scored = control_step.best_arcs

    def best_arcs(navs, queries):
        out = scored(navs, queries)
        hidden = [k for k, nav in enumerate(navs) if id(nav) in blind]
        for k in hidden:
            blind.discard(id(navs[k]))
            out[k] = None
        return out

    monkeypatch.setattr(control_step, "best_arcs", best_arcs)
    seen = {"fresh": 0, "last": 0}
    fresh, no_path = Navigator.fresh_plan, Navigator._no_path

    def counting_fresh(self, query, cmd):
        request = fresh(self, query, cmd)
        seen["fresh"] += request is not None
        return request

    def counting_no_path(self, step):
        out = no_path(self, step)
        seen["last"] += isinstance(out, PlanRequest)
        return out

    monkeypatch.setattr(Navigator, "fresh_plan", counting_fresh)
    monkeypatch.setattr(Navigator, "_no_path", counting_no_path)

    def fleet():
        navs = []
        for _, _, goal in cases:
            nav = Navigator(Costmap(m), NavParams(patience_s=1.0, max_recoveries=1))
            if goal is not None:
                nav.set_goal(*goal, 0.0, timeout_s=1000)
            navs.append(nav)
        return navs

    def observe(navs, k):
        for nav, (pose, ring, _) in zip(navs, cases, strict=True):
            if k == 0 or ring < 1.0:
                reference.observe(nav, np.array(pose), np.full(360, ring), ang, 3.5)
        if k % 10 == 5:
            blind.add(id(navs[2]))

    together, alone = fleet(), fleet()
    for k in range(120):  # 12 s; the robots do not move
        t = k / 10
        observe(together, k)
        batched = control_batch(together, [
            nav.begin_control(np.array(pose), (0.0, 0.0), t)
            for nav, (pose, _, _) in zip(together, cases, strict=True)])
        observe(alone, k)
        single = [reference.control(nav, np.array(pose), (0.0, 0.0), t)
                  for nav, (pose, _, _) in zip(alone, cases, strict=True)]
        assert batched == single, t
    assert seen["fresh"] >= 2 * 10 and seen["last"] >= 2, seen  # both extra rounds ran
    for a, b in zip(together, alone, strict=True):
        assert (a.status, a.reason, a.stuck_time_s) == (b.status, b.reason, b.stuck_time_s)
    assert together[3].status is Status.IDLE


def test_no_search_runs_toward_a_goal_the_costmap_blocks():
    """A goal inside a sensed obstacle's inscribed zone (another robot parked on it):
    the plan is skipped, as a full search would find no path either, and the robot
    waits with planner patience instead of aborting (the map itself does not block it)."""
    from taiphero.robot.dstar_lite import DStarLite

    m = scenario_map(load_scenario("one"))
    nav = Navigator(Costmap(m))
    ix, iy = (int(v) for v in m.frame.cell_of(5.0, 3.0))
    nav.costmap.sensed[iy - 2:iy + 3, ix - 2:ix + 3] = True  # a robot's size
    nav.costmap.update()
    nav.set_goal(5.0, 3.0, 0.0, timeout_s=100)
    assert nav._prepare_plan(1.0, 1.0, 0.0) is None and nav.path is None
    cost = nav.costmap.traversal_cost()
    assert DStarLite(cost, nav._free_goal()).plan(nav._free_start(1.0, 1.0)) is None
    assert reference.control(nav, np.array([1.0, 1.0, 0.0]), (0.0, 0.0), 0.0) == (0.0, 0.0)
    assert nav.status is Status.ACTIVE and nav._no_path_since == 0.0


def test_smoothed_paths_are_shorter_and_still_reach_their_goals():
    """path_smoothing "line_of_sight": move_base's path across scenario one's room is
    shorter than D* Lite's 8-connected one (5.72 m against 6.15 m; the straight line is
    5.68 m), and the robot still arrives within the goal tolerance without entering a
    wall."""
    from taiphero.robot.path_tracking import along_path

    m = scenario_map(load_scenario("one"))
    lengths = {}
    for mode in ("none", "line_of_sight"):
        params = NavParams(path_smoothing=mode)
        sim = DriveSim(m, [(0.9, 0.9, 0.0)], nav=params, seed=2)
        nav = sim.navs[0][0]
        nav.set_goal(5.9, 3.6, sim.t, timeout_s=120)
        sim.step()
        lengths[mode] = float(along_path(nav.path)[-1])
        while nav.status is Status.ACTIVE:
            sim.step()
            assert not walls.penetrates_wall(m, sim.physics.poses()[0]).any()
        assert nav.status is Status.SUCCEEDED
        pose = sim.physics.poses()[0][0]
        assert math.hypot(pose[0] - 5.9, pose[1] - 3.6) <= 0.05 + 1e-9
    assert lengths["line_of_sight"] < 0.95 * lengths["none"]
    assert math.hypot(5.0, 2.7) <= lengths["line_of_sight"] < math.hypot(5.0, 2.7) + 0.1
