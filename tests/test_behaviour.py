"""The behaviour nodes one by one: state machine, Levy walk, follower, resource sensor."""

import math

import numpy as np
import pytest

from taiphero.core.config import Resource
from taiphero.foraging import follower, levy
from taiphero.foraging.controller import State, transition
from taiphero.foraging.resources import ResourceMap

S = State


@pytest.mark.parametrize("state,resource,pheromone,home,expect", [
    (S.IDLE, -1, False, True, S.RANDOM_WALK),
    (S.RANDOM_WALK, -1, False, False, S.RANDOM_WALK),
    (S.RANDOM_WALK, 0, False, False, S.DRIVE_HOME),
    (S.RANDOM_WALK, -1, True, False, S.FOLLOW),
    (S.RANDOM_WALK, 1, True, False, S.DRIVE_HOME),  # a resource wins over pheromone
    (S.FOLLOW, -1, True, False, S.FOLLOW),
    (S.FOLLOW, -1, False, False, S.RANDOM_WALK),  # the trail is lost
    (S.FOLLOW, 0, True, False, S.DRIVE_HOME),
    (S.DRIVE_HOME, 0, True, False, S.DRIVE_HOME),  # carrying: nothing else matters
    (S.DRIVE_HOME, -1, True, True, S.RANDOM_WALK),  # home: deliver, walk again
    (S.RANDOM_WALK, -1, False, True, S.RANDOM_WALK),
])
def test_fsm_transitions(state, resource, pheromone, home, expect):
    assert transition(state, resource, pheromone, home) is expect


@pytest.mark.parametrize("state,resource,pheromone,expect", [
    (S.FOLLOW, -1, False, S.FOLLOW),  # the trail is lost, but the goal runs to its end
    (S.FOLLOW, -1, True, S.FOLLOW),
    (S.FOLLOW, 0, False, S.DRIVE_HOME),  # a resource still ends it at once
    (S.RANDOM_WALK, -1, False, S.RANDOM_WALK),  # only a follower goal is held to its end
])
def test_a_follower_goal_under_way_outlasts_the_lost_trail(state, resource, pheromone, expect):
    assert transition(state, resource, pheromone, False, following=True) is expect


@pytest.mark.parametrize("state,resource,home,expect", [
    (S.IDLE, -1, True, S.TO_RESOURCE),
    (S.TO_RESOURCE, -1, False, S.TO_RESOURCE),
    (S.TO_RESOURCE, 1, False, S.TO_RESOURCE),  # not the baseline's resource
    (S.TO_RESOURCE, 0, False, S.DRIVE_HOME),
    (S.DRIVE_HOME, 0, True, S.TO_RESOURCE),
])
def test_baseline_shuttles(state, resource, home, expect):
    assert transition(state, resource, True, home, baseline=True, target=0) is expect


def test_levy_steps_follow_the_truncated_power_law():
    gen = np.random.default_rng(1)
    steps = np.array([levy.levy_step(gen, 2.0, 0.2, 5.0) for _ in range(20000)])
    assert steps.min() >= 0.2 and steps.max() <= 5.0
    # mu = 2: P(l > x) = (x^-1 - 5^-1) / (0.2^-1 - 5^-1) for the truncated Pareto
    for x in (0.4, 1.0, 2.0):
        expect = (1 / x - 1 / 5) / (1 / 0.2 - 1 / 5)
        assert (steps > x).mean() == pytest.approx(expect, abs=0.01)


def test_levy_goals_stay_in_free_space():
    gen = np.random.default_rng(2)

    def inside(xs, ys):
        return (np.abs(xs) < 1.0) & (np.abs(ys) < 1.0)

    for _ in range(200):
        gx, gy = levy.levy_goal(gen, 0.0, 0.0, inside, 2.0, 0.2, 5.0, 0.05)
        assert inside(np.array([gx]), np.array([gy]))[0]
    directions = [math.atan2(*levy.levy_goal(gen, 0.0, 0.0, inside, 2.0, 0.2, 5.0, 0.05)[::-1])
                  for _ in range(400)]
    assert np.histogram(directions, bins=4, range=(-math.pi, math.pi))[0].min() > 60


def test_levy_goals_behind_a_wall_stay_where_the_step_ends():
    """A free end behind a wall is the goal (the planner goes round); an end in the wall
    or outside the arena is pulled back before the wall."""
    gen = np.random.default_rng(3)

    def room(xs, ys):  # two rooms side by side, a wall at x = 1 (0.95..1.05)
        return (np.abs(ys) < 3.0) & (np.abs(xs) < 3.0) & (np.abs(xs - 1.0) > 0.05)

    beyond = pulled = 0
    for _ in range(400):
        gx, gy = levy.levy_goal(gen, 0.0, 0.0, room, 2.0, 0.2, 5.0, 0.05)
        assert room(np.array([gx]), np.array([gy]))[0]
        beyond += gx > 1.05
        pulled += 0.9 < gx < 0.95
    assert beyond > 5 and pulled > 0  # (a step longer than 1 m toward +x: about 1 in 15)


