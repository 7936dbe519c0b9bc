"""Pheromone field kernels: deposit, merge, evaporation-diffusion (thesis 2.2, 2.3.1).

Every pheromone map is a Taichi field of shape (B, M, H, W), float32: B worlds,
M maps per world (the robots' local maps, or M = 1 for the central map), rows
indexed from the bottom (see taiphero.core.grid). Values stay within 0..100, the ROS
OccupancyGrid range the thesis stores them in; "integer" mode floors them as the
thesis's integer maps do. Walls are a (B, H, W) uint8 field, 1 = free cell.

Fields, not ndarrays, hold the grids: with static shapes LLVM compiles the row
loops about ten times faster than through ndarray strides (measured here).
Small per-robot inputs (poses, amounts) come in as numpy arrays (ndarray args).
"""

import numpy as np
import taichi as ti

from taiphero.kernels.launch import kernel, one_thread

P_MAX = 100.0
# Below this many cells a launch runs on one thread: the thread-pool hand-off
# costs more than the work (measured on 2 cores: 0.21 vs 0.66 Gcell/s at 120 x 200,
# 1.2 vs 1.8 at 512 x 512; parallel wins from about 1.7 million cells).
SERIAL_BELOW_CELLS = 500_000


def gaussian_blob(size: int = 11, sigma: float = 1.2, normalization: str = "peak") -> np.ndarray:
    """The thesis's discrete Gaussian deposit blob, float32 (size x size).

    "peak": the centre is 1, so a resource of quality q lays q at the robot's
    cell (the map's full range for q = 100). "sum": the blob sums to 1.
    """
    if size < 1 or size % 2 == 0:
        raise ValueError(f"blob size must be odd and >= 1, not {size}")
    if sigma <= 0:
        raise ValueError(f"blob sigma must be > 0, not {sigma}")
    r = np.arange(size) - size // 2
    g = np.exp(-(r[:, None] ** 2 + r[None, :] ** 2) / (2.0 * sigma**2))
    if normalization == "peak":
        g /= g.max()
    elif normalization == "sum":
        g /= g.sum()
    else:
        raise ValueError(f"normalization must be 'peak' or 'sum', not {normalization!r}")
    return g.astype(np.float32)


@ti.func
def clamp_p(x, integer: ti.template()):
    """clamp_i of eq. 2.5 (floor, then clamp to 0..100); without floor in float mode."""
    v = ti.min(ti.max(x, 0.0), P_MAX)
    if ti.static(integer):
        v = ti.floor(v)
    return v


@kernel
def _deposit(maps: ti.template(), blob: ti.template(), pose: ti.types.ndarray(ndim=3),
             amount: ti.types.ndarray(ndim=2), integer: ti.template(), serial: ti.template()):
    H, W = maps.shape[2], maps.shape[3]
    K = blob.shape[0]
    half = K // 2
    ti.loop_config(serialize=ti.static(serial or one_thread()))
    for b, r in ti.ndrange(maps.shape[0], maps.shape[1]):
        q = ti.cast(amount[b, r], ti.f32)
        if q > 0.0:
            cx = ti.cast(ti.floor(pose[b, r, 0]), ti.i32)
            cy = ti.cast(ti.floor(pose[b, r, 1]), ti.i32)
            for u in range(K):
                for v in range(K):
                    iy = cy + u - half
                    ix = cx + v - half
                    if 0 <= iy < H and 0 <= ix < W:  # cut at the map edge, never wrapped
                        maps[b, r, iy, ix] = clamp_p(maps[b, r, iy, ix] + q * blob[u, v],
                                                     integer)


def deposit(maps, blob, pose, amount, integer: bool = True) -> None:
    """Add amount[b, r] * blob at the cell of pose[b, r] into local map maps[b, r].

    pose: float32 (B, R, >=2) in continuous cell coordinates (x, y[, heading]);
    amount: float32 (B, R), the resource quality q, 0 where a robot lays nothing.
    """
    serial = maps.shape[0] * maps.shape[1] * blob.shape[0] ** 2 < SERIAL_BELOW_CELLS
    _deposit(maps, blob, pose, amount, bool(integer), serial)


