"""`taiphero bench`'s kernel part: each Taichi kernel's throughput, side by side with
numpy, scipy and OpenCV (taiphero.kernels.reference), and the memory-bandwidth bound.

Every figure is a rate measured here and now: a case runs once to compile and
warm up, then in repeats of at least `min_time` seconds; the best repeat counts
(the least disturbed by other work on the machine).
"""

import logging
import os
import time
from collections.abc import Callable, Iterable

import cv2
import numpy as np
import taichi as ti
from scipy import ndimage

from taiphero import kernels as K
from taiphero.core.config import load_scenario
from taiphero.core.maps import load_ros_map
from taiphero.kernels import lidar
from taiphero.kernels import reference as ref
from taiphero.world.arena import scenario_map

log = logging.getLogger(__name__)

EVAPORATION, DIFFUSION, DT = 0.01, 0.05, 1.0
# the depot swarm: home in its widest free space, one resource (q 100) at the far end
DEPOT_HOME, DEPOT_RESOURCE = (4.62, 7.73), (27.73, 8.68)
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
    """Where the real ROS maps are: $TAIPHERO_SHARED_MAPS, else ../shared/maps beside
    the source tree (the repository's root: three levels above this file), else beside
    the working directory."""
    if "TAIPHERO_SHARED_MAPS" in os.environ:
        return os.environ["TAIPHERO_SHARED_MAPS"]
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    candidates = [os.path.join(os.path.dirname(d), "shared", "maps")
                  for d in (root, os.getcwd())]
    return next((c for c in candidates if os.path.isdir(c)), candidates[0])


def entry(name, impl, value, unit, **extra) -> dict:
    return {"name": name, "impl": impl, "value": float(value), "unit": unit, **extra}


def bench_bandwidth(min_time: float) -> list[dict]:
    n = 2048 * 2048 * 4  # 64 MiB per array: far beyond the caches
    a = np.random.default_rng(0).random(n, dtype=np.float32)
    b = np.empty_like(a)
    fa, fb = _field(a, ti.f32), ti.field(ti.f32, n)
    gbs = COPY_BYTES * n / 1e9
    return [
        entry("memory copy bandwidth", "taichi", best_rate(lambda: _copy(fa, fb), gbs, min_time),
              "GB/s"),
        entry("memory copy bandwidth", "numpy", best_rate(lambda: np.copyto(b, a), gbs,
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
            out.append(entry(f"stencil {label}", impl, rate, "Gcell/s", cells=cells,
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
        out.append(entry(name, "taichi", rate, "Mray/s", robots=n, threads=threads))
        out.append(entry(name, "taichi per core", rate / threads, "Mray/s", robots=n,
                         threads=threads))

        def jumping_scan():
            counter[0] += 1
            K.scan(fo, pose, ranges, res, counter=counter[0], clear=fc)

        progress(f"raycast {n} robots taichi, jumping free cells")
        out.append(entry(name, "taichi jumping free cells", best_rate(
            jumping_scan, rays, min_time), "Mray/s", robots=n, threads=threads))
        if n <= numpy_upto:
            progress(f"raycast {n} robots numpy")
            out.append(entry(name, "numpy", best_rate(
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
        out.append(entry(name, "taichi", k_rate, "Mrobot/s", robots=n))
        out.append(entry(name, "numpy", np_rate, "Mrobot/s", robots=n))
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
    from taiphero.robot.dstar_lite import DStarLite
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
            out.append(entry(f"D* Lite first plan, {name}", impl, 1e3 / best_rate(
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

            out.append(entry(f"D* Lite replan after a local change, {name}", impl,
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
        out.append(entry(f"amcl update {n} robots", "taichi", ms, "ms", robots=n,
                         particles=int(filt.count.mean())))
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
        out.append(entry(f"inflation of {n} changed costmaps", impl, rate,
                         "k updates/s", robots=n))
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
            out.append(entry("stencil 2048x2048 bandwidth bound", "taichi", bound, "Gcell/s"))
            out.append(entry("stencil 2048x2048 share of bound", "taichi",
                             100 * r["value"] / bound, "%"))
    return out
