"""The record phase of a step: events, 1 Hz poses and central-map snapshots of one
world, and the run's figures computed from them.

Poses are kept as one array per sample (all robots at once) and become the
trajectory's columns once, when the frame is asked for.

The figures follow the thesis: total_collected is the sum of the quality of every
delivery; time_to_first_detection_s the time of the first resource found (null if
never); collection_rate_after_detection the quality collected per second after it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from taiphero.core.config import Scenario
from taiphero.foraging.controller import CODES, STATES
from taiphero.kernels.pheromone import P_MAX

EVENT_COLUMNS = ["t", "robot", "event", "state", "resource", "quality"]
TRAJECTORY_COLUMNS = ["t", "robot", "x", "y", "theta", "x_est", "y_est", "theta_est", "state"]
_STATE_VALUES = np.array([state.value for state in STATES], dtype=object)  # by code


class Recorder:
    def __init__(self, n_robots: int):
        self.n = n_robots
        self.events: list[dict] = []
        self.pose_t: list[float] = []
        self.pose_true: list[np.ndarray] = []  # (n, 3) a sample
        self.pose_est: list[np.ndarray] = []
        self.pose_codes: list[np.ndarray] = []  # (n,) int8, controller.CODES
        self.snap_t: list[float] = []
        self.snaps: list[np.ndarray] = []

    def event(self, t: float, robot: int, event: str, **fields) -> None:
        self.events.append({"t": round(t, 3), "robot": robot, "event": event, **fields})

    def pose(self, t: float, true: np.ndarray, est: np.ndarray, states) -> None:
        """One sample of every robot: true and estimated (n, 3) poses, and the states
        (n State values, or their (n,) int8 codes)."""
        self.pose_t.append(round(t, 3))
        self.pose_true.append(np.array(true, np.float64).reshape(self.n, 3))
        self.pose_est.append(np.array(est, np.float64).reshape(self.n, 3))
        codes = states if isinstance(states, np.ndarray) else [CODES[s] for s in states]
        self.pose_codes.append(np.array(codes, np.int8).reshape(self.n))

    def row_count(self) -> int:
        return len(self.pose_t) * self.n

    def row(self, k: int) -> tuple:
        """Row k of the trajectory: (t, robot, x, y, theta, x_est, y_est, theta_est, state)."""
        j, i = divmod(k, self.n)
        return (self.pose_t[j], i, *self.pose_true[j][i], *self.pose_est[j][i],
                _STATE_VALUES[self.pose_codes[j][i]])

    def snapshot(self, t: float, central: np.ndarray) -> None:
        self.snap_t.append(round(t, 3))
        self.snaps.append(np.clip(np.rint(central), 0, P_MAX).astype(np.uint8))

    def events_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.events, columns=EVENT_COLUMNS)

    def trajectory_frame(self) -> pd.DataFrame:
        T, n = len(self.pose_t), self.n
        true = np.array(self.pose_true, np.float64).reshape(T * n, 3)
        est = np.array(self.pose_est, np.float64).reshape(T * n, 3)
        codes = np.array(self.pose_codes, np.int8).reshape(T * n)
        columns = [np.repeat(np.array(self.pose_t, np.float64), n),
                   np.tile(np.arange(n, dtype=np.int64), T), *true.T, *est.T,
                   _STATE_VALUES[codes]]
        return pd.DataFrame(dict(zip(TRAJECTORY_COLUMNS, columns, strict=True)))

    def summary(self, sim_time_s: float, wall_time_s: float, scenario: Scenario, seed: int,
                baseline: bool, resource_names: list[str]) -> dict:
        delivered = [e for e in self.events if e["event"] == "delivered"]
        found = [e["t"] for e in self.events if e["event"] == "resource_found"]
        total = float(sum(e["quality"] for e in delivered))
        first = min(found) if found else None
        after = sim_time_s - first if first is not None else 0.0
        traj = self.trajectory_frame()
        err = np.hypot(traj["x"] - traj["x_est"], traj["y"] - traj["y_est"]) if len(traj) \
            else np.zeros(0)
        return {
            "scenario": scenario.name,
            "seed": seed,
            "baseline": baseline,
            "robots": self.n,
            "total_collected": total,
            "deliveries": len(delivered),
            "time_to_first_detection_s": first,
            "collection_rate_after_detection": total / after if after > 0 else None,
            "collected_by_resource": {
                name: float(sum(e["quality"] for e in delivered if e["resource"] == name))
                for name in resource_names},
            "localization": scenario.localization.mode,
            "localization_error_median_m": float(np.median(err)) if len(err) else None,
            "localization_error_p95_m": float(np.percentile(err, 95)) if len(err) else None,
            "sim_time_s": round(sim_time_s, 3),
            "wall_time_s": round(wall_time_s, 3),
        }
