"""The record phase of a step: events, 1 Hz poses and central-map snapshots of one
world, and the run's figures computed from them.

The figures follow the thesis: total_collected is the sum of the quality of every
delivery; time_to_first_detection_s the time of the first resource found (null if
never); collection_rate_after_detection the quality collected per second after it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from taiphero.core.config import Scenario
from taiphero.kernels.pheromone import P_MAX

EVENT_COLUMNS = ["t", "robot", "event", "state", "resource", "quality"]
TRAJECTORY_COLUMNS = ["t", "robot", "x", "y", "theta", "x_est", "y_est", "theta_est", "state"]


class Recorder:
    def __init__(self, n_robots: int):
        self.n = n_robots
        self.events: list[dict] = []
        self.rows: list[tuple] = []
        self.snap_t: list[float] = []
        self.snaps: list[np.ndarray] = []

    def event(self, t: float, robot: int, event: str, **fields) -> None:
        self.events.append({"t": round(t, 3), "robot": robot, "event": event, **fields})

    def pose(self, t: float, true: np.ndarray, est: np.ndarray, states) -> None:
        for i in range(self.n):
            self.rows.append((round(t, 3), i, *true[i], *est[i], states[i].value))

    def snapshot(self, t: float, central: np.ndarray) -> None:
        self.snap_t.append(round(t, 3))
        self.snaps.append(np.clip(np.rint(central), 0, P_MAX).astype(np.uint8))

    def events_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.events, columns=EVENT_COLUMNS)

    def trajectory_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=TRAJECTORY_COLUMNS)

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
