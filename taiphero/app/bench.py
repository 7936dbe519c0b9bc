"""`taiphero bench`: kernel throughput, side by side with numpy, scipy and OpenCV,
whole-simulation speed (robot-seconds per second, phase shares, swarm scale), and a
profile of where a simulation's time goes, kernel by kernel.

Every figure is a rate measured here and now: a case runs once to compile and
warm up, then in repeats of at least `min_time` seconds; the best repeat counts
(the least disturbed by other work on the machine). Records are dicts
{"name", "impl", "value", "unit", ...} so that `--json` output loads in pandas.
"""

import logging
import os
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import taichi as ti
from scipy import ndimage
from tqdm import tqdm

from taiphero.app.bench_kernels import (
    DEPOT_HOME,
    DEPOT_RESOURCE,
    bandwidth_bound,
    bench_amcl,
    bench_bandwidth,
    bench_inflation,
    bench_planner,
    bench_raycast,
    bench_sectors,
    bench_stencil,
    entry,
    shared_maps_dir,
    stencil_cases,
)
from taiphero.core import backend
from taiphero.core.config import PheromoneConfig, load_scenario
from taiphero.core.errors import InputError
from taiphero.core.maps import OccupancyMap
from taiphero.core.procfs import kib_field
from taiphero.engine.drive import DriveSim
from taiphero.robot.move_base import Status
from taiphero.world.arena import scenario_map
from taiphero.world.starts import grid_start_poses

log = logging.getLogger(__name__)

def realtime_factor(occ_map: OccupancyMap, n_robots: int, home: tuple[float, float],
                    goals: np.ndarray, sim_s: float = 60.0, seed: int = 0) -> dict:
    """Drive n robots between goals for sim_s seconds; simulated / wall-clock time, by phase."""
    start = grid_start_poses(occ_map, n_robots, home)
    sim = DriveSim(occ_map, start, seed=seed)
    k = 0
    t0 = time.perf_counter()
    while sim.t < sim_s:
        for nav in sim.navs[0]:
            if nav.status is not Status.ACTIVE:
                nav.set_goal(*goals[k % len(goals)], sim.t, timeout_s=60.0, tolerance=0.1)
                k += 1
        sim.step()
    wall = time.perf_counter() - t0
    return {"realtime_factor": sim.t / wall, "robot_seconds_per_s": n_robots * sim.t / wall,
            "goals": k, **{f"{p}_s": v for p, v in sim.timing.items()}, "wall_s": wall}


def bench_drive(sim_s: float, progress) -> list[dict]:
    """Real-time factor of a drive-only run (physics, laser, costmaps, D* Lite, local
    control) of 3 robots shuttling between random goals in scenario one."""
    scenario = load_scenario("one")
    occ = scenario_map(scenario)
    gen = np.random.default_rng(5)
    iy, ix = np.nonzero(ndimage.distance_transform_edt(occ.free_mask()) * occ.frame.resolution
                        > 0.4)
    pick = gen.choice(len(iy), 64, replace=False)
    goals = np.stack(occ.frame.cell_center(ix[pick], iy[pick]), axis=1)
    progress("drive-only 3 robots")
    res = realtime_factor(occ, 3, (scenario.home.x, scenario.home.y), goals, sim_s)
    out = [entry("drive-only 3 robots, scenario one", "real-time factor",
                 res["realtime_factor"], "x", sim_s=sim_s),
           entry("drive-only 3 robots, scenario one", "robot-seconds per second",
                 res["robot_seconds_per_s"], "robot-s/s")]
    for phase in ("sense", "plan+control", "act"):
        out.append(entry("drive-only 3 robots, scenario one", f"{phase} share",
                         100 * res[f"{phase}_s"] / res["wall_s"], "%"))
    return out


# simulated before timing, so that every kernel has compiled (a few seconds each on
# this machine kind): the last ones compile at the first pheromone update and the
# broadcast after it (the default update period, that of every built-in scenario and
# of the depot)
_PHEROMONE = PheromoneConfig()
WARMUP_S = _PHEROMONE.update_period_s + 2 * _PHEROMONE.broadcast_period_s
PHASES = ("sense", "localize", "decide", "plan+control", "act", "stigmergy", "record")

