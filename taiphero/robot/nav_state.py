"""move_base's goal lifecycle for many robots as arrays, one row per robot.

A simulation's navigators (taiphero.robot.move_base.Navigator) keep their goal, its
status and deadline, the recovery under way, the oscillation check's anchor, the
waits after failed plans and invalid arcs, and the stuck time in one `NavState`;
each navigator reads and writes its own row. taiphero.robot.control_step steps
the rows of all robots at once in array operations and hands a navigator its own
control step only where it must plan or start a recovery. A missing value (no goal,
no anchor, no failed plan) is NaN.
"""

from __future__ import annotations

import enum

import numpy as np


class Status(enum.Enum):
    IDLE = "idle"
    ACTIVE = "active"
    SUCCEEDED = "succeeded"
    ABORTED = "aborted"


STATUSES = tuple(Status)  # code -> Status
CODE = {s: k for k, s in enumerate(STATUSES)}  # Status -> code
IDLE, ACTIVE, SUCCEEDED, ABORTED = (CODE[s] for s in STATUSES)

MAX_PHASES = 2  # a recovery's phases: the turn, the back-off


class NavState:
    """The lifecycle of n robots' navigation goals.

    status (n,) int8 codes of Status; goal (n, 2) and its tolerance, deadline;
    next_plan: when the next global plan is due; recoveries: those begun since the
    last progress; invalid_since, no_path_since: when the current run of invalid arcs
    or of failed plans began; anchor (n, 3): (t, x, y) of the oscillation check;
    stuck_time_s and stuck_at_anchor (its value when the anchor was set);
    phases (n, MAX_PHASES, 3): the recovery under way as (until, v, w), its first
    n_phases rows; front and rear clearance: the free distance the last scan saw;
    has_path: whether the robot holds a global plan.
    """

    def __init__(self, n: int):
        self.n = int(n)
        self.status = np.full(n, IDLE, np.int8)
        self.goal = np.full((n, 2), np.nan)
        self.tolerance = np.zeros(n)
        self.deadline = np.zeros(n)
        self.next_plan = np.zeros(n)
        self.recoveries = np.zeros(n, np.int64)
        self.invalid_since = np.full(n, np.nan)
        self.no_path_since = np.full(n, np.nan)
        self.anchor = np.full((n, 3), np.nan)
        self.stuck_time_s = np.zeros(n)
        self.stuck_at_anchor = np.zeros(n)
        self.phases = np.zeros((n, MAX_PHASES, 3))
        self.n_phases = np.zeros(n, np.int64)
        self.front_clearance = np.full(n, np.inf)
        self.rear_clearance = np.full(n, np.inf)
        self.has_path = np.zeros(n, bool)

    def recovery_commands(self, rows: np.ndarray, t: float) -> np.ndarray:
        """(len(rows), 2) each row's recovery command at t, after dropping the phases
        that ended (none left: stand, the recovery is over), as
        taiphero.robot.recovery.recovery_command does for one."""
        ph, k = self.phases[rows], self.n_phases[rows]
        for _ in range(MAX_PHASES):
            done = (k > 0) & (t >= ph[:, 0, 0])
            ph[done, :-1] = ph[done, 1:]
            k = k - done
        self.phases[rows], self.n_phases[rows] = ph, k
        return np.where((k > 0)[:, None], ph[:, 0, 1:], 0.0)
