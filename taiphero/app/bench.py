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
from collections.abc import Callable, Iterable

import cv2
import numpy as np
import taichi as ti
from scipy import ndimage
from tqdm import tqdm

from taiphero import kernels as K
from taiphero.core import backend
from taiphero.core.config import load_scenario
from taiphero.core.errors import InputError
from taiphero.core.maps import OccupancyMap, load_ros_map
from taiphero.engine.drive import DriveSim
from taiphero.kernels import lidar
from taiphero.kernels import reference as ref
from taiphero.robot.move_base import Status
from taiphero.world.arena import scenario_map
from taiphero.world.physics import grid_start_poses

log = logging.getLogger(__name__)

EVAPORATION, DIFFUSION, DT = 0.01, 0.05, 1.0
# useful bytes per stencil cell update: read P (4) and the free mask (1), write P' (4)
STENCIL_BYTES = 9
COPY_BYTES = 8


def best_rate(fn: Callable[[], object], work: float, min_time: float, repeats: int = 5) -> float:
    """work / seconds of one call, best of `repeats` timed rounds of >= min_time each."""
    fn()
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-7)
    n = max(1, int(min_time / once))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return work / best


def _field(arr: np.ndarray, dtype) -> ti.Field:
    f = ti.field(dtype, arr.shape)
    f.from_numpy(np.ascontiguousarray(arr))
    return f


@ti.kernel
def _copy(src: ti.template(), dst: ti.template()):
    for I in ti.grouped(src):
        dst[I] = src[I]


