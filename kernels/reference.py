"""Plain numpy versions of every kernel: the specification the tests hold them to,
and the numpy side of the benchmark. Written for clarity, not speed (except the
stencil, which the benchmark times as the numpy-slicing implementation).
"""

import math

import numpy as np

from taiphero.kernels import rng
from taiphero.kernels.amcl import BIN_SIZE, THETA_BINS
from taiphero.kernels.angles import beam_directions
from taiphero.kernels.pheromone import P_MAX
from taiphero.kernels.rng import world_seeds
from taiphero.kernels.sectors import ANGLE_EPS, sector_bounds, sector_params

_BIG = 1e30


def clamp_i(x, integer=True):
    v = np.clip(x, 0.0, P_MAX)
    return np.floor(v) if integer else v


def deposit(maps, blob, pose, amount, integer=True):
    """maps (B, R, H, W) float32, modified in place."""
    B, R, H, W = maps.shape
    K = blob.shape[0]
    half = K // 2
    for b in range(B):
        for r in range(R):
            q = np.float32(amount[b, r])
            if q <= 0:
                continue
            cx, cy = int(np.floor(pose[b, r, 0])), int(np.floor(pose[b, r, 1]))
            y0, x0 = cy - half, cx - half
            ys, xs = slice(max(y0, 0), min(y0 + K, H)), slice(max(x0, 0), min(x0 + K, W))
            part = blob[ys.start - y0:ys.stop - y0, xs.start - x0:xs.stop - x0]
            target = maps[b, r, ys, xs]
            maps[b, r, ys, xs] = clamp_i(target + q * part, integer).astype(np.float32)


def merge(local):
    """(B, R, H, W) -> (B, 1, H, W): the clamped sum of the local maps."""
    return np.minimum(local.sum(axis=1, dtype=np.float32), np.float32(P_MAX))[:, None]


def accumulate(local, central, integer=True):
    """central (B, 1, H, W) += each local map in turn, clamp_i after each; local emptied.
    Both modified in place."""
    for r in range(local.shape[1]):
        central[:, 0] = clamp_i(central[:, 0] + local[:, r], integer).astype(np.float32)
        local[:, r] = 0.0


def evaporate_diffuse(src, free, evaporation, diffusion, dt, integer=True):
    """src (B, M, H, W) float32, free (B, H, W) 0/1 -> the next map, no-flux walls."""
    f = free.astype(np.float32)[:, None]
    p = src.astype(np.float32)
    pad_p = np.pad(p, ((0, 0), (0, 0), (1, 1), (1, 1)), mode="edge")
    pad_f = np.pad(f, ((0, 0), (0, 0), (1, 1), (1, 1)), mode="constant")  # outside: no flux
    lap = np.zeros_like(p)
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        q = pad_p[:, :, 1 + dy:pad_p.shape[2] - 1 + dy, 1 + dx:pad_p.shape[3] - 1 + dx]
        g = pad_f[:, :, 1 + dy:pad_f.shape[2] - 1 + dy, 1 + dx:pad_f.shape[3] - 1 + dx]
        lap += g * (q - p)
    out = np.float32(1.0 - evaporation * dt) * (p + np.float32(diffusion * dt) * f * lap)
    return np.floor(out) if integer else out


def sector_sums(maps, pose, n_sectors, radius_m, resolution, angle_deg=180.0, per_robot=False):
    """(B, R, n_sectors) sums, cell by cell as eq. 2.1-2.4 read."""
    B, _, H, W = maps.shape
    R = pose.shape[1]
    reach, reach2, _ = sector_params(radius_m, resolution, angle_deg)
    bounds = sector_bounds(n_sectors, angle_deg)
    out = np.zeros((B, R, n_sectors), np.float64)
    d = np.arange(-reach, reach + 1)
    dy, dx = np.meshgrid(d, d, indexing="ij")
    inside = ((dx * dx + dy * dy) <= reach2) & ((dx != 0) | (dy != 0))
    dy, dx = dy[inside], dx[inside]
    bearing = np.arctan2(dy.astype(np.float64), dx.astype(np.float64))
    for b in range(B):
        for r in range(R):
            m = r if per_robot else 0
            ix, iy = int(np.floor(pose[b, r, 0])), int(np.floor(pose[b, r, 1]))
            y, x = iy + dy, ix + dx
            ok = (y >= 0) & (y < H) & (x >= 0) & (x < W)
            rel = bearing[ok] - np.float64(pose[b, r, 2])
            rel = rel - 2.0 * math.pi * np.floor((rel + math.pi) / (2.0 * math.pi))
            vals = maps[b, m, y[ok], x[ok]].astype(np.float64)
            for l, (lo, hi) in enumerate(bounds):
                sel = (rel >= lo - ANGLE_EPS) & (rel <= hi + ANGLE_EPS)
                out[b, r, l] = vals[sel].sum()
    return out.astype(np.float32)


