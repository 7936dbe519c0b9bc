"""AMCL kernels: a particle filter per robot, over worlds x robots x particles x beams.

As ROS amcl (navigation's pf.c, amcl_odom.cpp, amcl_laser.cpp) with
turtlebot3_navigation's settings: the odometry motion model "diff" (Thrun's
sample_motion_model_odometry), the likelihood-field laser model (each used beam's
end point is scored by its distance z to the nearest obstacle, pz = z_hit
exp(-z^2 / (2 sigma_hit^2)) + z_rand / range_max, and the particle's weight is
multiplied by 1 + sum of pz^3, amcl's own ad-hoc combination), then KLD-sampling
resampling (pf_update_resample: particles drawn one at a time from the weights
until the cloud holds more than pf_resample_limit of the histogram bins it fills),
and the estimate as the mean of the heaviest cluster of bins (pf_cluster_stats).

Particles are (B, R, N, 3) float32 fields in world metres, N the most a cloud may
hold; count[b, r] says how many of them robot r of world b uses now. Randomness is
the counter-based hash (world seed, the robot's own update count, robot,
particle), so a world's filter is the same whatever the batch, the other worlds'
motion or the thread count. An update touches only the robots listed in `rows`.
"""


import taichi as ti

from taiphero.kernels import rng
from taiphero.kernels.angles import wrap
from taiphero.kernels.launch import kernel, one_thread


@kernel
def init_particles(particles: ti.template(), weights: ti.template(),
                   pose: ti.types.ndarray(ndim=3), sigma: ti.types.ndarray(ndim=1),
                   seeds: ti.types.ndarray(dtype=ti.u32, ndim=1), counter: ti.u32):
    """Particles ~ N(pose[b, r], diag(sigma^2)), all N of them (amcl's pf_init starts
    with max_samples); equal weights."""
    n = particles.shape[2]
    ti.loop_config(serialize=ti.static(one_thread()))
    for b, r, i in ti.ndrange(particles.shape[0], particles.shape[1], n):
        key = rng.key4(seeds[b], counter, r, i * 4)
        for c in ti.static(range(3)):
            v = ti.cast(pose[b, r, c], ti.f64) + sigma[c] * rng.normal(rng.mix32(key + c))
            if ti.static(c == 2):
                v = wrap(v)
            particles[b, r, i, c] = ti.cast(v, ti.f32)
        weights[b, r, i] = 1.0 / n


@kernel
def motion(particles: ti.template(), count: ti.types.ndarray(dtype=ti.i32, ndim=2),
           delta: ti.types.ndarray(ndim=3), rows: ti.types.ndarray(dtype=ti.i32, ndim=2),
           alphas: ti.types.ndarray(ndim=1), seeds: ti.types.ndarray(dtype=ti.u32, ndim=1),
           counters: ti.types.ndarray(dtype=ti.u32, ndim=2)):
    """Sample each particle's motion from the odometry step delta[b, r] =
    (rot1, trans, rot2, rot1_noise, rot2_noise), amcl_odom.cpp's diff model, for the
    robots (b, r) listed in rows."""
    a1, a2, a3, a4 = alphas[0], alphas[1], alphas[2], alphas[3]
    ti.loop_config(serialize=ti.static(one_thread()))
    for j in range(rows.shape[0]):
        b, r = rows[j, 0], rows[j, 1]
        rot1 = ti.cast(delta[b, r, 0], ti.f64)
        trans = ti.cast(delta[b, r, 1], ti.f64)
        rot2 = ti.cast(delta[b, r, 2], ti.f64)
        n1 = ti.cast(delta[b, r, 3], ti.f64)
        n2 = ti.cast(delta[b, r, 4], ti.f64)
        # the spreads are the robot's, not a particle's: once per robot
        sd_rot1 = ti.sqrt(a1 * n1 * n1 + a2 * trans * trans)
        sd_trans = ti.sqrt(a3 * trans * trans + a4 * n1 * n1 + a4 * n2 * n2)
        sd_rot2 = ti.sqrt(a1 * n2 * n2 + a2 * trans * trans)
        prefix = rng.key3(seeds[b], counters[b, r], r)
        for i in range(count[b, r]):
            key = rng.key_at(prefix, i * 4 + 1)
            rot1_hat = wrap(rot1 - sd_rot1 * rng.normal(rng.mix32(key)))
            trans_hat = trans - sd_trans * rng.normal(rng.mix32(key + 1))
            rot2_hat = wrap(rot2 - sd_rot2 * rng.normal(rng.mix32(key + 2)))
            th = ti.cast(particles[b, r, i, 2], ti.f64)
            particles[b, r, i, 0] += ti.cast(trans_hat * ti.cos(th + rot1_hat), ti.f32)
            particles[b, r, i, 1] += ti.cast(trans_hat * ti.sin(th + rot1_hat), ti.f32)
            particles[b, r, i, 2] = ti.cast(wrap(th + rot1_hat + rot2_hat), ti.f32)


