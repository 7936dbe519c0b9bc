"""Batches of runs: several scenarios x seeds, in worker processes, resumable.

A batch folder holds `runs/<condition>/<seed>/` (one run folder each, written
atomically by taiphero.record) and `summary.csv`, one row per finished run, rebuilt
from the run folders after every run so it always matches them. A condition is
`<scenario>-pheromone` or `<scenario>-baseline`. With `resume`, runs whose folder
is complete are not run again.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from taiphero.config import load_scenario


@dataclass(frozen=True)
class Task:
    scenario: str  # a built-in name or a TOML path
    overrides: tuple[str, ...]
    baseline: bool
    seed: int
    folder: str

    @property
    def condition(self) -> str:
        return Path(self.folder).parent.name


def condition_name(scenario_name: str, baseline: bool) -> str:
    return f"{scenario_name}-{'baseline' if baseline else 'pheromone'}"


def plan(scenarios, runs: int, out: Path, baseline: bool = False, pheromone: bool = True,
         overrides=(), first_seed: int = 0) -> list[Task]:
    """Every (scenario, kind, seed) task of a batch, in a fixed order."""
    tasks = []
    kinds = ([False] if pheromone else []) + ([True] if baseline else [])
    for spec in scenarios:
        name = load_scenario(spec, overrides).name  # validates the scenario up front
        for kind in kinds:
            for seed in range(first_seed, first_seed + runs):
                folder = Path(out) / "runs" / condition_name(name, kind) / str(seed)
                tasks.append(Task(str(spec), tuple(overrides), kind, seed, str(folder)))
    return tasks


def is_done(task: Task) -> bool:
    return (Path(task.folder) / "summary.json").is_file()


def run_task(task: Task) -> dict:
    """Run one task and write its folder; returns its summary (used in workers)."""
    from taiphero.record import write_run
    from taiphero.sim import ForagingSim

    scenario = load_scenario(task.scenario, task.overrides)
    sim = ForagingSim(scenario, seed=task.seed, baseline=task.baseline)
    sim.run()
    summary = sim.summary()
    write_run(Path(task.folder), sim.recorder, summary, scenario, sim.robot_map)
    return summary


def summary_rows(out: Path) -> pd.DataFrame:
    """One row per finished run folder under out/runs, with its condition."""
    rows = []
    for path in sorted(Path(out).glob("runs/*/*/summary.json")):
        s = json.loads(path.read_text())
        by = s.pop("collected_by_resource", {})
        row = {"condition": path.parent.parent.name, **s}
        row.update({f"collected_{k}": v for k, v in by.items()})
        rows.append(row)
    frame = pd.DataFrame(rows)
    if len(frame):
        frame = frame.sort_values(["condition", "seed"], kind="stable").reset_index(drop=True)
    return frame


def write_summary(out: Path) -> pd.DataFrame:
    """Rebuild out/summary.csv from the run folders (atomically)."""
    frame = summary_rows(out)
    out = Path(out)
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".summary.", suffix=".csv")
    os.close(fd)
    frame.to_csv(tmp, index=False)
    os.replace(tmp, out / "summary.csv")
    return frame


def run_batch(tasks: list[Task], out: Path, jobs: int = 1, resume: bool = False,
              progress=None) -> pd.DataFrame:
    """Run the tasks (skipping finished ones with resume) on `jobs` processes."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo = [t for t in tasks if not (resume and is_done(t))]
    if progress is not None:
        progress(len(tasks) - len(todo))
    if jobs <= 1:
        for task in todo:
            run_task(task)
            write_summary(out)
            if progress is not None:
                progress(1)
    else:
        # spawn: every worker initializes its own Taichi runtime
        with multiprocessing.get_context("spawn").Pool(jobs, maxtasksperchild=8) as pool:
            for _ in pool.imap_unordered(run_task, todo):
                write_summary(out)
                if progress is not None:
                    progress(1)
    return write_summary(out)