def shared_maps_dir() -> str:
    """Where the real ROS maps are: $TAIPHERO_SHARED_MAPS, else ../shared/maps."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.environ.get("TAIPHERO_SHARED_MAPS",
                          os.path.join(os.path.dirname(here), "shared", "maps"))


def _record(name, impl, value, unit, **extra) -> dict:
    return {"name": name, "impl": impl, "value": float(value), "unit": unit, **extra}


def bench_bandwidth(min_time: float) -> list[dict]:
    n = 2048 * 2048 * 4  # 64 MiB per array: far beyond the caches
    a = np.random.default_rng(0).random(n, dtype=np.float32)
    b = np.empty_like(a)
    fa, fb = _field(a, ti.f32), ti.field(ti.f32, n)
    gbs = COPY_BYTES * n / 1e9
    return [
        _record("memory copy bandwidth", "taichi", best_rate(lambda: _copy(fa, fb), gbs, min_time),
                "GB/s"),
        _record("memory copy bandwidth", "numpy", best_rate(lambda: np.copyto(b, a), gbs,
                                                            min_time), "GB/s"),
    ]


def stencil_cases(quick: bool) -> list[tuple[str, int, int, int, np.ndarray | None]]:
    """(label, maps, H, W, free mask or None) for each benchmarked grid."""
    if quick:
        return [("120x200", 1, 120, 200, None), ("31x3x120x200", 93, 120, 200, None)]
    cases = [("120x200", 1, 120, 200, None), ("31x3x120x200", 93, 120, 200, None),
             ("512x512", 1, 512, 512, None), ("2048x2048", 1, 2048, 2048, None)]
    path = os.path.join(shared_maps_dir(), "warehouse.yaml")
    if os.path.exists(path):
        wh = load_ros_map(path)
        h, w = wh.data.shape
        cases.append((f"warehouse {h}x{w}", 1, h, w, wh.free_mask().astype(np.uint8)))
    else:
        log.warning("warehouse map not found at %s: skipping that size", path)
    return cases


def bench_stencil(cases, min_time: float, progress) -> list[dict]:
    out = []
    kernel3 = np.array([[0, DIFFUSION * DT, 0],
                        [DIFFUSION * DT, 1 - 4 * DIFFUSION * DT, DIFFUSION * DT],
                        [0, DIFFUSION * DT, 0]], np.float32) * np.float32(1 - EVAPORATION * DT)
    for label, M, H, W, free in cases:
        gen = np.random.default_rng(1)
        p = np.floor(gen.uniform(0, 100, (1, M, H, W))).astype(np.float32)
        if free is None:
            free = np.ones((H, W), np.uint8)
            free[[0, -1], :] = 0
            free[:, [0, -1]] = 0
        free3 = free[None]
        cells = p.size
        src, dst, ff = _field(p, ti.f32), _field(np.zeros_like(p), ti.f32), _field(free3, ti.u8)
        state = [src, dst]

        def taichi_step():
            K.evaporate_diffuse(state[0], state[1], ff, EVAPORATION, DIFFUSION, DT, True)
            state.reverse()

        flat = p.reshape(M, H, W)
        o2 = np.empty((H, W), np.float32)

        def cv2_step():
            for m in range(M):
                cv2.filter2D(flat[m], -1, kernel3, dst=o2, borderType=cv2.BORDER_REPLICATE)

        def scipy_step():
            for m in range(M):
                ndimage.convolve(flat[m], kernel3, output=o2, mode="nearest")

        impls = [("taichi", taichi_step), ("cv2", cv2_step), ("scipy", scipy_step),
                 ("numpy", lambda: ref.evaporate_diffuse(p, free3, EVAPORATION, DIFFUSION, DT))]
        for impl, fn in impls:
            progress(f"stencil {label} {impl}")
            t = min_time if impl in ("taichi", "cv2") else min_time / 2
            rate = best_rate(fn, cells / 1e9, t)
            out.append(_record(f"stencil {label}", impl, rate, "Gcell/s", cells=cells,
                               walls=impl in ("taichi", "numpy")))
    return out


def _robots_in_free_space(occ_free: np.ndarray, n: int, seed: int) -> np.ndarray:
    """float32 (1, n, 3) poses in cell coordinates at random free cells."""
    gen = np.random.default_rng(seed)
    iy, ix = np.nonzero(occ_free)
    pick = gen.integers(0, iy.size, n)
    pose = np.stack([ix[pick] + gen.random(n), iy[pick] + gen.random(n),
                     gen.uniform(-np.pi, np.pi, n)], axis=-1)
    return pose[None].astype(np.float32)


def bench_raycast(robot_counts: Iterable[int], min_time: float, progress,
                  numpy_upto: int) -> list[dict]:
    scenario = load_scenario("one")
    occ = scenario_map(scenario)
    res = occ.frame.resolution
    blocked = occ.occupied_mask().astype(np.uint8)[None]
    fo = _field(blocked, ti.u8)
    fc = _field(lidar.clearance(blocked), ti.u8)
    out = []
    for n in robot_counts:
        threads = 1 if n * 360 < lidar.SERIAL_BELOW_RAYS else (os.cpu_count() or 1)
        pose = _robots_in_free_space(occ.free_mask(), n, seed=n)
        ranges = np.zeros((1, n, 360), np.float32)
        rays = n * 360 / 1e6
        counter = [0]

        def taichi_scan():
            counter[0] += 1
            K.scan(fo, pose, ranges, res, counter=counter[0])

        progress(f"raycast {n} robots taichi")
        rate = best_rate(taichi_scan, rays, min_time)
        name = f"raycast {n} robots"
        out.append(_record(name, "taichi", rate, "Mray/s", robots=n, threads=threads))
        out.append(_record(name, "taichi per core", rate / threads, "Mray/s", robots=n,
                           threads=threads))

        def jumping_scan():
            counter[0] += 1
            K.scan(fo, pose, ranges, res, counter=counter[0], clear=fc)

        progress(f"raycast {n} robots taichi, jumping free cells")
        out.append(_record(name, "taichi jumping free cells", best_rate(
            jumping_scan, rays, min_time), "Mray/s", robots=n, threads=threads))
        if n <= numpy_upto:
            progress(f"raycast {n} robots numpy")
            out.append(_record(name, "numpy", best_rate(
                lambda: ref.scan(blocked, pose, 360, res), rays, min_time / 2, repeats=1),
                "Mray/s", robots=n))
    return out


def bench_sectors(robot_counts: Iterable[int], min_time: float, progress) -> list[dict]:
    scenario = load_scenario("one")
    occ = scenario_map(scenario)
    H, W = occ.data.shape
    gen = np.random.default_rng(2)
    maps = np.floor(gen.uniform(0, 100, (1, 1, H, W))).astype(np.float32)
    fm = _field(maps, ti.f32)
    cfg = scenario.sensor
    res = occ.frame.resolution
    out = []
    for n in robot_counts:
        pose = _robots_in_free_space(occ.free_mask(), n, seed=n)
        sums = np.zeros((1, n, cfg.sectors), np.float32)
        progress(f"sector sums {n} robots")
        k_rate = best_rate(lambda: K.sector_sums(fm, pose, sums, cfg.radius_m, res,
                                                 cfg.angle_deg), n / 1e6, min_time)
        np_rate = best_rate(lambda: ref.sector_sums(maps, pose, cfg.sectors, cfg.radius_m, res,
                                                    cfg.angle_deg), n / 1e6, min_time / 2,
                            repeats=1)
        name = f"sector sums {n} robots"
        out.append(_record(name, "taichi", k_rate, "Mrobot/s", robots=n))
        out.append(_record(name, "numpy", np_rate, "Mrobot/s", robots=n))
    return out


def _planner_cases(maps_dir: str | None):
    """(name, costmap, start, goal): scenario two home to resource B, and, where the
    shared maps are, the depot from the swarm's home to its resource."""
    from taiphero.robot.costmap import Costmap

    cases = []
    two = load_scenario("two")
    sources = [("scenario two", scenario_map(two), (two.home.x, two.home.y),
                (two.resources[0].x, two.resources[0].y))]
    yaml = os.path.join(maps_dir or shared_maps_dir(), "depot.yaml")
    if os.path.isfile(yaml):
        sources.append(("depot", load_ros_map(yaml), DEPOT_HOME, DEPOT_RESOURCE))
    for name, occ, a, b in sources:
        cm = Costmap(occ)
        (sx, sy), (gx, gy) = cm.frame.cell_of(*a), cm.frame.cell_of(*b)
        cases.append((name, cm, (int(sy), int(sx)), (int(gy), int(gx))))
    return cases