DEPOT_SCENARIO = """
name = "depot"
description = "swarm scale on the depot map"
duration_s = 60
[map]
yaml = "{yaml}"
[home]
x = {home_x}
y = {home_y}
radius = 0.5
[robots]
count = {robots}
[[resources]]
name = "R"
x = {resource_x}
y = {resource_y}
radius = 0.5
quality = 100
"""


def _simulation_records(name: str, sim, sim_s: float, wall: float, robots: int,
                        **extra) -> list[dict]:
    worlds = sim.worlds
    out = [entry(name, "robot-seconds per second", robots * worlds * sim_s / wall,
                 "robot-s/s", sim_s=sim_s, worlds=worlds, robots=robots, **extra),
           entry(name, "real-time factor per world", sim_s / wall, "x", sim_s=sim_s,
                 worlds=worlds, robots=robots, **extra)]
    timing = sim.drive.timing
    total = sum(timing.values())  # the phases are timed apart
    for phase in PHASES:
        out.append(entry(name, f"{phase} share", 100 * timing.get(phase, 0.0) / total, "%",
                         worlds=worlds, robots=robots))
    return out


def bench_simulation(sim_s: float, worlds: Iterable[int], progress,
                     per_core_worlds: int = 16) -> list[dict]:
    """The whole foraging simulation (amcl on) of scenario one with 3 robots, as 1
    world and as a batch of worlds in one process; phases by share of wall time. First
    the headline per core: `per_core_worlds` worlds in a process of one thread (each of
    reproduce's workers), a process of its own since Taichi's thread count is chosen
    when it starts."""
    import multiprocessing

    from taiphero.foraging.sim import ForagingSim

    progress(f"simulation: scenario one, {per_core_worlds} worlds on one thread")
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        out = pool.apply(_one_thread_worker, (backend.current(), sim_s, per_core_worlds,
                                              WARMUP_S))
    scenario = load_scenario("one")
    for w in worlds:
        progress(f"simulation: scenario one, {w} worlds")
        sim = ForagingSim(scenario, seeds=list(range(w)))
        sim.run(WARMUP_S)
        sim.drive.timing = {k: 0.0 for k in sim.drive.timing}
        t0 = time.perf_counter()
        sim.run(WARMUP_S + sim_s)
        out += _simulation_records(f"simulation scenario one, 3 robots, {w} world"
                                   f"{'s' if w > 1 else ''} in one process", sim, sim_s,
                                   time.perf_counter() - t0, 3)
    return out


def _one_thread_worker(arch: str, sim_s: float, worlds: int, warmup_s: float) -> list[dict]:
    from taiphero.foraging.sim import ForagingSim

    backend.init(arch, threads=1)
    name = f"simulation scenario one, 3 robots, {worlds} worlds on one thread"

    def started(which: str):
        t0 = time.perf_counter()
        sim = ForagingSim(load_scenario("one"), seeds=list(range(worlds)))
        sim.run(warmup_s)
        return sim, entry(name, f"start-up of the {which} simulation in a process (build, "
                                f"{warmup_s:g} s simulated)", time.perf_counter() - t0, "s")

    # the process's first simulation compiles every kernel; the next one gets the first
    # one's fields back (taiphero.kernels.fields), with their kernels
    first, first_start = started("first")
    del first
    sim, next_start = started("next")
    sim.drive.timing = {k: 0.0 for k in sim.drive.timing}
    t0 = time.perf_counter()
    sim.run(warmup_s + sim_s)
    return _simulation_records(name, sim, sim_s, time.perf_counter() - t0, 3) + \
        [first_start, next_start]


def kernel_names() -> list[str]:
    """The names of every Taichi kernel of taiphero.kernels (the simulator's kernels)."""
    import importlib
    import pkgutil

    from taiphero import kernels as package

    names = set()
    for module in pkgutil.iter_modules(package.__path__):
        mod = importlib.import_module(f"{package.__name__}.{module.name}")
        names.update(name for name, obj in vars(mod).items()
                     if getattr(obj, "_is_wrapped_kernel", False))
    return sorted(names)


