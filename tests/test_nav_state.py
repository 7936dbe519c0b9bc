"""The goal lifecycle as arrays (taiphero.robot.nav_state, control_step.control_state)
against the navigator's own step (Navigator.begin_control through control_all)."""

import math

import numpy as np
import pytest

from taiphero.core.config import load_scenario
from taiphero.engine import drive
from taiphero.engine.drive import DriveSim
from taiphero.robot.control_step import control_all
from taiphero.robot.costmap import Costmap
from taiphero.robot.move_base import Navigator, Status
from taiphero.robot.nav_params import NavParams
from taiphero.robot.nav_state import NavState
from taiphero.robot.recovery import recovery_command
from taiphero.world.arena import scenario_map


def test_recovery_commands_drop_ended_phases_as_recovery_command_does():
    rng = np.random.default_rng(3)
    st = NavState(40)
    lists = []
    for row in range(40):
        k = int(rng.integers(0, 3))
        until = np.sort(rng.uniform(0.0, 4.0, k))
        phases = [(float(u), float(rng.normal()), float(rng.normal())) for u in until]
        st.phases[row, :k] = np.reshape(phases, (k, 3))
        st.n_phases[row] = k
        lists.append(phases)
    for t in (0.5, 1.5, 2.5, 3.9, 5.0):
        rows = np.arange(0, 40, 2) if t < 2 else np.arange(40)
        got = st.recovery_commands(rows, t)
        want = [recovery_command(lists[r], t) for r in rows]
        np.testing.assert_array_equal(got, np.array(want))
        assert st.n_phases[rows].tolist() == [len(lists[r]) for r in rows]


def test_a_navigator_reads_and_writes_its_own_row():
    m = scenario_map(load_scenario("one"))
    st = NavState(3)
    nav = Navigator(Costmap(m), state=(st, 1))
    assert nav.status is Status.IDLE and nav.goal is None and nav._anchor is None
    nav.set_goal(2.0, 1.5, 10.0, timeout_s=5.0, tolerance=0.2)
    assert st.status.tolist() == [0, 1, 0]
    assert nav.goal == (2.0, 1.5) and nav.deadline == 15.0 and nav.tolerance == 0.2
    np.testing.assert_array_equal(st.goal[[0, 2]], np.nan)
    nav._recovery = [(11.0, 0.0, 1.0), (12.5, -0.1, 0.0)]
    assert nav._recovery_command(11.0) == (-0.1, 0.0)
    assert nav._recovery == [(12.5, -0.1, 0.0)] and st.n_phases.tolist() == [0, 1, 0]
    nav.cancel()
    assert nav.goal is None and nav.status is Status.IDLE


def _lockstep(control, seed: int):
    """A crowded batch of two worlds driven to random goals with short timeouts; yields
    the simulation after each step. control: the control step drive uses."""
    m = scenario_map(load_scenario("one"))
    start = [[(0.4 + 0.3 * i, 0.45 + 0.1 * (i % 2), 0.3 * i) for i in range(4)],
             [(3.0 + 0.3 * i, 1.2, math.pi / 2) for i in range(4)]]
    old = drive.control_state
    drive.control_state = control
    try:
        sim = DriveSim(m, start, seeds=[seed, seed + 1], nav=NavParams(
            patience_s=1.0, max_recoveries=2, oscillation_timeout_s=4.0))
        rng = np.random.default_rng(seed)
        x0, y0, x1, y1 = m.frame.bounds()
        for _ in range(450):
            for navs in sim.navs:
                for nav in navs:
                    if nav.status is not Status.ACTIVE and rng.random() < 0.3:
                        # anywhere, walls and the crowd at home included
                        gx, gy = rng.uniform(x0, x1), rng.uniform(y0, y1)
                        if rng.random() < 0.3:
                            gx, gy = 0.6 + rng.normal(0, 0.2), 0.6 + rng.normal(0, 0.2)
                        nav.set_goal(gx, gy, sim.t, timeout_s=float(rng.uniform(3, 30)))
            sim.step()
            yield sim
    finally:
        drive.control_state = old


def _scalar(navs, rows, poses, velocities, t, tracks, costs):
    return np.array(control_all(navs, list(poses), list(velocities), t),
                    np.float64).reshape(-1, 2)


@pytest.mark.slow
def test_the_array_step_equals_every_navigators_own_step():
    fields = ["status", "goal", "tolerance", "deadline", "next_plan", "recoveries",
              "invalid_since", "no_path_since", "anchor", "stuck_time_s", "stuck_at_anchor",
              "phases", "n_phases", "has_path"]
    reasons, seen = set(), np.zeros(3, int)
    for a, b in zip(_lockstep(drive.control_state, 7), _lockstep(_scalar, 7), strict=True):
        st = a.nav_state
        seen += [(st.n_phases > 0).sum(), (~np.isnan(st.invalid_since)).sum(),
                 (~np.isnan(st.no_path_since)).sum()]
        np.testing.assert_array_equal(a.poses(), b.poses())
        for f in fields:
            np.testing.assert_array_equal(getattr(a.nav_state, f), getattr(b.nav_state, f),
                                          err_msg=f"{f} at t = {a.t:g}")
        for na, nb in zip(a._navs_flat, b._navs_flat, strict=True):
            assert na.reason == nb.reason
            reasons.add(na.reason.split(" (")[0])
    # goals ended every way, and robots recovered, found no valid arc and retried plans
    assert {"goal reached", "timeout", "no path"} <= reasons
    assert (seen > 10).all(), seen
