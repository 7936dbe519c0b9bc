"""A run's folder: what taiphero.foraging.recorder recorded, written whole.

A run folder holds `summary.json` (the run's figures), `events.csv` (t, robot,
event, state, resource, quality), `trajectory.csv` (1 Hz: t, robot, x, y, theta,
x_est, y_est, theta_est, state), `pheromone.npz` (central-map snapshots: `t`, `maps`
uint8), `map.yaml` + `map.pgm` (the map the robots used, ROS format) and
`config.json` (resolved scenario, seed, versions, backend). A folder is written
under a temporary name and renamed at the end, so it exists whole or not at all.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from taiphero import __version__
from taiphero.core import backend, portable
from taiphero.core.config import Scenario, to_dict
from taiphero.core.maps import OccupancyMap, save_ros_map
from taiphero.core.procfs import cpu_model
from taiphero.foraging.recorder import Recorder


def versions() -> dict:
    import pymunk
    import taichi

    return {"taiphero": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "taichi": ".".join(map(str, taichi.__version__)),
            "pymunk": pymunk.version, "backend": backend.current(),
            # whether numpy's and libm's paths were pinned (taiphero.core.portable): only
            # then does the run match the same seed's on another processor
            "portable_math": portable.active(),
            # where a run differs from another machine's, the first thing to compare
            "processor": cpu_model()}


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
