"""Results folders for the report tests, written by the simulator's own writers.

`recorded_batch`: a real batch folder, simulated and written by `taiphero batch` (once
per test session, shared by the report tests). `write_synthetic_run`: a run folder
of made-up events, poses and pheromone snapshots with known numbers, written by
taiphero.runs.record's writer (so the report tests hold no copy of its schema).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from taiphero.core.config import from_dict
from taiphero.foraging.controller import State
from taiphero.foraging.recorder import Recorder
from taiphero.runs.batch import condition_name
from taiphero.runs.record import write_run
from taiphero.world.arena import scenario_map

from .test_sim import SMALL

# The recorded batch: the small room of tests/test_sim.py under the name "one" (so the
# report files it as the thesis's scenario one), pheromone runs for PHEROMONE_S and
# baseline runs for BASELINE_S (longer: the report cuts them to PHEROMONE_S).
PHEROMONE_S, BASELINE_S, RUNS = 80.0, 120.0, 2
ROOM_ONE = SMALL.replace('name = "small"', 'name = "one"')
_BATCHES: dict[Path, Path] = {}


def recorded_batch(tmp_path_factory) -> Path:
    """The batch folder (runs/one-pheromone/0..1, runs/one-baseline/0..1, summary.csv),
    simulated on first use in this session."""
    from taiphero.app.cli import main

    key = Path(tmp_path_factory.getbasetemp())
    if key not in _BATCHES:
        root = tmp_path_factory.mktemp("recorded_batch")
        spec, out = root / "one.toml", root / "batch"
        spec.write_text(ROOM_ONE)
        common = ["--runs", str(RUNS), "--no-progress", "--out", str(out)]
        assert main(["batch", str(spec), "--duration", f"{PHEROMONE_S:g}", *common]) == 0
        assert main(["batch", str(spec), "--baseline-only", "--duration", f"{BASELINE_S:g}",
                     *common]) == 0
        _BATCHES[key] = out
    return _BATCHES[key]


def box_scenario(name: str, resources: list[dict], duration_s: float,
                 evaporation: float = 0.002):
    """A 4 m x 3 m box at 0.1 m cells, home at (0.5, 0.5), as the scenario `name`."""
    return from_dict({
        "name": name, "duration_s": duration_s,
        "map": {"resolution": 0.1, "walls": [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3],
                                             [0, 3, 0, 0]]},
        "home": {"x": 0.5, "y": 0.5, "radius": 0.3},
        "pheromone": {"evaporation": evaporation},
        "resources": resources})


def write_synthetic_run(out: Path, scenario, seed: int, baseline: bool, events=(),
                        poses=(), snapshots=(), robots: int = 3) -> Path:
    """Write out/runs/<condition>/<seed>/ with the run writer.

    events: (t, robot, event, resource) with the resource's quality from the scenario;
    poses: (t, [(x, y, state)] per robot), true and estimated alike; snapshots: (t,
    central map (H, W))."""
    quality = {r.name: r.quality for r in scenario.resources}
    rec = Recorder(robots)
    for t, robot, event, resource in sorted(events, key=lambda e: e[0]):
        rec.event(t, robot, event, resource=resource, quality=quality[resource])
    for t, rows in poses:
        xy = np.array([(x, y, 0.0) for x, y, _ in rows])
        rec.pose(t, xy, xy, [State(state) for _, _, state in rows])
    for t, central in snapshots:
        rec.snapshot(t, central)
    summary = rec.summary(scenario.duration_s, 1.0, scenario, seed, baseline,
                          list(quality))
    folder = Path(out) / "runs" / condition_name(scenario.name, baseline) / str(seed)
    return write_run(folder, rec, summary, scenario, scenario_map(scenario))