def test_redrawn_walk_steps_end_only_where_they_are_free():
    """walk_blocked_end "redraw": a step whose end is blocked is drawn again, so goals
    are whole steps (they do not pile up where steps are cut back before the wall)
    and, with the in-room steps into the wall discarded, the other room's share of
    goals grows."""
    def room(xs, ys):  # two rooms side by side, a wall at x = 1 (0.95..1.05)
        return (np.abs(ys) < 3.0) & (np.abs(xs) < 3.0) & (np.abs(xs - 1.0) > 0.05)

    def goals(mode, seed):
        gen = np.random.default_rng(seed)
        return np.array([levy.levy_goal(gen, 0.0, 0.0, room, 1.5, 0.2, 5.0, 0.05, mode)
                         for _ in range(2000)])

    redrawn, pulled = goals("redraw", 4), goals("pull_back", 4)
    assert room(redrawn[:, 0], redrawn[:, 1]).all()
    def strip(g):  # the last free band before the wall, where cut-back steps end
        return int(((0.9 < g[:, 0]) & (g[:, 0] < 0.95)).sum())

    assert strip(pulled) > 40 and strip(redrawn) < strip(pulled) / 1.5
    assert (redrawn[:, 0] > 1.05).mean() > (pulled[:, 0] > 1.05).mean()
    # each goal lies a whole step away (a length of the distribution, not a cut one)
    lengths = np.hypot(redrawn[:, 0], redrawn[:, 1])
    assert lengths.min() >= 0.2 - 1e-9 and lengths.max() <= 5.0 + 1e-9


def test_follower_turns_toward_the_strongest_sector():
    assert follower.strongest(np.array([0, 5, 5, 5, 0])) == 2  # ties go to the centre
    v, w = follower.reactive_command(np.array([0, 0, 9, 0, 0.0]), 180, 0.22, 2.84)
    assert v == pytest.approx(0.22) and w == pytest.approx(0.0)
    v, w = follower.reactive_command(np.array([9, 0, 0, 0, 0.0]), 180, 0.22, 2.84)
    assert v < 0.05 and w < -2.0  # rightmost sector: turn right, barely forward
    v2, w2 = follower.reactive_command(np.array([0, 9, 0, 0, 0.0]), 180, 0.22, 2.84)
    assert v < v2 < 0.22 and w < w2 < 0
    gx, gy = follower.goal_toward(np.array([0, 0, 0, 0, 9.0]), 180, (1.0, 1.0, 0.0), 0.5)
    phi = math.radians(72)  # the leftmost sector's centre
    assert (gx, gy) == pytest.approx((1 + 0.5 * math.cos(phi), 1 + 0.5 * math.sin(phi)))


def test_resource_sensor_reads_the_patch_under_the_robot():
    rm = ResourceMap((Resource("B", 5.0, 5.0, 0.4, 100.0), Resource("A", 1.0, 5.0, 0.4, 15.0)))
    got = rm.at(np.array([5.0, 5.35, 1.1, 3.0]), np.array([5.0, 5.0, 5.1, 3.0]))
    assert got.tolist() == [0, 0, 1, -1]
    assert rm.quality[got[2]] == 15.0


@pytest.mark.parametrize("baseline,target", [(False, -1), (True, 0), (True, 1)])
def test_the_array_transition_equals_the_reference_on_random_inputs(baseline, target):
    from taiphero.foraging.controller import CODES, STATES, transition_array

    rng = np.random.default_rng(7)
    shape = (40, 25)  # worlds x robots: every combination many times over
    state = rng.integers(0, len(STATES), shape).astype(np.int8)
    resource = rng.integers(-1, 3, shape)
    seen, home, held = (rng.random(shape) < 0.5 for _ in range(3))
    got = transition_array(state, resource, seen, home, baseline, target, held)
    want = [[CODES[transition(STATES[state[b, i]], int(resource[b, i]), bool(seen[b, i]),
                              bool(home[b, i]), baseline, target, bool(held[b, i]))]
             for i in range(shape[1])] for b in range(shape[0])]
    assert got.dtype == np.int8 and (got == np.array(want)).all()
    none = transition_array(state, resource, seen, home, baseline, target)  # no goal held
    assert (none == transition_array(state, resource, seen, home, baseline, target,
                                     np.zeros(shape, bool))).all()
