"""Batches of runs: several scenarios x seeds, in worker processes, resumable.

A batch folder holds `runs/<condition>/<seed>/` (one run folder each, written
atomically by taiphero.runs.record; a failed run's holds only `error.json`) and
`summary.csv`, one row per finished or failed run (`status` ok or error, with the
error), rebuilt from the run folders after every group so it always matches them.
A batch killed at any moment leaves only dot-named temporary files, removed at the
next start. A condition is
`<scenario>-pheromone` or `<scenario>-baseline`. With `resume`, runs whose folder
is complete are not run again.

The runs of one condition are simulated `worlds` at a time in one process, as the
worlds of one ForagingSim (every kernel one launch for all of them); with several
workers, groups are halved where that makes the workers finish closer together
(`groups`); a run's results are the same whatever the group it ran in. Progress is
reported in simulated world-seconds, from the workers as they go. Where the groups run
is the executor's business (taiphero.runs.executors: here, local processes, Dask).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from taiphero.core.config import load_scenario
from taiphero.core.errors import InputError
from taiphero.runs import WORLDS

log = logging.getLogger(__name__)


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


def parse_seeds(text: str, source: str = "--seeds") -> list[int]:
    """'100-130' (inclusive), '1,5,9' or both ('0-3,7') -> the seeds, in order, each once."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            got = range(int(lo), int(hi) + 1) if dash else [int(part)]
        except ValueError:
            raise InputError(source, None, f"expected a range like 100-130 or a list like "
                             f"1,5,9 of whole numbers >= 0, not {text!r}") from None
        if dash and int(hi) < int(lo):
            raise InputError(source, None, f"the range {part} is empty (its end is before "
                             "its start)")
        seeds.extend(got)
    return list(dict.fromkeys(seeds))  # each once, in order


def plan(scenarios, runs, out: Path, baseline: bool = False, pheromone: bool = True,
         overrides=()) -> list[Task]:
    """Every (scenario, kind, seed) task of a batch, in a fixed order; runs: a count N
    (seeds 0..N-1) or the seeds themselves."""
    seeds = list(range(runs)) if isinstance(runs, int) else [int(v) for v in runs]
    tasks = []
    kinds = ([False] if pheromone else []) + ([True] if baseline else [])
    from taiphero.foraging.sim import start_at_home
    from taiphero.world.arena import scenario_map

    for spec in scenarios:
        scenario = load_scenario(spec, overrides)  # validated up front, not in a worker
        start_at_home(scenario, scenario_map(scenario), scenario.robots.count)
        name = scenario.name
        for kind in kinds:
            for seed in seeds:
                folder = Path(out) / "runs" / condition_name(name, kind) / str(seed)
                tasks.append(Task(str(spec), tuple(overrides), kind, seed, str(folder)))
    return tasks


def is_done(task: Task) -> bool:
    return (Path(task.folder) / "summary.json").is_file()


# A simulation of k worlds of n robots costs about as much as n k + SIMULATION_OVERHEAD
# robots simulated in one large simulation (the per-step launches and Python its worlds
# share): scenario one (3 robots) on a core runs 131 robot-s/s with 1 world and about
# 400 with 16, so cost(k) / k ~ 1 + 2.5 / k worlds, 7.5 robots.
SIMULATION_OVERHEAD = 7.5


