"""A results folder as the report reads it: the summary frame and each run's files.

The layout is taiphero.runs.batch's: `summary.csv` and `runs/<condition>/<seed>/` with
the files taiphero.runs.record writes. The frame is rebuilt from the run folders'
summary.json (summary.csv is itself rebuilt from them after every run), so a folder
copied half-way still reports what it holds; summary.csv alone is the fallback.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from taiphero.core.errors import InputError
from taiphero.core.maps import OccupancyMap, load_ros_map


@dataclass(frozen=True)
class Run:
    """One run folder; its files are read on first use."""

    condition: str
    seed: int
    folder: Path

    @property
    def scenario(self) -> str:
        return self.condition.rsplit("-", 1)[0]

    def has(self, name: str) -> bool:
        return (self.folder / name).is_file()

    def summary(self) -> dict:
        return json.loads((self.folder / "summary.json").read_text())

    def config(self) -> dict:
        return json.loads((self.folder / "config.json").read_text())

    def events(self) -> pd.DataFrame:
        return pd.read_csv(self.folder / "events.csv")

    def trajectory(self) -> pd.DataFrame:
        return pd.read_csv(self.folder / "trajectory.csv")

    def pheromone(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, maps): snapshot times and the central maps, uint8 (snapshots, H, W)."""
        with np.load(self.folder / "pheromone.npz") as z:
            return z["t"], z["maps"]

    def map(self) -> OccupancyMap:
        return load_ros_map(self.folder / "map.yaml")


@dataclass
class Results:
    folder: Path
    frame: pd.DataFrame
    runs: dict[str, list[Run]] = field(default_factory=dict)

    def of(self, condition: str) -> list[Run]:
        return self.runs.get(condition, [])

    @cached_property
    def configs(self) -> dict[str, dict]:
        """The config.json of each condition's first run that has one."""
        out = {}
        for cond, runs in self.runs.items():
            for run in runs:
                if run.has("config.json"):
                    out[cond] = run.config()
                    break
        return out


def load(folder) -> Results:
    """The results folder's runs; InputError when it holds none at all."""
    from taiphero.runs.batch import summary_rows

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(str(folder), None, "no such results folder")
    runs: dict[str, list[Run]] = {}
    for path in folder.glob("runs/*/*/summary.json"):
        seed = path.parent.name
        if not seed.isdigit():  # a run still being written is a hidden temporary folder
            continue
        cond = path.parent.parent.name
        runs.setdefault(cond, []).append(Run(cond, int(seed), path.parent))
    for cond in runs:
        runs[cond].sort(key=lambda r: r.seed)
    frame = summary_rows(folder) if runs else pd.DataFrame()
    if not len(frame) and (folder / "summary.csv").is_file():
        frame = pd.read_csv(folder / "summary.csv")
    if "status" in frame:  # failed runs are listed in summary.csv, not reported on
        frame = frame[frame["status"] != "error"].reset_index(drop=True)
    if not len(frame):
        raise InputError(str(folder), None, "no runs found (expected runs/<condition>/<seed>/"
                         "summary.json or a non-empty summary.csv)")
    return Results(folder, frame, dict(sorted(runs.items())))