@kernel
def _merge(local: ti.template(), central: ti.template(), serial: ti.template()):
    ti.loop_config(serialize=ti.static(serial or one_thread()))
    for b, i, j in ti.ndrange(local.shape[0], local.shape[2], local.shape[3]):
        s = 0.0
        for r in range(local.shape[1]):
            s += local[b, r, i, j]
        central[b, 0, i, j] = ti.min(s, P_MAX)


def merge(local, central) -> None:
    """central[b, 0] = clamp(sum over r of local[b, r], 0, 100): the central_p_map node.

    Summing the robots' latest maps (instead of accumulating every message) keeps
    the merge idempotent: a duplicated or lost broadcast cannot double a trail.
    """
    serial = local.shape[0] * local.shape[1] * local.shape[2] * local.shape[3] < SERIAL_BELOW_CELLS
    _merge(local, central, serial)


@kernel
def _accumulate(local: ti.template(), central: ti.template(), integer: ti.template(),
                serial: ti.template()):
    ti.loop_config(serialize=ti.static(serial or one_thread()))
    for b, i, j in ti.ndrange(local.shape[0], local.shape[2], local.shape[3]):
        v = central[b, 0, i, j]
        for r in range(local.shape[1]):
            v = clamp_p(v + local[b, r, i, j], integer)
            local[b, r, i, j] = 0.0
        central[b, 0, i, j] = v


@kernel
def _accumulate_boxes(local: ti.template(), central: ti.template(),
                      box: ti.types.ndarray(dtype=ti.i32, ndim=3), integer: ti.template()):
    ti.loop_config(serialize=ti.static(one_thread()))
    for b in range(local.shape[0]):  # worlds in parallel; robots in order within one
        for r in range(local.shape[1]):
            for i in range(box[b, r, 0], box[b, r, 1] + 1):
                for j in range(box[b, r, 2], box[b, r, 3] + 1):
                    central[b, 0, i, j] = clamp_p(central[b, 0, i, j] + local[b, r, i, j],
                                                  integer)
                    local[b, r, i, j] = 0.0


def accumulate(local, central, integer: bool = True, boxes: np.ndarray | None = None) -> None:
    """The thesis's central_p_map: for each robot's map P_r received, in robot order,
    P = clamp_i(P + P_r, 0, 100) (2.3.1). The robots' maps hold what they laid since
    their last message and are emptied once sent, so each deposit is added once.

    boxes: int32 (B, R, 4), (y_min, y_max, x_min, x_max) of each robot's map holding
    all its nonzero cells (empty where y_min > y_max): only they are added. Adding a
    zero leaves a central value as it is (it lies within 0..100, and is an integer in
    integer mode), so the result is the whole grid's, at the cost of the boxes
    rather than of every robot's whole map (a swarm of 100 on the depot: about 18
    million cells a broadcast)."""
    if boxes is not None:
        _accumulate_boxes(local, central, np.ascontiguousarray(boxes, np.int32), bool(integer))
        return
    serial = local.shape[0] * local.shape[1] * local.shape[2] * local.shape[3] < SERIAL_BELOW_CELLS
    _accumulate(local, central, bool(integer), serial)


def deposit_boxes(boxes: np.ndarray, pose: np.ndarray, amount: np.ndarray, blob_size: int,
                  shape: tuple[int, int]) -> None:
    """Grow boxes (B, R, 4) in place by the cells `deposit` writes for pose and amount
    (the blob around each depositing robot's cell, cut at the map's edge)."""
    H, W = shape
    half = blob_size // 2
    lay = np.asarray(amount, np.float32) > 0
    if not lay.any():
        return
    pose = np.asarray(pose, np.float32)
    cx = np.floor(pose[..., 0]).astype(np.int64)
    cy = np.floor(pose[..., 1]).astype(np.int64)
    for k, (c, hi) in enumerate(((cy, H), (cx, W))):
        lo_edge = np.clip(c - half, 0, hi - 1)
        hi_edge = np.clip(c + half, 0, hi - 1)
        boxes[..., 2 * k] = np.where(lay, np.minimum(boxes[..., 2 * k], lo_edge),
                                     boxes[..., 2 * k])
        boxes[..., 2 * k + 1] = np.where(lay, np.maximum(boxes[..., 2 * k + 1], hi_edge),
                                         boxes[..., 2 * k + 1])