def groups(tasks: list[Task], worlds: int, workers: int = 1) -> list[list[Task]]:
    """Consecutive tasks of one condition (scenario, overrides, kind), `worlds` at a time,
    then, for more than one worker, split where that shortens the batch: a group is
    halved while halving one shortens the predicted wall time (`makespan`) of the
    executor's longest-first order by more than 1 %. So fewer groups than workers
    are split until each worker has one (where runs allow), and a batch whose groups
    would leave one worker running alone at its end splits one to fill it. A group
    never mixes conditions or reorders runs."""
    out: list[list[Task]] = []
    for task in tasks:
        key = (task.scenario, task.overrides, task.baseline)
        last = out[-1] if out else None
        if last and len(last) < worlds and \
                (last[0].scenario, last[0].overrides, last[0].baseline) == key:
            last.append(task)
        else:
            out.append([task])
    if workers <= 1 or not out:
        return out
    shape = shapes(out)
    best = makespan(out, shape, workers)
    while True:
        trials = [(makespan(halved(out, k), shape, workers), k)
                  for k in range(len(out)) if len(out[k]) >= 2]
        if not trials:
            break
        wall, k = min(trials)  # the first of ties
        if not wall < 0.99 * best:
            break
        best, out = wall, halved(out, k)
    return out


def halved(work: list[list[Task]], k: int) -> list[list[Task]]:
    """work with group k cut in two halves (the first one the larger)."""
    half = (len(work[k]) + 1) // 2
    return work[:k] + [work[k][:half], work[k][half:]] + work[k + 1:]


def shapes(work: list[list[Task]]) -> dict[tuple, tuple[float, int]]:
    """(run length in s, robots a world) of each condition's (scenario, overrides) in
    work, each scenario read once."""
    seen: dict[tuple, tuple[float, int]] = {}
    for g in work:
        key = (g[0].scenario, g[0].overrides)
        if key not in seen:
            scenario = load_scenario(*key)
            seen[key] = (scenario.duration_s, scenario.robots.count)
    return seen


def longest_first(work: list[list[Task]], shape: dict[tuple, tuple[float, int]]
                  ) -> list[list[Task]]:
    """The order the local executor runs groups in: most robot-seconds first (stable)."""
    def key(g: list[Task]) -> float:
        seconds, robots = shape[(g[0].scenario, g[0].overrides)]
        return -len(g) * seconds * robots

    return sorted(work, key=key)


def makespan(work: list[list[Task]], shape: dict[tuple, tuple[float, int]],
             workers: int) -> float:
    """The wall time, in robot-seconds of one worker, of the groups handed longest first
    to whichever of `workers` is free first (as taiphero.runs.executors.Processes does),
    a group costing its robots plus SIMULATION_OVERHEAD for each simulated second;
    shape: the conditions' (run length, robots a world), from `shapes`."""
    free = [0.0] * workers
    for g in longest_first(work, shape):
        w = min(range(workers), key=free.__getitem__)
        seconds, robots = shape[(g[0].scenario, g[0].overrides)]
        free[w] += seconds * (len(g) * robots + SIMULATION_OVERHEAD)
    return max(free)


def run_group(group: list[Task], progress=None) -> list[dict]:
    """Run one condition's tasks as the worlds of one simulation and write each run's
    folder; returns their summaries (none if it failed: each run's folder then holds
    only error.json, and the batch goes on). progress(simulated world-seconds)."""
    from taiphero.foraging.sim import ForagingSim
    from taiphero.runs.record import write_run

    first = group[0]
    try:
        scenario = load_scenario(first.scenario, first.overrides)
        sim = ForagingSim(scenario, seeds=[t.seed for t in group], baseline=first.baseline)
        sim.run(progress=None if progress is None else (lambda s: progress(s * len(group))))
    except Exception as error:  # noqa: BLE001 - any failure is recorded, not fatal
        log.error("%s seeds %s failed: %s", first.condition, [t.seed for t in group], error)
        for task in group:
            write_error(task, error)
        return []
    summaries = []
    for b, task in enumerate(group):
        summary = sim.summary(b)
        write_run(Path(task.folder), sim.recorders[b], summary, scenario, sim.robot_maps[b],
                  batch_worlds=len(group))
        summaries.append(summary)
    return summaries


def write_error(task: Task, error: BaseException) -> None:
    """The folder of a failed run: error.json only (atomically), so that --resume runs
    it again and summary.csv lists it with its error."""
    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"seed": task.seed, "baseline": task.baseline, "error":
                       f"{type(error).__name__}: {error}"}, indent=1) + "\n"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".error.", suffix=".json")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, folder / "error.json")


