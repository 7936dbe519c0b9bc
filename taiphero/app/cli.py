"""The `taiphero` command line.

Bad input ends in one line `taiphero: error: <file>: <field>: <message>` and exit
code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from taiphero import __version__
from taiphero.app import commands
from taiphero.core import portable
from taiphero.core.errors import InputError
from taiphero.runs import WORLDS

log = logging.getLogger("taiphero")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _add_arch(s) -> None:
    s.add_argument("--arch", choices=["cpu", "gpu"], default=None,
                   help="Taichi backend for the kernels (cpu; gpu: CUDA where present); "
                   "worker processes follow")


def _add_worlds(s) -> None:
    s.add_argument("--worlds", type=_positive_int, default=WORLDS,
                   help=f"at most this many runs of a condition simulated together in one "
                   f"process, as the worlds of one batch ({WORLDS}; with --jobs above 1 a "
                   f"simulation is halved where that makes the workers finish together); "
                   f"results do not depend on it")


def _add_seeds(s) -> None:
    s.add_argument("--runs", type=_positive_int, default=None,
                   help="seeds per condition: 0..RUNS-1 (31)")
    s.add_argument("--seeds", metavar="SEEDS", default=None,
                   help="the seeds instead: a range (100-130) or a list (1,5,9)")


PARTS = ("kernels", "simulation", "swarm", "profile")  # taiphero.app.bench.PARTS, unimported


def _parts(text: str) -> list[str]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    bad = [p for p in parts if p not in PARTS]
    if bad or not parts:
        raise argparse.ArgumentTypeError(f"parts are {', '.join(PARTS)}, not {text!r}")
    return parts


def _counts(text: str) -> list[int]:
    try:
        counts = [int(v) for v in text.split(",")]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"need positive integers like 10,30,100, not {text!r}")
    return counts


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, not {text}")
    return value


def _add_set(s) -> None:
    s.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scenario value (TOML syntax), e.g. "
                   "pheromone.evaporation=0.02; repeatable")


def _add_scenario(s) -> None:
    s.add_argument("scenario", help="built-in name (see `taiphero scenarios`) or path to a TOML")
    _add_set(s)


def _add_size(s) -> None:
    s.add_argument("--robots", type=_positive_int, help="number of robots (default: scenario)")
    s.add_argument("--duration", type=_positive_float,
                   help="simulated seconds (default: scenario)")


def _add_progress(s) -> None:
    s.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="taiphero", description="Virtual-pheromone swarm robotics simulator "
                "(TurtleBot3 Burgers, Taichi kernels, pymunk).")
    p.add_argument("--version", action="version", version=f"taiphero {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.set_defaults(func=commands.cmd_scenarios)

    s = sub.add_parser("check", help="validate a scenario and describe its map",
                       description="Load SCENARIO (a built-in name or a TOML file), apply "
                       "--set overrides, build its occupancy map and check home and resources.")
    _add_scenario(s)
    s.add_argument("--json", action="store_true", help="print the resolved config as JSON")
    s.add_argument("--save-map", metavar="FILE.yaml",
                   help="write the occupancy map in ROS map_server format (YAML + PGM)")
    s.set_defaults(func=commands.cmd_check)

    s = sub.add_parser("drive", help="navigation check: robots drive to random goals",
                       description="Drive-only run (physics, laser, costmap, D* Lite, local "
                       "controller; no pheromone): each robot drives to GOALS random reachable "
                       "goals in turn. Exit code 1 if any goal was not reached.")
    _add_scenario(s)
    s.add_argument("--robots", type=_positive_int, help="number of robots (default: scenario)")
    s.add_argument("--goals", type=_positive_int, default=10, help="goals per robot (10)")
    s.add_argument("--seed", type=int, default=0, help="random seed (0)")
    s.add_argument("--timeout", type=_positive_float, default=120.0,
                   help="seconds allowed per goal (120)")
    s.add_argument("--localization", choices=["ground_truth", "odometry", "amcl"],
                   help="what the robots navigate on: their true pose, noisy wheel odometry "
                   "that drifts, or amcl's particle filter on odometry and laser (default: "
                   "the scenario's localization.mode, amcl)")
    s.add_argument("--out", metavar="FILE.csv", help="write one row per goal")
    _add_progress(s)
    s.set_defaults(func=commands.cmd_drive)

    s = sub.add_parser("run", help="one foraging run (or its baseline), recorded to a folder",
                       description="Simulate SCENARIO once: robots forage with virtual "
                       "pheromone (or, with --baseline, shuttle between home and the best "
                       "resource); write summary.json, events.csv, trajectory.csv, "
                       "pheromone.npz, map.yaml/pgm and config.json to --out.")
    _add_scenario(s)
    s.add_argument("--baseline", action="store_true", help="the best-case baseline run")
    s.add_argument("--seed", type=int, default=0, help="random seed (0)")
    _add_size(s)
    s.add_argument("--out", metavar="DIR", help="run folder (default results/NAME-KIND-SEED)")
    _add_progress(s)
    _add_arch(s)
    s.set_defaults(func=commands.cmd_run)

    s = sub.add_parser("batch", help="many runs: scenarios x seeds, in worker processes",
                       description="Run --runs seeds of each SCENARIO (pheromone, plus the "
                       "baseline with --baseline) on --jobs processes; each run's folder is "
                       "written whole under OUT/runs/<condition>/<seed>/ and OUT/summary.csv "
                       "gets a row per finished run. --resume skips finished runs.")
    s.add_argument("scenarios", nargs="+", metavar="SCENARIO")
    s.add_argument("--baseline", action="store_true", help="also run the baselines")
    s.add_argument("--baseline-only", action="store_true", help="only the baselines")
    _add_seeds(s)
    s.add_argument("--jobs", type=_positive_int, default=1, help="worker processes (1)")
    s.add_argument("--out", default="results/batch", help="batch folder (results/batch)")
    s.add_argument("--resume", action="store_true", help="skip runs already finished")
    _add_worlds(s)
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask distributed "
                   "cluster at ADDRESS (e.g. tcp://10.0.0.5:8786), or 'local' for a new "
                   "cluster of --jobs workers on this machine; same folders and summary")
    _add_size(s)
    _add_set(s)
    _add_progress(s)
    _add_arch(s)
    s.set_defaults(func=commands.cmd_batch)

    s = sub.add_parser("sweep", help="a grid of scenario values x seeds, and its report",
                       description="Run every point of SPEC (a TOML sweep spec, or a built-in "
                       "study: see --list) for its scenarios, kinds and seeds through the batch "
                       "machinery; OUT/summary.csv gets a row per run with a column per swept "
                       "key, OUT/report.md and OUT/report.html a figure per metric against "
                       "each key. The spec is checked whole before anything runs.")
    s.add_argument("spec", nargs="?", metavar="SPEC")
    s.add_argument("--list", action="store_true", help="list the built-in studies")
    s.add_argument("--out", default=None, help="sweep folder (results/sweeps/NAME)")
    s.add_argument("--jobs", type=_positive_int, default=max(1, os.cpu_count() or 1),
                   help="worker processes (default: the CPU count)")
    _add_worlds(s)
    s.add_argument("--resume", action="store_true", help="skip runs already finished")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at "
                   "ADDRESS, or 'local' for a new cluster of --jobs workers")
    s.add_argument("--seeds", metavar="SEEDS", default=None,
                   help="the seeds instead of the spec's: a range (0-3) or a list (1,5,9)")
    s.add_argument("--duration", type=_positive_float, default=None,
                   help="simulated seconds instead of the spec's or the scenarios'")
    _add_progress(s)
    _add_arch(s)
    s.set_defaults(func=commands.cmd_sweep)

    s = sub.add_parser("reproduce", help="the thesis's experiment matrix and its tables",
                       description="Scenarios one and two with their baselines and scenario "
                       "three (whose baseline is two's, run for 3000 s, as in the thesis), "
                       "--runs or --seeds seeds each, "
                       "then tables 4.1-4.3 next to the thesis's values (OUT/tables.md) and "
                       "the report (OUT/report, see `taiphero report`).")
    _add_seeds(s)
    s.add_argument("--jobs", type=_positive_int, default=max(1, os.cpu_count() or 1),
                   help="worker processes (default: the CPU count)")
    s.add_argument("--out", default="results/reproduce", help="batch folder")
    s.add_argument("--resume", action="store_true", help="skip runs already finished")
    _add_worlds(s)
    _add_progress(s)
    _add_arch(s)
    s.set_defaults(func=commands.cmd_reproduce)

    s = sub.add_parser("report", help="the thesis's tables and figures from a results folder",
                       description="Read a batch or reproduce folder (summary.csv and "
                       "runs/<condition>/<seed>/) and write tables 4.1-4.3 (Markdown and CSV), "
                       "figures 4.1-4.10 (PNG), report.md and a self-contained report.html, "
                       "each beside the thesis's values. Conditions the folder lacks are "
                       "skipped and listed on stderr. A sweep folder (points.json) gets "
                       "its sweep report written anew, in place.")
    s.add_argument("results", metavar="RESULTS_DIR", help="the results folder")
    s.add_argument("--out", metavar="DIR", help="report folder (default RESULTS_DIR/report)")
    s.set_defaults(func=commands.cmd_report)

    s = sub.add_parser("map", help="record a map by a simulated mapping tour (ROS format)",
                       description="Drive one robot through the arena and map it from its "
                       "scans at its believed pose (log-odds occupancy mapping), as the "
                       "thesis's gmapping tour; write the map as ROS map_server YAML + PGM.")
    _add_scenario(s)
    s.add_argument("--out", required=True, metavar="FILE.yaml", help="the map to write")
    s.add_argument("--seed", type=int, default=0, help="random seed (0)")
    s.add_argument("--localization", choices=["ground_truth", "odometry"], default="odometry",
                   help="what the mapping robot believes it is: slightly drifting odometry "
                   "(default) or the truth")
    s.set_defaults(func=commands.cmd_map)

    s = sub.add_parser("render", help="offscreen video of a run (MP4 or WebM)",
                       description="Simulate SCENARIO, or re-simulate a recorded RUN_DIR "
                       "(checked against its trajectory.csv), and write a video: map, "
                       "pheromone heat, resources, home, robots coloured by state with "
                       "their estimated poses, and a heads-up line.")
    s.add_argument("source", metavar="SCENARIO|RUN_DIR",
                   help="built-in name, path to a TOML, or a folder written by `taiphero run`")
    _add_set(s)
    s.add_argument("--baseline", action="store_true", help="the best-case baseline run")
    s.add_argument("--seed", type=int, help="random seed (0; a run folder has its own)")
    _add_size(s)
    s.add_argument("--out", required=True, metavar="FILE.mp4|FILE.webm",
                   help="the video; .mp4 is MPEG-4 (mp4v), .webm is VP8")
    s.add_argument("--fps", type=_positive_float, default=30.0, help="frames per second (30)")
    s.add_argument("--speedup", type=_positive_float, default=30.0,
                   help="simulated seconds per video second (30)")
    s.add_argument("--size", metavar="WxH", help="frame size in pixels, rounded down to even "
                   "(map fitted inside)")
    s.add_argument("--scale", type=_positive_float, metavar="PX_PER_M",
                   help="pixels per metre (default 100, less for maps over 12.8 m)")
    s.add_argument("--rays", action="store_true", help="draw the laser rays")
    s.add_argument("--particles", action="store_true", help="draw the AMCL particle clouds")
    s.add_argument("--paths", action="store_true", help="draw the planned paths")
    s.add_argument("--still", metavar="FILE.png", help="also save the last frame as a PNG")
    _add_progress(s)
    _add_arch(s)
    s.set_defaults(func=commands.cmd_render)

    s = sub.add_parser("bench", help="benchmark the kernels against numpy, scipy and OpenCV")
    s.add_argument("--json", metavar="FILE", help="also write the records as JSON")
    s.add_argument("--quick", action="store_true", help="small cases only (a smoke test)")
    s.add_argument("--arch", choices=["cpu", "gpu"], default="cpu", help="Taichi backend")
    s.add_argument("--parts", type=_parts, default=list(PARTS), metavar="LIST",
                   help=f"comma-separated parts to run, of {','.join(PARTS)} (all)")
    s.add_argument("--swarm", type=_counts, default=[10, 30, 100, 300, 1000], metavar="LIST",
                   help="robot counts of the depot swarm part (10,30,100,300,1000; a swarm "
                   "that does not fit in memory is skipped)")
    s.add_argument("--worlds", type=_counts, default=None, metavar="LIST",
                   help="the simulation part's batch sizes: each a simulation of that "
                   "many worlds in this process, after the per-core headline (1,31; with "
                   "--arch gpu try 1024 and more)")
    s.add_argument("--reproduce", metavar="DIR", help="also report the wall time of the "
                   "finished `taiphero reproduce` in DIR")
    s.add_argument("--compare", metavar="FILE", help="put each figure beside the same one "
                   "of an earlier `--json FILE` (e.g. of the commit before, measured in the "
                   "same session) and their ratio")
    _add_progress(s)
    s.set_defaults(func=commands.cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.func is not commands.cmd_bench:
        commands.use_arch(args)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except InputError as e:
        print(f"taiphero: error: {e.line()}", file=sys.stderr)
        return 2
    except OSError as e:  # an output that cannot be written, a file that vanished
        where = f"{e.filename}: " if e.filename else ""
        print(f"taiphero: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("taiphero: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    """The `taiphero` command: main() in a process whose numerical code paths do not
    depend on the processor (taiphero.core.portable), so a seed gives the same run on
    every machine."""
    portable.reexec(["-m", "taiphero", *sys.argv[1:]])
    sys.exit(main())


if __name__ == "__main__":
    entry()
