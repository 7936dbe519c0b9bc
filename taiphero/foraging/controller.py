"""robot_controller (thesis 2.3.2): the foraging state machine of each robot.

Three states as in the thesis (fig. 2.1): random walk, follow pheromone, drive home.
A robot starts in random walk; a resource under it sends it home (a resource wins
over pheromone seen at the same time), pheromone seen sends it following, losing
the pheromone sends it back to the walk, reaching home delivers and restarts the
walk. The baseline (a best case, thesis 3.2) shuttles between the resource and home.
"""

from __future__ import annotations

import enum

import numpy as np


class State(enum.Enum):
    IDLE = "idle"  # before the start delay has passed
    RANDOM_WALK = "random_walk"
    FOLLOW = "follow_pheromone"
    DRIVE_HOME = "drive_home"
    TO_RESOURCE = "to_resource"  # baseline only


def transition(state: State, resource: int, pheromone: bool, at_home: bool,
               baseline: bool = False, target: int = -1, following: bool = False) -> State:
    """The next state from what the robot senses at its estimated pose.

    resource: index of the resource under the robot, -1 for none; pheromone: a
    sector sum reached the detection threshold; at_home: within the home radius;
    target: the baseline's resource; following: a follower goal is under way that
    the loss of the pheromone does not end (behaviour.follow_lost_check "goal_end").
    """
    if state is State.IDLE:
        return State.TO_RESOURCE if baseline else State.RANDOM_WALK
    if state is State.DRIVE_HOME:
        if at_home:
            return State.TO_RESOURCE if baseline else State.RANDOM_WALK
        return state
    if baseline:
        return State.DRIVE_HOME if resource >= 0 and resource == target else State.TO_RESOURCE
    if resource >= 0:
        return State.DRIVE_HOME
    if pheromone or (state is State.FOLLOW and following):
        return State.FOLLOW
    return State.RANDOM_WALK


#: each state's code in a batch's (B, n) arrays of states
CODES = {state: k for k, state in enumerate(State)}
STATES = list(State)


def transition_array(state, resource, pheromone, at_home, baseline: bool = False,
                     target: int = -1, following=None) -> np.ndarray:
    """transition() for every robot of every world at once: state an array of CODES,
    the other inputs arrays of its shape (following None: none); int8 codes back.
    transition() stays the reference (tested equal on random inputs)."""
    s, res = np.asarray(state), np.asarray(resource)
    seen, home = np.asarray(pheromone, bool), np.asarray(at_home, bool)
    held = np.zeros(s.shape, bool) if following is None else np.asarray(following, bool)
    idle, follow, carry = CODES[State.IDLE], CODES[State.FOLLOW], CODES[State.DRIVE_HOME]
    restart = CODES[State.TO_RESOURCE] if baseline else CODES[State.RANDOM_WALK]
    if baseline:
        rest = np.where((res >= 0) & (res == target), carry, CODES[State.TO_RESOURCE])
    else:
        rest = np.where(res >= 0, carry,
                        np.where(seen | ((s == follow) & held), follow,
                                 CODES[State.RANDOM_WALK]))
    out = np.where(s == idle, restart, np.where(s == carry, np.where(home, restart, carry),
                                                rest))
    return out.astype(np.int8)