@ti.func
def _cell(src: ti.template(), free: ti.template(), b, m, i, iu, idn, j, jl, jr, decay, gdt,
          integer: ti.template()):
    c = src[b, m, i, j]
    # No-flux walls: a flux needs both cells free. At the grid edge the clamped
    # neighbour index is the cell itself, whose difference is zero: no flux either.
    lap = (ti.cast(free[b, iu, j], ti.f32) * (src[b, m, iu, j] - c)
           + ti.cast(free[b, idn, j], ti.f32) * (src[b, m, idn, j] - c)
           + ti.cast(free[b, i, jl], ti.f32) * (src[b, m, i, jl] - c)
           + ti.cast(free[b, i, jr], ti.f32) * (src[b, m, i, jr] - c))
    v = decay * (c + gdt * ti.cast(free[b, i, j], ti.f32) * lap)
    if ti.static(integer):
        v = ti.floor(v)
    return v


@kernel
def _evaporate_diffuse(src: ti.template(), dst: ti.template(), free: ti.template(),
                       decay: ti.f32, gdt: ti.f32, integer: ti.template(), serial: ti.template()):
    H, W = src.shape[2], src.shape[3]
    # 8 rows per task grab
    ti.loop_config(serialize=ti.static(serial or one_thread()), block_dim=8)
    for b, m, i in ti.ndrange(src.shape[0], src.shape[1], H):
        iu = ti.max(i - 1, 0)
        idn = ti.min(i + 1, H - 1)
        # The interior loop has no index clamps, so LLVM keeps it branch-free.
        dst[b, m, i, 0] = _cell(src, free, b, m, i, iu, idn, 0, 0, ti.min(1, W - 1),
                                decay, gdt, integer)
        for j in range(1, W - 1):
            dst[b, m, i, j] = _cell(src, free, b, m, i, iu, idn, j, j - 1, j + 1,
                                    decay, gdt, integer)
        if W > 1:
            dst[b, m, i, W - 1] = _cell(src, free, b, m, i, iu, idn, W - 1, W - 2, W - 1,
                                        decay, gdt, integer)


def check_stable(evaporation: float, diffusion: float, dt: float) -> None:
    if evaporation < 0 or diffusion < 0 or dt <= 0:
        raise ValueError("evaporation and diffusion must be >= 0 and dt > 0")
    if diffusion * dt > 0.25:
        raise ValueError(f"unstable diffusion: gamma*dt = {diffusion * dt:g} > 1/4")
    if evaporation * dt > 1.0:
        raise ValueError(f"evaporation*dt = {evaporation * dt:g} > 1 would make pheromone negative")


def evaporate_diffuse(src, dst, free, evaporation: float, diffusion: float, dt: float,
                      integer: bool = True) -> None:
    """dst = (1 - eps*dt) * (src + gamma*dt * Laplacian5(src)), walls no-flux.

    The thesis's 3x3 kernel (gamma*dt on the four neighbours, eps*dt in the
    centre) taken literally conserves nothing; this is its evident intent,
    stable for gamma*dt <= 1/4. Integer mode floors each update as the thesis's
    integer maps do, so weak trails die sooner. src and dst must differ
    (the caller copies dst back, or swaps them).
    """
    check_stable(evaporation, diffusion, dt)
    if src is dst:
        raise ValueError("src and dst must be different fields")
    B, M, H, W = src.shape
    serial = B * M * H * W < SERIAL_BELOW_CELLS
    _evaporate_diffuse(src, dst, free, 1.0 - evaporation * dt, diffusion * dt, bool(integer),
                       serial)
