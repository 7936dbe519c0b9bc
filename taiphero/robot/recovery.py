"""move_base's recovery behaviours for a stuck robot (no valid arc, or no progress):
after the navigator clears its sensed obstacles, rotate in place one full turn, then
back off where there is room behind. A recovery is a list of phases
(until, v, w), each commanding (v, w) until its time."""

from __future__ import annotations

import math

from taiphero.robot.nav_params import NavParams


def recovery_phases(p: NavParams, t: float, rear_clearance: float
                    ) -> list[tuple[float, float, float]]:
    """The phases of a recovery begun at t: a full turn, then a back-off if the free
    distance behind exceeds 0.3 m."""
    steps = [(2 * math.pi / p.rotate_speed, 0.0, p.rotate_speed)]
    if rear_clearance > 0.3:
        steps.append((p.backoff_s, -p.backoff_speed, 0.0))
    phases, until = [], t
    for duration, v, w in steps:
        until += duration
        phases.append((until, v, w))
    return phases


def recovery_command(phases: list[tuple[float, float, float]], t: float
                     ) -> tuple[float, float]:
    """(v, w) at t; drops the phases that ended (none left: stand, it is over)."""
    while phases and t >= phases[0][0]:
        phases.pop(0)
    if not phases:
        return 0.0, 0.0
    _, v, w = phases[0]
    return v, w