def bench_planner(min_time: float, progress, maps_dir: str | None = None) -> list[dict]:
    """D* Lite from home to a resource: the first plan and the repair after 20 cells
    next to the path turn lethal (an obstacle the laser saw) and clear again, for the
    Python planner (first search seeded by a scipy Dijkstra field) and the compiled one
    (taiphero.robot.planner_pool, the paper's Initialize(), as the simulation uses it)."""
    from taiphero.robot.planner import DStarLite
    from taiphero.robot.planner_pool import PlannerPool

    out = []
    for name, cm, start, goal in _planner_cases(maps_dir):
        cost = cm.traversal_cost()
        pool = PlannerPool(1, cost.shape)
        makers = {"python": lambda: DStarLite(cost, goal),
                  "taichi": lambda: pool.planner(0, cost, goal)}
        path = DStarLite(cost, goal).plan(start)
        iy, ix = path[len(path) // 2]
        block = [(iy + dy, ix + dx) for dy in range(-2, 2) for dx in range(-2, 3)]
        for impl, make in makers.items():
            progress(f"planner {name} {impl}")
            out.append(_record(f"D* Lite first plan, {name}", impl, 1e3 / best_rate(
                lambda make=make: make().plan(start), 1.0, min_time), "ms"))
            planner = make()
            planner.plan(start)
            state = [True]

            def replan(planner=planner, state=state):
                for y, x in block:
                    cm.sensed[y, x] = state[0]
                state[0] = not state[0]
                planner.update_cells(cm.update(), cm.traversal_cost())
                planner.plan(start)

            out.append(_record(f"D* Lite replan after a local change, {name}", impl,
                               1e3 / best_rate(replan, 1.0, min_time), "ms"))
    return out


def bench_amcl(robot_counts: Iterable[int], min_time: float, progress) -> list[dict]:
    """One amcl filter update (motion, likelihood field over 180 beams, estimate,
    resampling) of 500 particles for every robot at once, in scenario one."""
    from taiphero.robot.amcl import AMCL

    occ = scenario_map(load_scenario("one"))
    blocked = _field(occ.occupied_mask().astype(np.uint8)[None], ti.u8)
    out = []
    for n in robot_counts:
        pose_cells = _robots_in_free_space(occ.free_mask(), n, seed=n)
        ranges = np.zeros((1, n, 360), np.float32)
        K.scan(blocked, pose_cells, ranges, occ.frame.resolution)
        x, y = occ.frame.cell_to_world(pose_cells[0, :, 0], pose_cells[0, :, 1])
        poses = np.stack([x, y, pose_cells[0, :, 2]], axis=-1)[None].astype(np.float64)
        filt = AMCL([occ], n, 360, 3.5, seeds=[1])
        filt.reset(poses, poses)
        state = {"odom": poses.copy()}

        def update():
            state["odom"][..., 0] += 0.25  # past update_min_d: every robot filters
            filt.update(state["odom"], ranges)

        progress(f"amcl {n} robots")
        ms = 1e3 / best_rate(update, 1.0, min_time)
        out.append(_record(f"amcl update {n} robots", "taichi", ms, "ms", robots=n,
                           particles=filt.p.particles))
    return out


def bench_inflation(worlds: int, min_time: float, progress) -> list[dict]:
    """Every costmap's inflation after a scan changed its obstacle layer, as the
    simulation does it (kernels.inflation, one launch for all robots) and per robot
    (Costmap.update on the changed window, OpenCV's EDT): scenario one, 3 robots per
    world, each seeing another robot's footprint appear 0.5-2 m away and vanish again."""
    from taiphero.robot.costmap import Costmap, CostmapStack, update_stack

    occ = scenario_map(load_scenario("one"))
    h, w = occ.frame.shape
    R = 3
    stack = CostmapStack(worlds, R, (h, w))
    mine = [Costmap(occ, stack=stack, at=(b, r)) for b in range(worlds) for r in range(R)]
    alone = [Costmap(occ) for _ in mine]
    gen = np.random.default_rng(4)
    iy, ix = np.nonzero(occ.free_mask())
    pick = gen.choice(len(iy), len(mine))
    boxes = np.empty((worlds, R, 4), np.int32)
    each = boxes.reshape(-1, 4)  # a view: robot k's box
    for k, (y, x) in enumerate(zip(iy[pick], ix[pick], strict=True)):
        each[k] = (y, min(y + 5, h - 1), x, min(x + 4, w - 1))

    def toggle(costmaps, on: bool):
        for (y0, y1, x0, x1), cm in zip(each, costmaps, strict=True):
            cm.sensed[y0:y1 + 1, x0:x1 + 1] = on

    def kernel():
        for on in (True, False):
            toggle(mine, on)
            update_stack(stack, mine, boxes)

    def opencv():
        for on in (True, False):
            toggle(alone, on)
            for box, cm in zip(each, alone, strict=True):
                cm.update(tuple(box))

    n = worlds * R
    out = []
    for impl, fn in (("taichi", kernel), ("opencv", opencv)):
        progress(f"inflation {n} robots {impl}")
        rate = best_rate(fn, 2 * n / 1e3, min_time)
        out.append(_record(f"inflation of {n} changed costmaps", impl, rate,
                           "k updates/s", robots=n))
    return out


def realtime_factor(occ_map: OccupancyMap, n_robots: int, home: tuple[float, float],
                    goals: np.ndarray, sim_s: float = 60.0, seed: int = 0) -> dict:
    """Drive n robots between goals for sim_s seconds; simulated / wall-clock time, by phase."""
    start = grid_start_poses(occ_map, n_robots, home)
    sim = DriveSim(occ_map, start, seed=seed)
    k = 0
    t0 = time.perf_counter()
    while sim.t < sim_s:
        for nav in sim.nav:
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
    out = [_record("drive-only 3 robots, scenario one", "real-time factor",
                   res["realtime_factor"], "x", sim_s=sim_s),
           _record("drive-only 3 robots, scenario one", "robot-seconds per second",
                   res["robot_seconds_per_s"], "robot-s/s")]
    for phase in ("sense", "plan+control", "act"):
        out.append(_record("drive-only 3 robots, scenario one", f"{phase} share",
                           100 * res[f"{phase}_s"] / res["wall_s"], "%"))
    return out


# simulated before timing: every kernel compiled. The local pheromone maps ping-pong
# between two fields at each evaporation (5 s, 10 s, ...), and a kernel compiles once
# per order of its fields, so the warm-up runs past the second one.
WARMUP_S = 11.0
PHASES = ("sense", "localize", "decide", "plan+control", "act", "stigmergy", "record")

# the depot swarm: home in its widest free space, one resource (q 100) at the far end
DEPOT_HOME, DEPOT_RESOURCE = (4.62, 7.73), (27.73, 8.68)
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
    out = [_record(name, "robot-seconds per second", robots * worlds * sim_s / wall,
                   "robot-s/s", sim_s=sim_s, worlds=worlds, robots=robots, **extra),
           _record(name, "real-time factor per world", sim_s / wall, "x", sim_s=sim_s,
                   worlds=worlds, robots=robots, **extra)]
    timing = sim.drive.timing
    total = sum(v for k, v in timing.items() if k != "localize")  # sense includes it
    for phase in PHASES:
        share = timing.get(phase, 0.0) - (timing["localize"] if phase == "sense" else 0.0)
        out.append(_record(name, f"{phase} share", 100 * share / total, "%", worlds=worlds,
                           robots=robots))
    return out


def bench_simulation(sim_s: float, worlds: Iterable[int], progress) -> list[dict]:
    """The whole foraging simulation (amcl on) of scenario one with 3 robots, as 1
    world and as a batch of worlds in one process; phases by share of wall time."""
    from taiphero.foraging.sim import ForagingSim

    scenario = load_scenario("one")
    out = []
    for w in worlds:
        progress(f"simulation: scenario one, {w} worlds")
        sim = ForagingSim(scenario, seeds=list(range(w)))
        sim.run(WARMUP_S)
        sim.drive.timing = {k: 0.0 for k in sim.drive.timing}
        t0 = time.perf_counter()
        sim.run(WARMUP_S + sim_s)
        out += _simulation_records("simulation scenario one, 3 robots", sim, sim_s,
                                   time.perf_counter() - t0, 3)
    return out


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
    out = [_record(name, "robot-seconds per second", robot_s / wall, "robot-s/s",
                   worlds=worlds, sim_s=sim_s)]
    for kernel, launches, t in sorted(rows, key=lambda r: -r[2]):
        out.append(_record(name, f"kernel {kernel}", 1e6 * t / robot_s, "us per robot-s",
                           share_pct=round(100 * t / wall, 1), launches=launches))
    out.append(_record(name, "Taichi's own kernels (copies, fills)", 1e6 * own / robot_s,
                       "us per robot-s", share_pct=round(100 * own / wall, 1)))
    out.append(_record(name, "all kernels", 1e6 * kernels_s / robot_s, "us per robot-s",
                       share_pct=round(100 * kernels_s / wall, 1)))
    out.append(_record(name, "the rest (Python, pymunk, kernel launches)",
                       1e6 * (wall - kernels_s) / robot_s, "us per robot-s",
                       share_pct=round(100 * (wall - kernels_s) / wall, 1)))
    # unit costs: amcl's weighing per particle and beam, the laser per ray
    if weighed and "weigh" in took:
        out.append(_record(name, "amcl weighing, a particle and beam", 1e9 * took["weigh"][1]
                           / weighed, "ns", per_robot_s=round(weighed / robot_s)))
    if "_scan" in took:
        rays = took["_scan"][0] * worlds * sim.n * sim.drive.lidar.beams
        out.append(_record(name, "laser, a ray", 1e9 * took["_scan"][1] / rays, "ns",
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


def depot_swarm(yaml: str, robots: int, folder: str):
    """A ForagingSim of `robots` Burgers on the depot map `yaml` (on a 0.35 m lattice
    around home, one resource 23 m away); its scenario file is written to folder."""
    from taiphero.foraging.sim import ForagingSim
    from taiphero.world import physics

    path = os.path.join(folder, f"depot{robots}.toml")
    with open(path, "w") as f:
        f.write(DEPOT_SCENARIO.format(yaml=yaml, robots=robots, home_x=DEPOT_HOME[0],
                                      home_y=DEPOT_HOME[1], resource_x=DEPOT_RESOURCE[0],
                                      resource_y=DEPOT_RESOURCE[1]))
    scenario = load_scenario(path)
    occ = scenario_map(scenario)
    start = physics.grid_start_poses(occ, robots, (scenario.home.x, scenario.home.y))
    return ForagingSim(scenario, start_poses=start)


def bench_swarm(robot_counts: Iterable[int], sim_s: float, progress,
                maps_dir: str | None = None) -> list[dict]:
    """The foraging simulation on ../shared/maps/depot.yaml with growing swarms (robots
    on a 0.35 m lattice around home); skipped without the map."""
    import tempfile

    yaml = os.path.join(maps_dir or shared_maps_dir(), "depot.yaml")
    if not os.path.isfile(yaml):
        log.warning("swarm benchmark skipped: %s not found (set TAIPHERO_SHARED_MAPS)", yaml)
        return []
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in robot_counts:
            progress(f"swarm: depot, {n} robots")
            try:
                sim = depot_swarm(yaml, n, tmp)
            except InputError as e:  # too large for this machine's memory
                log.warning("swarm benchmark of %d robots skipped: %s", n, e.message)
                continue
            sim.run(WARMUP_S)
            sim.drive.timing = {k: 0.0 for k in sim.drive.timing}
            t0 = time.perf_counter()
            sim.run(WARMUP_S + sim_s)
            out += _simulation_records(f"swarm depot, {n} robots", sim, sim_s,
                                       time.perf_counter() - t0, n)
            del sim
    return out


def bandwidth_bound(records: list[dict]) -> list[dict]:
    """The stencil's share of the memory-bandwidth bound on the 2048x2048 grid.

    Bound = the best measured copy bandwidth (bytes read + written per second,
    taichi or numpy's memcpy) / 9 useful bytes per cell update.
    """
    copy = max((r["value"] for r in records if r["name"] == "memory copy bandwidth"),
               default=None)
    out = []
    for r in records:
        if r["name"] == "stencil 2048x2048" and r["impl"] == "taichi" and copy:
            bound = copy / STENCIL_BYTES
            out.append(_record("stencil 2048x2048 bandwidth bound", "taichi", bound, "Gcell/s"))
            out.append(_record("stencil 2048x2048 share of bound", "taichi",
                               100 * r["value"] / bound, "%"))
    return out


PARTS = ("kernels", "simulation", "swarm", "profile")


def run(quick: bool = False, arch: str = "cpu", show_progress: bool = True,
        swarm: Iterable[int] = (10, 30, 100, 300, 1000), parts: Iterable[str] = PARTS,
        reproduce_dir: str | None = None) -> list[dict]:
    """The benchmarks of `parts`: kernels, whole simulations, the depot swarm (`swarm`:
    its sizes), the kernel profile of scenario one; `quick` runs small cases only (for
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
        records += bench_simulation(5.0 if quick else 60.0, (1, 2) if quick else (1, 31),
                                    progress)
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
        return [_record("taiphero reproduce", "wall time", float(info["wall_s"]), "s",
                        runs=info["runs"], jobs=info["jobs"], worlds=info["worlds"])]
    except FileNotFoundError:
        raise InputError(path, None, "no reproduce.json: run `taiphero reproduce` first") \
            from None
    except (ValueError, KeyError, TypeError) as e:
        raise InputError(path, None, f"not a reproduce record ({e})") from None
