"""Replay of a recorded run: re-simulate a run folder from its config.json and check
each 1 Hz trajectory row against its trajectory.csv as the video is drawn
(`taiphero render RUN_FOLDER`)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from taiphero.core.config import Scenario, from_dict
from taiphero.core.errors import InputError


def is_run_folder(path) -> bool:
    p = Path(path)
    return p.is_dir() and (p / "config.json").is_file()


def load_run_folder(folder) -> tuple[Scenario, dict, float]:
    """(scenario, config, duration_s) of a run folder written by `taiphero run`."""
    folder = Path(folder)
    src = str(folder / "config.json")
    try:
        config = json.loads((folder / "config.json").read_text())
        duration = float(json.loads((folder / "summary.json").read_text())["sim_time_s"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise InputError(str(folder), None, f"not a readable run folder ({e})") from None
    for key in ("scenario", "seed", "baseline", "robots"):
        if key not in config:
            raise InputError(src, key, "missing; was this folder written by `taiphero run`?")
    if not (folder / "trajectory.csv").is_file():
        raise InputError(str(folder), None, "no trajectory.csv to check the re-simulation by")
    return from_dict(config["scenario"], src), config, duration


class TrajectoryCheck:
    """Compares the re-simulated 1 Hz trajectory, row by row as it is recorded, with
    a recorded trajectory.csv, at the 4 decimals it was written with; raises
    InputError at the first difference."""

    def __init__(self, path, until_s: float):
        self.path = str(path)
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            self.header = next(reader, [])
            try:
                self.rows = [r for r in reader if r and float(r[0]) <= until_s + 1e-6]
            except ValueError as e:
                raise InputError(self.path, f"line {reader.line_num}", f"bad time: {e}") \
                    from None
        self.done = 0
        self.backend_note = ""

    def __call__(self, sim) -> None:
        rec = sim.recorders[0]
        while self.done < rec.row_count():
            self._compare(self.done, rec.row(self.done))
            self.done += 1

    def _compare(self, k: int, row: tuple) -> None:
        if k >= len(self.rows):
            return  # the recording ended (a --duration beyond it is refused earlier)
        now = [f"{v:.4f}" if isinstance(v, float) else str(v) for v in row]
        rec = self.rows[k]
        if len(rec) != len(now) or len(self.header) != len(now):
            raise InputError(self.path, f"row {k + 2}", f"expected {len(now)} columns "
                             f"({', '.join(self.header)}), found {len(rec)}")
        for name, a, b in zip(self.header, rec, now, strict=True):
            if a != b and not _same_number(a, b):
                raise InputError(self.path, f"t={rec[0]} robot {rec[1]}",
                                 f"the re-simulated run differs from the recording ({name} "
                                 f"{a} recorded, {b} now), so the video would not show "
                                 f"this run{self.backend_note}")

    def finish(self) -> None:
        if self.done < len(self.rows):
            raise InputError(self.path, None, f"the re-simulation stopped after {self.done} "
                             f"of {len(self.rows)} recorded rows")


def _same_number(a: str, b: str) -> bool:
    try:
        return float(a) == float(b)  # "0.0000" and "-0.0000", "1" and "1.0000"
    except ValueError:
        return False


def open_source(source: str, overrides=(), seed: int | None = None, baseline: bool = False,
                duration_s: float | None = None):
    """(sim, duration_s, check) for a scenario (name or TOML, with overrides) or a
    recorded run folder; check is the TrajectoryCheck of a run folder, else None."""
    from taiphero import __version__
    from taiphero.core import backend
    from taiphero.core.config import load_scenario
    from taiphero.foraging.sim import ForagingSim

    if not is_run_folder(source):
        if duration_s is not None:
            overrides = [*overrides, f"duration_s={duration_s}"]
        scenario = load_scenario(source, overrides)
        sim = ForagingSim(scenario, seed=0 if seed is None else seed, baseline=baseline)
        return sim, scenario.duration_s, None
    if overrides or seed is not None or baseline:
        raise InputError(source, None, "a run folder fixes its scenario, seed and kind; "
                         "drop --set, --seed, --baseline and --robots")
    scenario, config, recorded = load_run_folder(source)
    duration = recorded if duration_s is None else duration_s
    if duration > recorded + 1e-6:
        raise InputError("--duration", None, f"{duration:g} s is longer than the recorded "
                         f"run ({recorded:g} s)")
    sim = ForagingSim(scenario, seed=int(config["seed"]), baseline=bool(config["baseline"]),
                      robots=int(config["robots"]))
    check = TrajectoryCheck(Path(source) / "trajectory.csv", duration)
    then = config.get("versions", {})
    now = {"taiphero": __version__, "backend": backend.current()}
    changed = [f"{k} {then[k]} then, {v} now" for k, v in now.items()
               if k in then and then[k] != v]
    if changed:
        check.backend_note = f" ({'; '.join(changed)})"
    return sim, duration, check
