"""The `taiphero` command line.

Bad input ends in one line `taiphero: error: <file>: <field>: <message>` and exit
code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from taiphero import __version__
from taiphero.core.errors import InputError

log = logging.getLogger("taiphero")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _cmd_scenarios(args) -> int:
    from taiphero import scenarios
    from taiphero.core.config import load_scenario

    for name in scenarios.names():
        s = load_scenario(name)
        print(f"{name:8s} {s.duration_s:6.0f} s  {s.robots.count} robots  {s.description}")
    return 0


def _cmd_check(args) -> int:
    from taiphero.core.config import load_scenario, to_dict
    from taiphero.core.maps import save_ros_map
    from taiphero.foraging.sim import start_at_home
    from taiphero.world.arena import scenario_map

    scenario = load_scenario(args.scenario, args.set)
    occ = scenario_map(scenario)
    start_at_home(scenario, occ, scenario.robots.count)  # the swarm fits
    if args.json:
        print(json.dumps(to_dict(scenario), indent=2))
    else:
        f = occ.frame
        free = int(occ.free_mask().sum())
        print(f"scenario {scenario.name}: {scenario.description}")
        print(f"  map {f.width} x {f.height} cells at {f.resolution:g} m "
              f"({f.size_m[0]:.2f} m x {f.size_m[1]:.2f} m), {free} free cells, "
              f"origin {tuple(round(v, 3) for v in f.origin)}")
        h = scenario.home
        print(f"  home ({h.x:g}, {h.y:g}) r {h.radius:g} m; {scenario.robots.count} robots; "
              f"{scenario.duration_s:g} s")
        for r in scenario.resources:
            print(f"  resource {r.name} ({r.x:g}, {r.y:g}) r {r.radius:g} m, quality {r.quality:g}")
    if args.save_map:
        path = save_ros_map(occ, Path(args.save_map))
        print(f"  wrote {path} and its image", file=sys.stderr)
    return 0


def _cmd_drive(args) -> int:
    import csv

    from tqdm import tqdm

    from taiphero.core.config import load_scenario
    from taiphero.engine.goals import goal_run
    from taiphero.engine.tour import robots_map
    from taiphero.robot.nav_params import NavParams
    from taiphero.world.arena import scenario_map

    scenario = load_scenario(args.scenario, args.set)
    occ = scenario_map(scenario)
    known = robots_map(scenario, occ)
    robots = args.robots or scenario.robots.count
    with tqdm(total=robots * args.goals, unit=" goal", disable=args.no_progress) as bar:
        rows = goal_run(occ, (scenario.home.x, scenario.home.y), robots, args.goals,
                              args.seed, args.timeout, progress=bar.update,
                              localization=args.localization or scenario.localization.mode,
                              amcl=scenario.localization, robot_map=known,
                              nav=NavParams.from_config(scenario.navigation))
    ok = sum(r["status"] == "succeeded" for r in rows)
    mean_t = sum(r["time_s"] for r in rows) / max(1, len(rows))
    worst = max(r["final_error_m"] for r in rows)
    print(f"{scenario.name}: {ok} of {len(rows)} goals reached (by the robots' own estimate), "
          f"mean {mean_t:.1f} s per goal, largest true distance to a goal {worst:.3f} m")
    for r in rows:
        if r["status"] != "succeeded":
            print(f"  robot {r['robot']} goal {r['goal']} ({r['goal_x']:.2f}, "
                  f"{r['goal_y']:.2f}): {r['status']} ({r['reason']})")
    if args.out:
        with open(args.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0 if ok == len(rows) else 1


def _cmd_run(args) -> int:
    from tqdm import tqdm

    from taiphero.core.config import load_scenario
    from taiphero.foraging.sim import ForagingSim
    from taiphero.runs.record import write_run

    scenario = load_scenario(args.scenario, _run_overrides(args))
    sim = ForagingSim(scenario, seed=args.seed, baseline=args.baseline)
    with tqdm(total=int(scenario.duration_s), unit=" sim-s", disable=args.no_progress) as bar:
        sim.run(progress=bar.update)
    summary = sim.summary()
    kind = "baseline" if args.baseline else "pheromone"
    out = Path(args.out) if args.out else Path("results") / f"{scenario.name}-{kind}-{args.seed}"
    write_run(out, sim.recorder, summary, scenario, sim.robot_map)
    first = summary["time_to_first_detection_s"]
    print(f"{scenario.name} ({kind}, seed {args.seed}): collected {summary['total_collected']:g} "
          f"in {summary['deliveries']} deliveries; first resource found at "
          f"{'never' if first is None else f'{first:g} s'}; "
          f"{summary['wall_time_s']:.1f} s wall for {summary['sim_time_s']:g} s simulated; "
          f"wrote {out}")
    return 0


def _add_arch(s) -> None:
    s.add_argument("--arch", choices=["cpu", "gpu"], default=None,
                   help="Taichi backend for the kernels (cpu; gpu: CUDA where present); "
                   "worker processes follow")


def _use_arch(args) -> None:
    if getattr(args, "arch", None):
        os.environ["TAIPHERO_ARCH"] = args.arch  # spawned workers inherit it


def _add_worlds(s) -> None:
    s.add_argument("--worlds", type=_positive_int, default=16,
                   help="runs of a condition simulated together in one process, as the "
                   "worlds of one batch (16); results do not depend on it")


def _run_overrides(args) -> list[str]:
    overrides = list(args.set)
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
    if args.robots is not None:
        overrides.append(f"robots.count={args.robots}")
    return overrides


def _batch(tasks, out: Path, jobs: int, resume: bool, no_progress: bool, worlds: int,
           scheduler: str | None = None):
    from tqdm import tqdm

    from taiphero.runs import batch
    from taiphero.runs.executors import executor_for

    todo = [t for t in tasks if not (resume and batch.is_done(t))]
    with tqdm(total=round(batch.world_seconds(todo)), unit=" world-s", unit_scale=True,
              disable=no_progress, desc=f"{len(todo)} runs") as bar:
        return batch.run_batch(tasks, out, executor_for(jobs, scheduler), resume=resume,
                               progress=bar.update, worlds=worlds)


def _cmd_batch(args) -> int:
    from taiphero.runs import batch

    out = Path(args.out)
    tasks = batch.plan(args.scenarios, _seeds(args), out,
                       baseline=args.baseline or args.baseline_only,
                       pheromone=not args.baseline_only, overrides=_run_overrides(args))
    frame = _batch(tasks, out, args.jobs, args.resume, args.no_progress, args.worlds,
                   args.scheduler)
    print(f"{len(frame)} runs in {out / 'summary.csv'}")
    failed = _failed(frame)
    ok = frame[frame["status"] == "ok"] if len(frame) else frame
    if len(ok):
        cols = ["total_collected", "time_to_first_detection_s", "wall_time_s"]
        print(ok.groupby("condition")[cols].median().to_string())
    if failed:
        print(f"taiphero: {failed} runs failed (see summary.csv); --resume runs them again",
              file=sys.stderr)
    return 1 if failed else 0


def _cmd_reproduce(args) -> int:
    from taiphero.reports.results import load
    from taiphero.reports.tables import reproduction_markdown, reproduction_tables
    from taiphero.runs import batch

    out = Path(args.out)
    seeds = _seeds(args)
    # scenario three's baseline is two's run for 3000 s; scenario two's figures take
    # its first 2400 s (thesis 3.2; the report cuts them)
    tasks = (batch.plan(["one"], seeds, out, baseline=True)
             + batch.plan(["two"], seeds, out)
             + batch.plan(["two"], seeds, out, baseline=True, pheromone=False,
                          overrides=[f"duration_s={THREE_BASELINE_S:g}"])
             + batch.plan(["three"], seeds, out))
    import time

    t0 = time.perf_counter()
    frame = _batch(tasks, out, args.jobs, args.resume, args.no_progress, args.worlds)
    wall = time.perf_counter() - t0
    failed = _failed(frame)
    frame = frame[frame["status"] == "ok"] if failed else frame
    text = reproduction_markdown(reproduction_tables(load(out)))
    (out / "tables.md").write_text(text)
    print(text)
    print(f"{len(frame)} runs, {wall:.0f} s wall with --jobs {args.jobs}; tables in "
          f"{out / 'tables.md'}")
    (out / "reproduce.json").write_text(json.dumps(
        {"wall_s": round(wall, 1), "runs": len(frame), "runs_per_condition": len(seeds),
         "seeds": f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1))
         else ",".join(map(str, seeds)),
         "jobs": args.jobs, "worlds": args.worlds, "resumed": args.resume}, indent=1) + "\n")
    _write_report(out, out / "report")
    return 1 if failed else 0


def _seeds(args) -> list[int]:
    """--seeds (a range or a list), else --runs N (seeds 0..N-1, 31 by default)."""
    from taiphero.runs.batch import parse_seeds

    if args.seeds is not None:
        if args.runs is not None:
            raise InputError("--seeds", None, "give --runs or --seeds, not both")
        return parse_seeds(args.seeds)
    return list(range(31 if args.runs is None else args.runs))


def _add_seeds(s) -> None:
    s.add_argument("--runs", type=_positive_int, default=None,
                   help="seeds per condition: 0..RUNS-1 (31)")
    s.add_argument("--seeds", metavar="SEEDS", default=None,
                   help="the seeds instead: a range (100-130) or a list (1,5,9)")


def _failed(frame) -> int:
    """Print the failed runs of a batch frame, one line each; returns how many."""
    if "status" not in frame:
        return 0
    bad = frame[frame["status"] == "error"]
    for _, row in bad.iterrows():
        print(f"taiphero: run {row['condition']} seed {row['seed']} failed: {row['error']}",
              file=sys.stderr)
    return len(bad)


def _write_report(results: Path, out: Path) -> None:
    from taiphero.reports.page import write_report

    report = write_report(results, out)
    for item in report.missing:
        print(f"taiphero: missing: {item}", file=sys.stderr)
    print(f"report in {report.folder / 'report.html'} and {report.folder / 'report.md'} "
          f"({len(report.files)} files)")


def _cmd_report(args) -> int:
    results = Path(args.results)
    _write_report(results, Path(args.out) if args.out else results / "report")
    return 0


def _cmd_map(args) -> int:
    from taiphero.core.config import load_scenario
    from taiphero.core.maps import save_ros_map
    from taiphero.engine.tour import mapping_tour
    from taiphero.world.arena import scenario_map

    scenario = load_scenario(args.scenario, args.set)
    occ = scenario_map(scenario)
    recorded, info = mapping_tour(occ, (scenario.home.x, scenario.home.y), seed=args.seed,
                                  localization=args.localization)
    path = save_ros_map(recorded, Path(args.out))
    agree = (recorded.data == occ.data)[recorded.data >= 0].mean()
    print(f"{scenario.name}: mapping tour of {info['tour_length_m']:.1f} m in "
          f"{info['sim_time_s']:.0f} s simulated, {info['scans']} scans; "
          f"{100 * agree:.1f} % of the mapped cells agree with the true map; wrote {path}")
    return 0


def _cmd_render(args) -> int:
    import time

    from tqdm import tqdm

    from taiphero.app import render

    if args.size is not None and args.scale is not None:
        raise InputError("--size", None, "give --size or --scale, not both")
    size = render.parse_size(args.size) if args.size is not None else None
    render.check_output(args.out)  # before simulating
    t0 = time.perf_counter()
    overrides = list(args.set) + ([f"robots.count={args.robots}"] if args.robots else [])
    sim, duration, check = render.open_source(args.source, overrides, args.seed,
                                              args.baseline, args.duration)
    renderer = render.Renderer(sim.map, sim.scenario, scale=args.scale, size=size)
    if args.particles and sim.drive.amcl is None:
        print(f"taiphero: note: no particles to draw: localization.mode is "
              f"{sim.scenario.localization.mode}, not amcl", file=sys.stderr)
    with tqdm(total=int(duration), unit=" sim-s", disable=args.no_progress) as bar:
        info = render.render_video(sim, duration, args.out, renderer, fps=args.fps,
                                   speedup=args.speedup, rays=args.rays,
                                   particles=args.particles, paths=args.paths,
                                   progress=bar.update, after_step=check, still=args.still)
    if check is not None:
        check.finish()
    wall = time.perf_counter() - t0
    w, h = renderer.size
    what = "matches its trajectory.csv" if check is not None else f"seed {sim.seed}"
    print(f"{args.out}: {info['frames']} frames {w}x{h} at {args.fps:g} fps for "
          f"{info['sim_time_s']:g} s simulated ({what}); {wall:.1f} s wall, of which "
          f"{info['render_wall_s']:.1f} s drawing and encoding")
    return 0


# the thesis ran scenario two's baseline for scenario three's 3000 s (3.2)
THREE_BASELINE_S = 3000.0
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


def _cmd_bench(args) -> int:
    from taiphero.app import bench
    from taiphero.reports.tables import markdown_table

    records = bench.run(quick=args.quick, arch=args.arch, show_progress=not args.no_progress,
                        swarm=args.swarm, parts=args.parts, reproduce_dir=args.reproduce)
    columns = ["name", "impl", "value", "unit"]
    if any("share_pct" in r for r in records):  # the profile's share of wall time
        columns.append("share_pct")
    print(markdown_table(records, columns))
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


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
    s.set_defaults(func=_cmd_scenarios)

    s = sub.add_parser("check", help="validate a scenario and describe its map",
                       description="Load SCENARIO (a built-in name or a TOML file), apply "
                       "--set overrides, build its occupancy map and check home and resources.")
    _add_scenario(s)
    s.add_argument("--json", action="store_true", help="print the resolved config as JSON")
    s.add_argument("--save-map", metavar="FILE.yaml",
                   help="write the occupancy map in ROS map_server format (YAML + PGM)")
    s.set_defaults(func=_cmd_check)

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
    s.set_defaults(func=_cmd_drive)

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
    s.set_defaults(func=_cmd_run)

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
    s.set_defaults(func=_cmd_batch)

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
    s.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("report", help="the thesis's tables and figures from a results folder",
                       description="Read a batch or reproduce folder (summary.csv and "
                       "runs/<condition>/<seed>/) and write tables 4.1-4.3 (Markdown and CSV), "
                       "figures 4.1-4.10 (PNG), report.md and a self-contained report.html, "
                       "each beside the thesis's values. Conditions the folder lacks are "
                       "skipped and listed on stderr.")
    s.add_argument("results", metavar="RESULTS_DIR", help="the results folder")
    s.add_argument("--out", metavar="DIR", help="report folder (default RESULTS_DIR/report)")
    s.set_defaults(func=_cmd_report)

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
    s.set_defaults(func=_cmd_map)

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
    s.set_defaults(func=_cmd_render)

    s = sub.add_parser("bench", help="benchmark the kernels against numpy, scipy and OpenCV")
    s.add_argument("--json", metavar="FILE", help="also write the records as JSON")
    s.add_argument("--quick", action="store_true", help="small cases only (a smoke test)")
    s.add_argument("--arch", choices=["cpu", "gpu"], default="cpu", help="Taichi backend")
    s.add_argument("--parts", type=_parts, default=list(PARTS), metavar="LIST",
                   help=f"comma-separated parts to run, of {','.join(PARTS)} (all)")
    s.add_argument("--swarm", type=_counts, default=[10, 30, 100, 300, 1000], metavar="LIST",
                   help="robot counts of the depot swarm part (10,30,100,300,1000; a swarm "
                   "that does not fit in memory is skipped)")
    s.add_argument("--reproduce", metavar="DIR", help="also report the wall time of the "
                   "finished `taiphero reproduce` in DIR")
    _add_progress(s)
    s.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.func is not _cmd_bench:
        _use_arch(args)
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


if __name__ == "__main__":
    sys.exit(main())