def clean_partial(out: Path) -> int:
    """Remove what a killed batch left half-written (temporary run folders and files,
    all named with a leading dot); returns how many."""
    n = 0
    for path in list(Path(out).glob("runs/*/.*")) + list(Path(out).glob("runs/*/*/.*")) + \
            list(Path(out).glob(".summary.*")):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
        n += 1
    return n


def world_seconds(tasks: list[Task]) -> float:
    """Simulated world-seconds of the tasks (the progress total)."""
    return float(sum(load_scenario(t.scenario, t.overrides).duration_s for t in tasks))


def summary_rows(out: Path, columns: dict[str, dict] | None = None) -> pd.DataFrame:
    """One row per finished run folder under out/runs, with its condition (and that
    condition's columns, e.g. a sweep's values, right after it)."""
    rows = []

    def extra(folder: Path) -> dict:
        return (columns or {}).get(folder.parent.name, {})

    for folder in sorted(p for p in Path(out).glob("runs/*/*") if not p.name.startswith(".")):
        path = folder / "summary.json"
        if path.is_file():
            s = json.loads(path.read_text())
            by = s.pop("collected_by_resource", {})
            row = {"condition": folder.parent.name, **extra(folder), "status": "ok", **s}
            row.update({f"collected_{k}": v for k, v in by.items()})
        elif (folder / "error.json").is_file():
            e = json.loads((folder / "error.json").read_text())
            row = {"condition": folder.parent.name, **extra(folder), "status": "error",
                   "seed": e["seed"], "baseline": e["baseline"], "error": e["error"]}
        else:
            continue
        rows.append(row)
    frame = pd.DataFrame(rows)
    if len(frame):
        frame = frame.sort_values(["condition", "seed"], kind="stable").reset_index(drop=True)
    return frame


# the one column of summary.csv that differs between machines and reruns of a seed
MACHINE_COLUMNS = ["wall_time_s"]


def results_digest(summary_csv: Path) -> str:
    """SHA-256 of a summary.csv less its wall times: equal digests, equal results, on any
    machine (the README's tables carry the digest of their run). As pandas writes the
    file read back, so that the README's one-line command gives the same digest."""
    import hashlib

    frame = pd.read_csv(summary_csv).drop(columns=MACHINE_COLUMNS, errors="ignore")
    return hashlib.sha256(frame.to_csv(index=False).encode()).hexdigest()


def write_summary(out: Path, columns: dict[str, dict] | None = None) -> pd.DataFrame:
    """Rebuild out/summary.csv from the run folders (atomically)."""
    frame = summary_rows(out, columns)
    out = Path(out)
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".summary.", suffix=".csv")
    os.close(fd)
    frame.to_csv(tmp, index=False)
    os.replace(tmp, out / "summary.csv")
    return frame


def run_batch(tasks: list[Task], out: Path, executor=None, resume: bool = False,
              progress=None, worlds: int = WORLDS,
              columns: dict[str, dict] | None = None) -> pd.DataFrame:
    """Run the tasks (skipping finished ones with resume), up to `worlds` runs of a
    condition per simulation, cut for the executor's workers (groups), on the executor
    (taiphero.runs.executors; None: here, one group after another). summary.csv is
    rebuilt after every group, with each condition's `columns` beside its rows.
    progress(simulated world-seconds)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clean_partial(out)
    todo = [t for t in tasks if not (resume and is_done(t))]
    work = groups(todo, max(1, worlds), getattr(executor, "jobs", 1))

    def done(group: list[Task]) -> None:
        write_summary(out, columns)

    (executor.run if executor is not None else run_here)(work, done, progress)
    return write_summary(out, columns)


def run_here(work: list[list[Task]], done, progress=None) -> None:
    """Run the groups in this process, one after another (the executor of one job)."""
    for group in work:
        run_group(group, progress)
        done(group)
