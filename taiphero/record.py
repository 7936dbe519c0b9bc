"""What a run records, and its run folder.

A run folder holds `summary.json` (the run's figures), `events.csv` (t, robot,
event, state, resource, quality), `trajectory.csv` (1 Hz: t, robot, x, y, theta,
x_est, y_est, theta_est, state), `pheromone.npz` (central-map snapshots: `t`, `maps`
uint8), `map.yaml` + `map.pgm` (the map the robots used, ROS format) and
`config.json` (resolved scenario, seed, versions, backend). A folder is written
under a temporary name and renamed at the end, so it exists whole or not at all.

The figures follow the thesis: total_collected is the sum of the quality of every
delivery; time_to_first_detection_s the time of the first resource found (null if
never); collection_rate_after_detection the quality collected per second after it.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from taiphero import __version__, backend
from taiphero.config import Scenario, to_dict
from taiphero.maps import OccupancyMap, save_ros_map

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
        self.snaps.append(np.clip(np.rint(central), 0, 100).astype(np.uint8))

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


def versions() -> dict:
    import pymunk
    import taichi

    return {"taiphero": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "taichi": ".".join(map(str, taichi.__version__)),
            "pymunk": pymunk.version, "backend": backend.current()}


def atomic_folder(folder: Path, fill) -> Path:
    """Make `folder` by fill(tmp) in a temporary sibling renamed at the end (replacing
    an older one), so that it exists whole or not at all."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        fill(tmp)
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def write_run(folder: Path, recorder: Recorder, summary: dict, scenario: Scenario,
              robot_map: OccupancyMap, batch_worlds: int = 1) -> Path:
    """Write the run folder atomically."""
    def fill(tmp: Path) -> None:
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        recorder.events_frame().to_csv(tmp / "events.csv", index=False)
        recorder.trajectory_frame().to_csv(tmp / "trajectory.csv", index=False,
                                           float_format="%.4f")
        np.savez_compressed(tmp / "pheromone.npz", t=np.array(recorder.snap_t),
                            maps=np.array(recorder.snaps, dtype=np.uint8))
        save_ros_map(robot_map, tmp / "map.yaml")
        config = {"scenario": to_dict(scenario), "seed": summary["seed"],
                  "baseline": summary["baseline"], "robots": summary["robots"],
                  "batch_worlds": batch_worlds, "versions": versions()}
        (tmp / "config.json").write_text(json.dumps(config, indent=2) + "\n")

    return atomic_folder(folder, fill)