def _profile_worker(arch: str, sim_s: float, worlds: int) -> list[dict]:
    """bench_profile's measurement, in a process whose Taichi runs the kernel profiler."""
    from taiphero.foraging.sim import ForagingSim

    backend.init(arch, threads=1, profile=True)
    sim = ForagingSim(load_scenario("one"), seeds=list(range(worlds)))
    sim.run(WARMUP_S)
    ti.sync()
    ti.profiler.clear_kernel_profiler_info()
    amcl = sim.drive.amcl  # None where the scenario does not localize with amcl
    weighed = amcl.weighed if amcl else 0
    t0 = time.perf_counter()
    sim.run(WARMUP_S + sim_s)
    ti.sync()
    wall = time.perf_counter() - t0
    weighed = amcl.weighed - weighed if amcl else 0
    robot_s = worlds * sim.n * sim_s
    name = f"profile scenario one, {worlds} worlds on one thread"
    rows = []
    for kernel in kernel_names():
        # the profiler names a launch's tasks "<kernel>_c<id>_..." and matches a regex
        # prefix: "initialize" alone would also count "initialize_costmap"
        q = ti.profiler.query_kernel_profiler_info(f"{kernel}_c[0-9]")
        if q.counter:
            rows.append((kernel, q.counter, q.counter * q.avg * 1e-3))  # avg in ms
    kernels_s = ti.profiler.get_kernel_profiler_total_time()
    own = kernels_s - sum(t for *_, t in rows)  # Taichi's own: copies, fills
    took = {kernel: (launches, t) for kernel, launches, t in rows}
    out = [entry(name, "robot-seconds per second", robot_s / wall, "robot-s/s",
                 worlds=worlds, sim_s=sim_s)]
    for kernel, launches, t in sorted(rows, key=lambda r: -r[2]):
        out.append(entry(name, f"kernel {kernel}", 1e6 * t / robot_s, "us per robot-s",
                         share_pct=round(100 * t / wall, 1), launches=launches))
    out.append(entry(name, "Taichi's own kernels (copies, fills)", 1e6 * own / robot_s,
                     "us per robot-s", share_pct=round(100 * own / wall, 1)))
    out.append(entry(name, "all kernels", 1e6 * kernels_s / robot_s, "us per robot-s",
                     share_pct=round(100 * kernels_s / wall, 1)))
    out.append(entry(name, "the rest (Python, pymunk, kernel launches)",
                     1e6 * (wall - kernels_s) / robot_s, "us per robot-s",
                     share_pct=round(100 * (wall - kernels_s) / wall, 1)))
    # unit costs: amcl's weighing per particle and beam, the laser per ray
    if weighed and "weigh" in took:
        out.append(entry(name, "amcl weighing, a particle and beam", 1e9 * took["weigh"][1]
                         / weighed, "ns", per_robot_s=round(weighed / robot_s)))
    if "_scan" in took:
        rays = took["_scan"][0] * worlds * sim.n * sim.drive.lidar.beams
        out.append(entry(name, "laser, a ray", 1e9 * took["_scan"][1] / rays, "ns",
                         per_robot_s=round(rays / robot_s)))
    return out


def bench_profile(arch: str, sim_s: float, worlds: int, progress) -> list[dict]:
    """Where scenario one's time goes, in the matrix's layout (`worlds` worlds on one
    thread, as each of reproduce's processes): each Taichi kernel's own time by
    Taichi's kernel profiler, in microseconds per robot-second and as a share of the
    wall time, and the rest. In a process of its own: the profiler is chosen when
    Taichi starts, and timing every launch would slow the other parts."""
    import multiprocessing

    progress(f"profile: scenario one, {worlds} worlds")
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(_profile_worker, (arch, sim_s, worlds))


