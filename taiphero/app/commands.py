"""What each `taiphero` command does, once taiphero.app.cli has parsed its arguments.

Each `cmd_*` takes the parsed arguments and returns the exit code; bad input raises
InputError, which the command line turns into one line and exit code 2.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from taiphero.core.errors import InputError


def cmd_scenarios(args) -> int:
    from taiphero import scenarios
    from taiphero.core.config import load_scenario

    for name in scenarios.names():
        s = load_scenario(name)
        print(f"{name:8s} {s.duration_s:6.0f} s  {s.robots.count} robots  {s.description}")
    return 0


def cmd_check(args) -> int:
    from taiphero.core.config import load_scenario, to_dict
    from taiphero.core.maps import save_ros_map
    from taiphero.engine.tour import robots_map
    from taiphero.foraging.sim import start_at_home
    from taiphero.world.arena import scenario_map

    scenario = load_scenario(args.scenario, args.set)
    occ = scenario_map(scenario)
    start_at_home(scenario, occ, scenario.robots.count)  # the swarm fits
    robots_map(scenario, occ)  # with recorded_map: the tour's map reaches every resource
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


def cmd_drive(args) -> int:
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


def cmd_run(args) -> int:
    from tqdm import tqdm

    from taiphero.core.config import load_scenario
    from taiphero.foraging.sim import ForagingSim
    from taiphero.runs.record import write_run

    scenario = load_scenario(args.scenario, _run_overrides(args))
    sim = ForagingSim(scenario, seed=args.seed, baseline=args.baseline)
    with tqdm(total=int(scenario.duration_s), unit=" sim-s", disable=args.no_progress) as bar:
        sim.run(progress=bar.update)
    summary = sim.summary(0)
    kind = "baseline" if args.baseline else "pheromone"
    out = Path(args.out) if args.out else Path("results") / f"{scenario.name}-{kind}-{args.seed}"
    write_run(out, sim.recorders[0], summary, scenario, sim.robot_maps[0])
    first = summary["time_to_first_detection_s"]
    print(f"{scenario.name} ({kind}, seed {args.seed}): collected {summary['total_collected']:g} "
          f"in {summary['deliveries']} deliveries; first resource found at "
          f"{'never' if first is None else f'{first:g} s'}; "
          f"{summary['wall_time_s']:.1f} s wall for {summary['sim_time_s']:g} s simulated; "
          f"wrote {out}")
    return 0


def use_arch(args) -> None:
    if getattr(args, "arch", None):
        os.environ["TAIPHERO_ARCH"] = args.arch  # spawned workers inherit it


def _run_overrides(args) -> list[str]:
    overrides = list(args.set)
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
    if args.robots is not None:
        overrides.append(f"robots.count={args.robots}")
    return overrides


def _batch(tasks, out: Path, jobs: int, resume: bool, no_progress: bool, worlds: int,
           scheduler: str | None = None, columns: dict | None = None):
    from tqdm import tqdm

    from taiphero.runs import batch
    from taiphero.runs.executors import executor_for

    todo = [t for t in tasks if not (resume and batch.is_done(t))]
    with tqdm(total=round(batch.world_seconds(todo)), unit=" world-s", unit_scale=True,
              disable=no_progress, desc=f"{len(todo)} runs") as bar:
        return batch.run_batch(tasks, out, executor_for(jobs, scheduler), resume=resume,
                               progress=bar.update, worlds=worlds, columns=columns)


def _digest_line(digest: str) -> str:
    return (f"results digest (summary.csv less wall times; the same on every machine for "
            f"the same runs): {digest}")


def cmd_batch(args) -> int:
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
        print(_digest_line(batch.results_digest(out / "summary.csv")))
    if failed:
        print(f"taiphero: {failed} runs failed (see summary.csv); --resume runs them again",
              file=sys.stderr)
    return 1 if failed else 0


def cmd_reproduce(args) -> int:
    from taiphero.core import portable
    from taiphero.core.procfs import cpu_model
    from taiphero.reports.results import load
    from taiphero.reports.tables import reproduction_markdown, reproduction_tables
    from taiphero.reports.thesis import experiment_matrix
    from taiphero.runs import batch

    out = Path(args.out)
    seeds = _seeds(args)
    tasks = [task for name, baseline, duration in experiment_matrix()
             for task in batch.plan([name], seeds, out, baseline=baseline, pheromone=not baseline,
                                    overrides=[f"duration_s={duration:g}"] if duration else [])]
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
    digest = batch.results_digest(out / "summary.csv")
    print(_digest_line(digest))
    (out / "reproduce.json").write_text(json.dumps(
        {"wall_s": round(wall, 1), "runs": len(frame), "runs_per_condition": len(seeds),
         "seeds": f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1))
         else ",".join(map(str, seeds)),
         "jobs": args.jobs, "worlds": args.worlds, "resumed": args.resume,
         "results_digest": digest,
         "processor": cpu_model(), "portable_math": portable.active()}, indent=1) + "\n")
    _write_report(out, out / "report")
    return 1 if failed else 0


def cmd_sweep(args) -> int:
    import time

    from taiphero.reports.sweep import write_report
    from taiphero.runs import sweep

    if args.list:
        for name in sweep.studies():
            first = sweep.locate(name).read_text().splitlines()[0].lstrip("# ")
            print(f"{name:12s} {first}")
        return 0
    if args.spec is None:
        raise InputError("SPEC", None, "give a sweep spec (a TOML file) or the name of a "
                         "built-in study (see --list)")
    spec = sweep.load_spec(args.spec, args.seeds, args.duration)
    out = Path(args.out or Path("results") / "sweeps" / spec.name)
    tasks, columns = sweep.plan(spec, out)
    known = out / "points.json"
    if args.resume and known.is_file():
        try:
            before = json.loads(known.read_text()).get("conditions")
        except json.JSONDecodeError:
            before = None
        if before != json.loads(json.dumps(columns)):
            raise InputError(str(known), None, "this folder holds another sweep (other points); "
                             "give another --out, or drop --resume to run this one afresh")
    sweep.write_points(spec, out, columns)
    t0 = time.perf_counter()
    frame = _batch(tasks, out, args.jobs, args.resume, args.no_progress, args.worlds,
                   args.scheduler, columns)
    wall = time.perf_counter() - t0
    failed = _failed(frame)
    files = write_report(out)
    print(f"{spec.name}: {len(columns)} conditions x {len(spec.seeds)} seeds, {len(frame)} runs in "
          f"{wall:.0f} s wall with --jobs {args.jobs}; {out / 'summary.csv'}, {files[1]}")
    return 1 if failed else 0


def _seeds(args) -> list[int]:
    """--seeds (a range or a list), else --runs N (seeds 0..N-1, 31 by default)."""
    from taiphero.runs.batch import parse_seeds

    if args.seeds is not None:
        if args.runs is not None:
            raise InputError("--seeds", None, "give --runs or --seeds, not both")
        return parse_seeds(args.seeds)
    return list(range(31 if args.runs is None else args.runs))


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


def cmd_report(args) -> int:
    results = Path(args.results)
    if (results / "points.json").is_file():  # a sweep folder: its own report, in place
        from taiphero.reports.sweep import write_report

        if args.out:
            raise InputError("--out", None, "a sweep's report is written into its folder")
        files = write_report(results)
        print(f"report in {files[1]} and {files[0]}")
        return 0
    _write_report(results, Path(args.out) if args.out else results / "report")
    return 0


def cmd_map(args) -> int:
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


def cmd_render(args) -> int:
    import time

    from tqdm import tqdm

    from taiphero.app import render, replay

    if args.size is not None and args.scale is not None:
        raise InputError("--size", None, "give --size or --scale, not both")
    size = render.parse_size(args.size) if args.size is not None else None
    render.check_output(args.out)  # before simulating
    t0 = time.perf_counter()
    overrides = list(args.set) + ([f"robots.count={args.robots}"] if args.robots else [])
    sim, duration, check = replay.open_source(args.source, overrides, args.seed,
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
    what = "matches its trajectory.csv" if check is not None else f"seed {sim.seeds[0]}"
    print(f"{args.out}: {info['frames']} frames {w}x{h} at {args.fps:g} fps for "
          f"{info['sim_time_s']:g} s simulated ({what}); {wall:.1f} s wall, of which "
          f"{info['render_wall_s']:.1f} s drawing and encoding")
    return 0


def cmd_bench(args) -> int:
    from taiphero.app import bench
    from taiphero.reports.tables import markdown_table

    # an unreadable file to compare with fails now, not after the benchmarks
    before = bench.load_records(args.compare) if args.compare else None
    records = bench.run(quick=args.quick, arch=args.arch, show_progress=not args.no_progress,
                        swarm=args.swarm, parts=args.parts, reproduce_dir=args.reproduce,
                        worlds=args.worlds)
    columns = ["name", "impl", "value", "unit"]
    if before is not None:
        records = bench.beside(records, before)
        columns[3:3] = ["before", "x before"]
    if any("share_pct" in r for r in records):  # the profile's share of wall time
        columns.append("share_pct")
    print(markdown_table(records, columns))
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0