LANES = 4  # particles weighed side by side: one AVX2 register of float64 each
_Lanes = ti.types.vector(LANES, ti.f64)


@kernel
def weigh(particles: ti.template(), count: ti.types.ndarray(dtype=ti.i32, ndim=2),
          weights: ti.template(), lik_index: ti.template(), lik_values: ti.template(),
          ends: ti.types.ndarray(dtype=ti.f64, ndim=3),
          counts: ti.types.ndarray(dtype=ti.i32, ndim=1),
          rows: ti.types.ndarray(dtype=ti.i32, ndim=2), frame: ti.types.ndarray(ndim=1),
          lik_outside: ti.f64, width: ti.i32):
    """weights *= 1 + sum over used beams of pz^3 (amcl's likelihood field model).

    pz^3 of a beam ending in cell (b, y, x) is lik_values[lik_index[b, y * width + x]]
    (taiphero.robot.amcl's `beam_likelihood` of the distance to the nearest obstacle:
    a table, so no exp per beam; a small index grid, since distances on a grid take
    few values, so that a room's grid stays in the L1 cache; flat, (B, H * width), so
    that the four lanes find their cells together; the values in float64, so a lookup
    needs no conversion), lik_outside the value off the grid (pz^3 at max_dist);
    frame = (origin x, origin y, yaw, resolution) of that grid. rows: the (b, r) of
    the robots to weigh; ends[j, :counts[j]]: the used beams' end points of row j in
    the robot frame, in cells (taiphero.robot.amcl's `beam_ends`), so a beam costs a
    rotation and a lookup.

    LANES particles go through the beams together as one vector (with
    real_matrix_scalarize off, taiphero.core.backend, LLVM's vector instructions):
    each lane's arithmetic and its sum's order are a lone particle's, so the weights
    are the same bits.
    """
    W = width
    H = lik_index.shape[1] // width
    ox, oy, yaw, res = frame[0], frame[1], frame[2], frame[3]
    cy, sy = ti.cos(yaw), ti.sin(yaw)
    ti.loop_config(serialize=ti.static(one_thread()))
    for j, g in ti.ndrange(rows.shape[0], (particles.shape[2] + LANES - 1) // LANES):
        b, r = rows[j, 0], rows[j, 1]
        n = count[b, r]
        i0 = g * LANES
        if i0 >= n:
            continue
        gx0, gy0, c, s = _Lanes(0.0), _Lanes(0.0), _Lanes(0.0), _Lanes(0.0)
        for lane in ti.static(range(LANES)):
            i = ti.min(i0 + lane, n - 1)  # lanes past the cloud repeat its last particle
            px = ti.cast(particles[b, r, i, 0], ti.f64) - ox
            py = ti.cast(particles[b, r, i, 1], ti.f64) - oy
            gx0[lane] = (cy * px + sy * py) / res
            gy0[lane] = (-sy * px + cy * py) / res
            th = ti.cast(particles[b, r, i, 2], ti.f64) - yaw
            c[lane] = ti.cos(th)
            s[lane] = ti.sin(th)
        p = _Lanes(1.0)
        for k in range(counts[j]):
            ex = ends[j, k, 0]
            ey = ends[j, k, 1]
            gx = gx0 + (c * ex - s * ey)
            gy = gy0 + (s * ex + c * ey)
            # without branches: an end point's cell is as unpredictable as the cloud;
            # off the grid (or NaN) the cell read is (0, 0), and its value unused
            inside = (gx >= 0) & (gx < W) & (gy >= 0) & (gy < H)
            ux = ti.select(inside, gx, 0.0)
            uy = ti.select(inside, gy, 0.0)
            # each lane's cell in the flat grid, for the four at once: whole numbers
            # below 2^31, exact in float64 (a vector cast to int32 Taichi cannot emit)
            cell = ti.floor(uy) * W + ti.floor(ux)
            v = _Lanes(0.0)
            for lane in ti.static(range(LANES)):
                v[lane] = lik_values[ti.cast(lik_index[b, ti.cast(cell[lane], ti.i32)], ti.i32)]
            p += ti.select(inside, v, lik_outside)
        for lane in ti.static(range(LANES)):
            if i0 + lane < n:
                weights[b, r, i0 + lane] *= p[lane]



# histogram bins of a cloud: 0.5 m x 0.5 m x 10 degrees, amcl's kd-tree leaves
BIN_SIZE = (0.5, 0.5, 10.0 * 3.141592653589793 / 180.0)
THETA_BINS = 36  # 10-degree bins wrap around: amcl never wraps its headings, so its
# clouds never split at +-pi; wrapping the bins is the same for wrapped headings
_OFF = 1 << 20  # bin indices are offset to pack three of them into one int64


@ti.func
def kld_limit(k, min_n: ti.i32, max_n: ti.i32, err: ti.f64, z: ti.f64) -> ti.i32:
    """pf_resample_limit: the particles needed for k occupied bins (max_n for k <= 1)."""
    n = max_n
    if k > 1 and k <= max_n:
        km1 = ti.cast(k - 1, ti.f64)
        b = 2.0 / (9.0 * km1)
        x = 1.0 - b + ti.sqrt(b) * z
        n = ti.min(ti.max(ti.cast(ti.ceil(km1 / (2.0 * err) * x * x * x), ti.i32), min_n),
                   max_n)
    return n


@ti.func
def bin_key(kx, ky, kt):
    return (ti.cast(kx + _OFF, ti.i64) << 42) | (ti.cast(ky + _OFF, ti.i64) << 21) \
        | ti.cast(kt + _OFF, ti.i64)


@ti.func
def _bin_hash(key, mask):
    lo = ti.cast(key & ti.i64(0xFFFFFFFF), ti.u32)
    hi = ti.cast(key >> 32, ti.u32)
    return ti.cast(rng.mix32(lo ^ rng.mix32(hi)), ti.i32) & mask


@ti.func
def _probe(bins: ti.template(), b, r, key, stamp):
    """The slot of bin `key` in robot (b, r)'s table, or the empty slot (one with an
    old stamp) where it would go."""
    mask = bins.key.shape[2] - 1
    h = _bin_hash(key, mask)
    while bins.stamp[b, r, h] == stamp and bins.key[b, r, h] != key:
        h = (h + 1) & mask
    return h


@ti.func
def _root(bins: ti.template(), b, r, start):
    a = start
    while bins.parent[b, r, a] != a:
        bins.parent[b, r, a] = bins.parent[b, r, bins.parent[b, r, a]]  # path halving
        a = bins.parent[b, r, a]
    return a


@kernel
def resample_kld(particles: ti.template(), spare: ti.template(), weights: ti.template(),
                 cum: ti.template(), bins: ti.template(),
                 count: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 rows: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 seeds: ti.types.ndarray(dtype=ti.u32, ndim=1),
                 counters: ti.types.ndarray(dtype=ti.u32, ndim=2),
                 min_n: ti.i32, err: ti.f64, z: ti.f64,
                 estimate: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """amcl's pf_update_resample and pf_cluster_stats for the robots in rows.

    Draws particles one at a time from the weights (amcl's "naive discrete event
    sampler", here a binary search on the cumulative weights, which picks the same
    particle for the same random number), puts each into its histogram bin, and stops
    once the new cloud holds more than kld_limit(bins) particles (or all N).
    Then the occupied bins are joined into clusters, bins touching in x, y or heading
    (pf_kdtree_cluster); estimate[j] is the mean of the cluster holding the most
    particles (all weigh the same after resampling), amcl's published pose. A cloud
    whose weights all vanished is drawn from uniformly (pf_update_sensor's reset).
    bins: the struct field of per-robot hash tables (taiphero.robot.amcl's BINS);
    a slot belongs to this update when its stamp is the robot's counter.
    """
    N = particles.shape[2]
    ti.loop_config(serialize=ti.static(one_thread()))
    for j in range(rows.shape[0]):
        b, r = rows[j, 0], rows[j, 1]
        n = count[b, r]
        stamp = counters[b, r]
        total = ti.f64(0.0)
        cum[b, r, 0] = 0.0
        for i in range(n):
            total += weights[b, r, i]
            cum[b, r, i + 1] = total
        if not total > 0:
            for i in range(n):
                cum[b, r, i + 1] = ti.cast(i + 1, ti.f64)
            total = ti.cast(n, ti.f64)
        k = 0  # occupied bins
        m = 0  # particles drawn
        limit = N  # kld_limit(0); it changes only when a bin is added
        prefix = rng.key3(seeds[b], stamp, r)
        while m < N:
            u = ti.cast(rng.key_at(prefix, 0x40000000 + m), ti.f64) \
                * (total / 4294967296.0)
            # the last i with cum[i] <= u (cum[0] = 0): a binary search without
            # branches on the data, whose outcome a processor cannot predict
            lo, size = 0, n
            while size > 1:
                half = size // 2
                lo = ti.select(cum[b, r, lo + half] <= u, lo + half, lo)
                size -= half
            for c in ti.static(range(3)):
                spare[b, r, m, c] = particles[b, r, lo, c]
            kx = ti.cast(ti.floor(spare[b, r, m, 0] / BIN_SIZE[0]), ti.i32)
            ky = ti.cast(ti.floor(spare[b, r, m, 1] / BIN_SIZE[1]), ti.i32)
            kt = ti.cast(ti.floor(spare[b, r, m, 2] / BIN_SIZE[2]), ti.i32)
            kt = (kt + THETA_BINS // 2) % THETA_BINS - THETA_BINS // 2
            key = bin_key(kx, ky, kt)
            h = _probe(bins, b, r, key, stamp)
            if bins.stamp[b, r, h] != stamp:  # a new bin
                bins.stamp[b, r, h] = stamp
                bins.key[b, r, h] = key
                bins.n[b, r, h] = 0
                bins.index[b, r, h] = k
                bins.slot[b, r, k] = h
                k += 1
                limit = kld_limit(k, min_n, N, err, z)
            bins.n[b, r, h] += 1
            bins.of[b, r, m] = h
            m += 1
            if m > limit:
                break
        count[b, r] = m
        for i in range(m):
            weights[b, r, i] = 1.0 / m
            for c in ti.static(range(3)):
                particles[b, r, i, c] = spare[b, r, i, c]
        # clusters: union-find over the occupied bins, joined to their 26 neighbours.
        # Each bin looks at the 13 neighbours of one half (offsets d > 13; the others
        # are those bins' own): a neighbouring pair is joined from one of its two
        # ends, and each cluster's root is its least index in any order of joins
        for a in range(k):
            bins.parent[b, r, a] = a
        for a in range(k):
            key = bins.key[b, r, bins.slot[b, r, a]]
            kx = ti.cast((key >> 42) & ti.i64(0x1FFFFF), ti.i32) - _OFF
            ky = ti.cast((key >> 21) & ti.i64(0x1FFFFF), ti.i32) - _OFF
            kt = ti.cast(key & ti.i64(0x1FFFFF), ti.i32) - _OFF
            for d in ti.static(range(27)):
                if ti.static(d > 13):
                    nt = (kt + (d % 3 - 1) + THETA_BINS // 2) % THETA_BINS - THETA_BINS // 2
                    h = _probe(bins, b, r, bin_key(kx + d // 9 - 1, ky + d // 3 % 3 - 1, nt),
                               stamp)
                    if bins.stamp[b, r, h] == stamp:
                        ra = _root(bins, b, r, a)
                        rb = _root(bins, b, r, bins.index[b, r, h])
                        if ra != rb:  # the smaller index roots the merged cluster
                            bins.parent[b, r, ti.max(ra, rb)] = ti.min(ra, rb)
        for a in range(k):
            bins.total[b, r, a] = 0
        for a in range(k):
            ra = _root(bins, b, r, a)
            bins.parent[b, r, a] = ra
            bins.total[b, r, ra] += bins.n[b, r, bins.slot[b, r, a]]
        best = 0
        for a in range(k):
            if bins.total[b, r, a] > bins.total[b, r, best]:
                best = a
        mx, my, mc, ms = ti.f64(0.0), ti.f64(0.0), ti.f64(0.0), ti.f64(0.0)
        for i in range(m):
            if bins.parent[b, r, bins.index[b, r, bins.of[b, r, i]]] == best:
                th = ti.cast(particles[b, r, i, 2], ti.f64)
                mx += ti.cast(particles[b, r, i, 0], ti.f64)
                my += ti.cast(particles[b, r, i, 1], ti.f64)
                mc += ti.cos(th)
                ms += ti.sin(th)
        w = ti.cast(bins.total[b, r, best], ti.f64)
        estimate[j, 0] = mx / w
        estimate[j, 1] = my / w
        estimate[j, 2] = ti.atan2(ms, mc)