def depot_scenario_file(yaml: str, robots: int, folder: str) -> str:
    """The depot swarm's scenario file, written to folder: `robots` Burgers around
    home, one resource 23 m away, on the map `yaml`."""
    path = os.path.join(folder, f"depot{robots}.toml")
    with open(path, "w") as f:
        f.write(DEPOT_SCENARIO.format(yaml=yaml, robots=robots, home_x=DEPOT_HOME[0],
                                      home_y=DEPOT_HOME[1], resource_x=DEPOT_RESOURCE[0],
                                      resource_y=DEPOT_RESOURCE[1]))
    return path


def depot_swarm(yaml: str, robots: int, folder: str):
    """A ForagingSim of `robots` Burgers on the depot map `yaml` (on a 0.35 m lattice
    around home); its scenario file is written to folder."""
    from taiphero.foraging.sim import ForagingSim
    from taiphero.world import starts

    scenario = load_scenario(depot_scenario_file(yaml, robots, folder))
    occ = scenario_map(scenario)
    start = starts.grid_start_poses(occ, robots, (scenario.home.x, scenario.home.y))
    return ForagingSim(scenario, start_poses=start)


def bench_swarm(robot_counts: Iterable[int], sim_s: float, progress,
                maps_dir: str | None = None) -> list[dict]:
    """The foraging simulation on ../shared/maps/depot.yaml with growing swarms (robots
    on a 0.35 m lattice around home), each in a process of its own so that its memory
    per robot can be read off the process's peak; skipped without the map, and a size
    skipped where its planners and costmaps would not fit in memory."""
    import multiprocessing
    import tempfile

    from taiphero.foraging.sim import check_memory

    yaml = os.path.join(maps_dir or shared_maps_dir(), "depot.yaml")
    if not os.path.isfile(yaml):
        log.warning("swarm benchmark skipped: %s not found (set TAIPHERO_SHARED_MAPS)", yaml)
        return []
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in robot_counts:
            progress(f"swarm: depot, {n} robots")
            scenario = load_scenario(depot_scenario_file(yaml, n, tmp))
            try:
                check_memory(scenario, scenario_map(scenario).frame.shape, 1, n)
            except InputError as e:
                log.warning("swarm benchmark of %d robots skipped: %s", n, e.message)
                continue
            with multiprocessing.get_context("spawn").Pool(1) as pool:
                out += pool.apply(_swarm_worker, (backend.current(), yaml, n, sim_s, WARMUP_S))
    return out


def _swarm_worker(arch: str, yaml: str, n: int, sim_s: float, warmup_s: float) -> list[dict]:
    import tempfile

    import taiphero.foraging.sim  # noqa: F401 - imported before the memory baseline

    backend.init(arch)
    name = f"swarm depot, {n} robots"
    with tempfile.TemporaryDirectory() as tmp:
        scenario_map(load_scenario(depot_scenario_file(yaml, n, tmp)))  # the map, read
        before = kib_field("/proc/self/status", "VmHWM")
        sim = depot_swarm(yaml, n, tmp)
        sim.run(warmup_s)
        sim.drive.timing = {k: 0.0 for k in sim.drive.timing}
        t0 = time.perf_counter()
        sim.run(warmup_s + sim_s)
        out = _simulation_records(name, sim, sim_s, time.perf_counter() - t0, n)
        after = kib_field("/proc/self/status", "VmHWM")
    if before is not None and after is not None:
        out.append(entry(name, "memory per robot", (after - before) / n / 2 ** 20, "MiB",
                         robots=n, peak_mib=round(after / 2 ** 20)))
    return out


PARTS = ("kernels", "simulation", "swarm", "profile")


