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
import math

import numpy as np

from taiphero.robot.recovery import recovery_command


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


class NavRow:
    """A navigator's lifecycle attributes, read from and written to its row of a
    NavState (self._st, self._row): the navigator's own code reads them as plain
    attributes (None where the array holds NaN)."""

    def _float_prop(field: str, doc: str):  # noqa: N805 (a helper of the class body)
        def get(self):
            return float(getattr(self._st, field)[self._row])

        def put(self, value):
            getattr(self._st, field)[self._row] = value
        return property(get, put, doc=doc)

    def _optional_prop(field: str, doc: str):  # noqa: N805
        def get(self):
            v = float(getattr(self._st, field)[self._row])
            return None if math.isnan(v) else v

        def put(self, value):
            getattr(self._st, field)[self._row] = math.nan if value is None else value
        return property(get, put, doc=doc)

    tolerance = _float_prop("tolerance", "the goal's xy tolerance, m")
    deadline = _float_prop("deadline", "when the goal aborts, s")
    _next_plan = _float_prop("next_plan", "when the next global plan is due, s")
    front_clearance = _float_prop("front_clearance", "free distance ahead (last scan), m")
    rear_clearance = _float_prop("rear_clearance", "free distance behind (last scan), m")
    # control time spent in recoveries, with no valid arc, or in a window without
    # progress that ended in a recovery
    stuck_time_s = _float_prop("stuck_time_s", "control time spent stuck, s")
    _stuck_at_anchor = _float_prop("stuck_at_anchor", "stuck_time_s when the anchor was set")
    _invalid_since = _optional_prop("invalid_since", "when the run of invalid arcs began")
    _no_path_since = _optional_prop("no_path_since", "when the run of failed plans began")
    del _float_prop, _optional_prop

    @property
    def status(self) -> Status:
        return STATUSES[self._st.status[self._row]]

    @status.setter
    def status(self, value: Status) -> None:
        self._st.status[self._row] = CODE[value]

    @property
    def goal(self) -> tuple[float, float] | None:
        gx, gy = self._st.goal[self._row].tolist()
        return None if math.isnan(gx) else (gx, gy)

    @goal.setter
    def goal(self, value) -> None:
        self._st.goal[self._row] = (math.nan, math.nan) if value is None else value

    @property
    def _recoveries(self) -> int:
        return int(self._st.recoveries[self._row])

    @_recoveries.setter
    def _recoveries(self, value: int) -> None:
        self._st.recoveries[self._row] = value

    @property
    def _anchor(self) -> tuple[float, float, float] | None:
        """(t, x, y) where the oscillation check's window began."""
        a = self._st.anchor[self._row].tolist()
        return None if math.isnan(a[0]) else tuple(a)

    @_anchor.setter
    def _anchor(self, value) -> None:
        self._st.anchor[self._row] = (math.nan,) * 3 if value is None else value

    @property
    def _recovery(self) -> list[tuple[float, float, float]]:
        """The recovery's phases still to run, (until, v, w) each."""
        k = int(self._st.n_phases[self._row])
        return [tuple(ph) for ph in self._st.phases[self._row, :k].tolist()]

    @_recovery.setter
    def _recovery(self, phases) -> None:
        if len(phases) > MAX_PHASES:
            raise ValueError(f"a recovery has at most {MAX_PHASES} phases")
        self._st.n_phases[self._row] = len(phases)
        if phases:
            self._st.phases[self._row, :len(phases)] = phases

    def _recovery_command(self, t: float) -> tuple[float, float]:
        phases = self._recovery
        cmd = recovery_command(phases, t)
        self._recovery = phases
        return cmd

    @property
    def path(self) -> np.ndarray | None:
        """The global plan, (N, 2) world points."""
        return self._path

    @path.setter
    def path(self, value) -> None:
        self._path = value
        self._st.has_path[self._row] = value is not None
