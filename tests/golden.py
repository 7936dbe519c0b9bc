"""Golden outputs: short runs of every built-in scenario, pheromone and baseline, and of
a small room where robots find the resource and lay trails within the run, each
reduced to one SHA-256 digest per world over everything it recorded (the 1 Hz
trajectory with true and estimated poses and states, the events, the summary
without its wall time, the central-map snapshots).

`tests/golden/digests.json` holds the digests of the model as calibrated; a change
meant to leave results alone (a faster step, a refactor) must reproduce them exactly
on the CPU backend, and CI's machine must too (results independent of the processor).
They are computed as the `taiphero` command computes, under
taiphero.core.portable's environment. A change of the model itself writes them
anew, in its own commit:

    python -m tests.golden            # prints the digests as JSON
    python -m tests.golden --write    # and rewrites digests.json

`--threads N` runs Taichi on N threads (default: all cores; the batch workers run one,
and then every kernel loop runs serially), `--only KEY,...` only those cases.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

DIGESTS = Path(__file__).with_name("golden") / "digests.json"
SEEDS = (0, 1)  # simulated together, as the two worlds of one batch
# (scenario, kind, simulated seconds): the thesis's scenarios for as long as the suite
# affords (robots explore and navigate; no one has found a resource yet), and the
# small room long enough for detections, deposits, merges, following and deliveries
CASES = [
    ("one", "pheromone", 60.0), ("one", "baseline", 60.0),
    ("two", "pheromone", 60.0), ("two", "baseline", 60.0),
    ("three", "pheromone", 60.0), ("three", "baseline", 60.0),
    ("small", "pheromone", 150.0), ("small", "baseline", 100.0),
]


def world_digest(sim, b: int) -> str:
    """One world's recorded outputs, hashed; floats as their shortest round-trip text,
    so a single bit of difference changes the digest."""
    rec = sim.recorders[b]
    h = hashlib.sha256()
    h.update(rec.trajectory_frame().to_csv(index=False).encode())
    h.update(rec.events_frame().to_csv(index=False).encode())
    summary = {k: v for k, v in sim.summary(b).items() if k != "wall_time_s"}
    h.update(json.dumps(summary, sort_keys=True).encode())
    h.update(np.asarray(rec.snap_t, np.float64).tobytes())
    h.update(np.stack(rec.snaps).tobytes())
    return h.hexdigest()


def scenario(name: str):
    import tomllib

    from taiphero.core.config import from_dict, load_scenario

    if name == "small":
        from tests.test_sim import SMALL
        return from_dict(tomllib.loads(SMALL), "small.toml")
    return load_scenario(name)


def run_case(name: str, kind: str, duration_s: float) -> dict[str, str]:
    """{seed: digest} of one case."""
    from taiphero.foraging.sim import ForagingSim

    sim = ForagingSim(scenario(name), seeds=list(SEEDS), baseline=kind == "baseline")
    sim.run(duration_s)
    return {str(seed): world_digest(sim, b) for b, seed in enumerate(SEEDS)}


def case_key(name: str, kind: str, duration_s: float) -> str:
    return f"{name}-{kind}-{duration_s:g}s"


def main(argv: list[str]) -> None:
    from taiphero.core import backend, portable

    portable.reexec(["-m", "tests.golden", *argv])
    threads = int(argv[argv.index("--threads") + 1]) if "--threads" in argv else None
    only = argv[argv.index("--only") + 1].split(",") if "--only" in argv else None
    if only is not None and "--write" in argv:
        sys.exit("tests.golden: --write rewrites every case; it does not take --only")
    backend.init(threads=threads)
    out = {case_key(*case): run_case(*case) for case in CASES
           if only is None or case_key(*case) in only}
    text = json.dumps(out, indent=2, sort_keys=True) + "\n"
    print(text, end="", flush=True)
    if "--write" in argv:
        DIGESTS.parent.mkdir(exist_ok=True)
        DIGESTS.write_text(text)


if __name__ == "__main__":
    main(sys.argv[1:])