def run(quick: bool = False, arch: str = "cpu", show_progress: bool = True,
        swarm: Iterable[int] = (10, 30, 100, 300, 1000), parts: Iterable[str] = PARTS,
        reproduce_dir: str | None = None, worlds: Iterable[int] | None = None) -> list[dict]:
    """The benchmarks of `parts`: kernels, whole simulations (`worlds`: the batch sizes
    run in one process besides the per-core headline), the depot swarm (`swarm`: its
    sizes), the kernel profile of scenario one; `quick` runs small cases only (for
    tests and smoke runs). With reproduce_dir, also the wall time a finished `taiphero
    reproduce` recorded there."""
    backend.init(arch)
    parts = set(parts)
    min_time = 0.02 if quick else 0.15
    bar = tqdm(total=None, disable=not show_progress, unit=" case", leave=False)

    def progress(what: str):
        bar.set_description(what)
        bar.update(1)

    records = []
    if "kernels" in parts:
        if not quick:
            progress("memory bandwidth")
            records += bench_bandwidth(min_time)
        records += bench_stencil(stencil_cases(quick), min_time, progress)
        records += bandwidth_bound(records)
        counts = (3, 30) if quick else (3, 30, 300, 3000)
        records += bench_raycast(counts, min_time, progress, numpy_upto=30)
        records += bench_sectors((3, 300) if quick else (3, 3000), min_time, progress)
        records += bench_planner(min_time, progress)
        records += bench_amcl((3, 300), min_time, progress)
        records += bench_inflation(1 if quick else 31, min_time, progress)
        records += bench_drive(10.0 if quick else 120.0, progress)
    if "simulation" in parts:
        sizes = worlds or ((1, 2) if quick else (1, 31))
        records += bench_simulation(5.0 if quick else 60.0, sizes, progress,
                                    per_core_worlds=2 if quick else 16)
    if "swarm" in parts:
        records += bench_swarm((10,) if quick else swarm, 3.0 if quick else 10.0, progress)
    if "profile" in parts:
        records += bench_profile(backend.current(), 5.0 if quick else 30.0,
                                 2 if quick else 16, progress)
    if reproduce_dir is not None:
        records += reproduce_record(reproduce_dir)
    bar.close()
    arch_used = backend.current()
    for r in records:
        r.setdefault("arch", arch_used)
    return records


def reproduce_record(folder: str) -> list[dict]:
    """The wall time of the `taiphero reproduce` whose reproduce.json lies in folder."""
    import json

    from taiphero.core.errors import InputError

    path = os.path.join(folder, "reproduce.json")
    try:
        info = json.loads(open(path).read())
        return [entry("taiphero reproduce", "wall time", float(info["wall_s"]), "s",
                      runs=info["runs"], jobs=info["jobs"], worlds=info["worlds"])]
    except FileNotFoundError:
        raise InputError(path, None, "no reproduce.json: run `taiphero reproduce` first") \
            from None
    except (ValueError, KeyError, TypeError) as e:
        raise InputError(path, None, f"not a reproduce record ({e})") from None


def load_records(path: str) -> list[dict]:
    """The records of an earlier `taiphero bench --json FILE` (for --compare)."""
    import json

    try:
        records = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(path, None, "no such file (write one with `taiphero bench --json "
                         "FILE` at the commit to compare with)") from None
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(path, None, f"not a bench record file ({e})") from None
    if not isinstance(records, list):
        raise InputError(path, None, "not a bench record file (a JSON list of records)")
    for k, r in enumerate(records):
        if not isinstance(r, dict):
            raise InputError(path, f"record {k}", "not a JSON object")
        for key in ("name", "impl", "unit", "value"):
            if key not in r:
                raise InputError(path, f"record {k}", f'no "{key}"')
        if isinstance(r["value"], bool) or not isinstance(r["value"], (int, float)):
            raise InputError(path, f"record {k}.value", f"not a number: {r['value']!r}")
    return records


def beside(records: list[dict], before: list[dict]) -> list[dict]:
    """Each record with the earlier run's figure of the same name, impl and unit beside
    it ("before") and their ratio ("x before", now / before: above 1 is faster for a
    rate, slower for a time); records with no match in `before` get neither."""
    old = {(r["name"], r["impl"], r["unit"]): r["value"] for r in before}
    out = []
    for r in records:
        was = old.get((r["name"], r["impl"], r["unit"]))
        extra = {} if was is None else {"before": was, "x before": r["value"] / was
                                        if was else None}
        out.append({**r, **extra})
    return out