def box_hits(pose, dx, dy, box):
    """(B, R, K) entry distance (cells) of each ray into the nearest other robot's box."""
    B, R, K = dx.shape
    best = np.full((B, R, K), _BIG)
    x, y = pose[:, :, None, 0].astype(np.float64), pose[:, :, None, 1].astype(np.float64)
    for o in range(R):
        rx = pose[:, o, 0].astype(np.float64)[:, None, None]
        ry = pose[:, o, 1].astype(np.float64)[:, None, None]
        c = np.cos(pose[:, o, 2].astype(np.float64))[:, None, None]
        s = np.sin(pose[:, o, 2].astype(np.float64))[:, None, None]
        ox, oy = c * (x - rx) + s * (y - ry), -s * (x - rx) + c * (y - ry)
        ux, uy = c * dx + s * dy, -s * dx + c * dy
        t0, t1 = np.full(dx.shape, -_BIG), np.full(dx.shape, _BIG)
        hit = np.ones(dx.shape, bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for u, origin, lo, hi in ((ux, ox, box[0], box[1]), (uy, oy, box[2], box[3])):
                a, b = (lo - origin) / u, (hi - origin) / u
                zero = u == 0
                hit &= ~(zero & ((origin < lo) | (origin > hi)))
                t0 = np.where(zero, t0, np.maximum(t0, np.minimum(a, b)))
                t1 = np.where(zero, t1, np.minimum(t1, np.maximum(a, b)))
        t = np.where(hit & (t0 <= t1) & (t1 >= 0), np.maximum(t0, 0.0), _BIG)
        t[:, o, :] = _BIG  # a robot does not see itself
        best = np.minimum(best, t)
    return best


def scan(occ, pose, beams, resolution, range_min=0.12, range_max=3.5, sigma=0.01,
         seeds=None, counter=0, angle0=0.0, robot_box=None):
    """(B, R, beams) ranges by the same DDA, vectorized over all rays; with robot_box
    (footprint [x0, x1, y0, y1] in cells) every other robot is tested directly."""
    B, H, W = occ.shape
    R = pose.shape[1]
    b, r, k = np.meshgrid(np.arange(B), np.arange(R), np.arange(beams), indexing="ij")
    x = pose[b, r, 0].astype(np.float64)
    y = pose[b, r, 1].astype(np.float64)
    h = pose[b, r, 2].astype(np.float64)
    dirs = beam_directions(beams, angle0)
    ch, sh = np.cos(h), np.sin(h)
    dx = ch * dirs[k, 0] - sh * dirs[k, 1]
    dy = sh * dirs[k, 0] + ch * dirs[k, 1]
    ix, iy = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    sx, sy = np.where(dx > 0, 1, -1), np.where(dy > 0, 1, -1)
    # the n-th crossing of a column (row) boundary is at (off + n) * inv, in closed form
    with np.errstate(divide="ignore", invalid="ignore"):
        invx = np.where(dx == 0, _BIG, 1.0 / np.abs(dx))
        invy = np.where(dy == 0, _BIG, 1.0 / np.abs(dy))
    offx = np.where(dx > 0, ix + 1 - x, np.where(dx < 0, x - ix, 1.0))
    offy = np.where(dy > 0, iy + 1 - y, np.where(dy < 0, y - iy, 1.0))
    nx, ny = np.zeros_like(ix), np.zeros_like(iy)
    t = np.zeros_like(x)
    hit = np.zeros(x.shape, bool)
    active = np.ones(x.shape, bool)
    max_cells = range_max / resolution
    while active.any():
        active &= (t <= max_cells) & (ix >= 0) & (ix < W) & (iy >= 0) & (iy < H)
        blocked = np.zeros_like(active)
        blocked[active] = occ[b[active], iy[active], ix[active]] != 0
        hit |= blocked
        active &= ~blocked
        tx, ty = (offx + nx) * invx, (offy + ny) * invy
        step_x = active & (tx < ty)
        step_y = active & ~(tx < ty)
        t = np.where(step_x, tx, np.where(step_y, ty, t))
        nx, ix = nx + step_x, ix + np.where(step_x, sx, 0)
        ny, iy = ny + step_y, iy + np.where(step_y, sy, 0)
    if robot_box is not None:
        t_robot = box_hits(pose, dx, dy, robot_box)
        closer = t_robot < np.where(hit, t, _BIG)
        t = np.where(closer, t_robot, t)
        hit = hit | closer
    d = t * resolution
    valid = hit & (d <= range_max)
    seeds = world_seeds(B, seeds)
    noise = sigma * rng.normal_np(rng.key4_np(seeds[b], counter, r, k))
    d = d + noise
    out = np.where(valid, d, np.inf)
    out = np.where(valid & (d < range_min), -np.inf, out)
    out = np.where(valid & (d > range_max), np.inf, out)
    return out.astype(np.float32)


def amcl_weigh(particles, weights, lik, ranges, dirs, frame, step, range_max, lik_outside):
    """weights * (1 + sum over used beams of pz^3), amcl's likelihood-field model, with
    pz^3 per cell from the table `lik` (lik_outside off the grid). Every step-th beam
    with a finite return inside range_max is used, its end point rotated from the
    robot frame into the grid's by the particle's heading."""
    ox, oy, yaw, res = frame
    H, W = lik.shape[-2:]
    out = weights.astype(np.float64).copy()
    B, R, N, _ = particles.shape
    for b in range(B):
        for r in range(R):
            px, py, th = (particles[b, r, :, c].astype(np.float64) for c in range(3))
            px, py = px - ox, py - oy
            gx0 = ((np.cos(yaw) * px + np.sin(yaw) * py) / res)[:, None]
            gy0 = ((-np.sin(yaw) * px + np.cos(yaw) * py) / res)[:, None]
            c, s = np.cos(th - yaw)[:, None], np.sin(th - yaw)[:, None]
            k = np.arange(0, ranges.shape[2], step)
            z = ranges[b, r, k].astype(np.float64)
            use = (z > 0) & (z < range_max)
            k, z = k[use], z[use]
            bx, by = z * dirs[k, 0] / res, z * dirs[k, 1] / res
            gx = gx0 + (c * bx - s * by)
            gy = gy0 + (s * bx + c * by)
            inside = (gx >= 0) & (gx < W) & (gy >= 0) & (gy < H)
            q = np.full(gx.shape, lik_outside)
            q[inside] = lik[b, gy[inside].astype(int), gx[inside].astype(int)]
            out[b, r] *= 1.0 + q.sum(axis=1)
    return out


def kld_limit(k, min_n, max_n, err, z):
    """amcl's pf_resample_limit."""
    if k <= 1 or k > max_n:
        return max_n
    b = 2.0 / (9.0 * (k - 1))
    x = 1.0 - b + math.sqrt(b) * z
    return min(max(int(math.ceil((k - 1) / (2.0 * err) * x ** 3)), min_n), max_n)


def amcl_resample_kld(cloud, weights, seed, counter, robot, min_n, max_n, err, z):
    """One robot's pf_update_resample and its heaviest cluster's mean, as amcl.

    cloud (n, 3) float32, weights (n,); returns (new cloud (m, 3), estimate (3,)).
    Particle m is drawn with the hash key (seed, counter, robot, 0x40000000 + m) and
    amcl's discrete event sampler: the i with c[i] <= u < c[i+1].
    """
    w = np.asarray(weights, np.float64)
    c = np.concatenate([[0.0], np.cumsum(w)])
    total = c[-1]
    if not total > 0:
        c, total = np.arange(len(w) + 1, dtype=np.float64), float(len(w))
    out, bins = [], {}
    while len(out) < max_n:
        u = float(rng.key4_np(seed, counter, robot, 0x40000000 + len(out))) * (total / 2.0 ** 32)
        i = next(i for i in range(len(w)) if c[i] <= u < c[i + 1])
        p = cloud[i]
        key = tuple(int(math.floor(float(p[d]) / BIN_SIZE[d])) for d in range(3))
        key = (key[0], key[1], (key[2] + THETA_BINS // 2) % THETA_BINS - THETA_BINS // 2)
        bins.setdefault(key, []).append(len(out))
        out.append(p)
        if len(out) > kld_limit(len(bins), min_n, max_n, err, z):
            break
    # clusters: connected components of bins touching in all three indices, the
    # heading's wrapping around
    keys, label = list(bins), {}
    for start in keys:
        if start in label:
            continue
        label[start], todo = start, [start]
        while todo:
            kx, ky, kt = todo.pop()
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dt in (-1, 0, 1):
                        t = (kt + dt + THETA_BINS // 2) % THETA_BINS - THETA_BINS // 2
                        n = (kx + dx, ky + dy, t)
                        if n in bins and n not in label:
                            label[n] = start
                            todo.append(n)
    size = {}
    for key in keys:
        size[label[key]] = size.get(label[key], 0) + len(bins[key])
    best = max(size, key=lambda k: (size[k], -keys.index(k)))  # ties: the first drawn
    members = [m for key in keys if label[key] == best for m in bins[key]]
    sel = np.asarray(out, np.float64)[members]
    est = np.array([sel[:, 0].mean(), sel[:, 1].mean(),
                    math.atan2(np.sin(sel[:, 2]).sum(), np.cos(sel[:, 2]).sum())])
    return np.asarray(out, np.float32), est
