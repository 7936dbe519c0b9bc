"""AMCL kernels: a particle filter per robot, over worlds x robots x particles x beams.

As ROS amcl with turtlebot3_navigation's settings: the odometry motion model
"diff" (Thrun's sample_motion_model_odometry, amcl_odom.cpp), the likelihood-field
laser model (amcl_laser.cpp: each used beam's end point is scored by its distance
z to the nearest obstacle, pz = z_hit exp(-z^2 / (2 sigma_hit^2)) + z_rand /
range_max, and the particle's weight is multiplied by 1 + sum of pz^3 — amcl's
own ad-hoc combination), then low-variance (systematic) resampling, and the
estimate as the weighted mean of the cloud.

Particles are (B, R, N, 3) float32 fields in world metres; weights (B, R, N)
float64. Randomness is the counter-based hash (world seed, the robot's own update
count, robot, particle), so a world's filter is the same whatever the batch, the
other worlds' motion or the thread count.
Only robots whose `active` flag is set are touched by an update.
"""


import taichi as ti

from taiphero.kernels import rng
from taiphero.kernels.angles import wrap


@ti.kernel
def init_particles(particles: ti.template(), weights: ti.template(),
                   pose: ti.types.ndarray(ndim=3), sigma: ti.types.ndarray(ndim=1),
                   seeds: ti.types.ndarray(dtype=ti.u32, ndim=1), counter: ti.u32):
    """Particles ~ N(pose[b, r], diag(sigma^2)); equal weights."""
    n = particles.shape[2]
    for b, r, i in ti.ndrange(particles.shape[0], particles.shape[1], n):
        key = rng.key4(seeds[b], counter, r, i * 4)
        for c in ti.static(range(3)):
            v = ti.cast(pose[b, r, c], ti.f64) + sigma[c] * rng.normal(rng.mix32(key + c))
            if ti.static(c == 2):
                v = wrap(v)
            particles[b, r, i, c] = ti.cast(v, ti.f32)
        weights[b, r, i] = 1.0 / n


@ti.kernel
def motion(particles: ti.template(), delta: ti.types.ndarray(ndim=3),
           active: ti.types.ndarray(dtype=ti.u8, ndim=2), alphas: ti.types.ndarray(ndim=1),
           seeds: ti.types.ndarray(dtype=ti.u32, ndim=1),
           counters: ti.types.ndarray(dtype=ti.u32, ndim=2)):
    """Sample each particle's motion from the odometry step delta[b, r] =
    (rot1, trans, rot2, rot1_noise, rot2_noise), amcl_odom.cpp's diff model."""
    for b, r, i in ti.ndrange(particles.shape[0], particles.shape[1], particles.shape[2]):
        if active[b, r] != 0:
            rot1 = ti.cast(delta[b, r, 0], ti.f64)
            trans = ti.cast(delta[b, r, 1], ti.f64)
            rot2 = ti.cast(delta[b, r, 2], ti.f64)
            n1 = ti.cast(delta[b, r, 3], ti.f64)
            n2 = ti.cast(delta[b, r, 4], ti.f64)
            a1, a2, a3, a4 = alphas[0], alphas[1], alphas[2], alphas[3]
            key = rng.key4(seeds[b], counters[b, r], r, i * 4 + 1)
            rot1_hat = wrap(rot1 - ti.sqrt(a1 * n1 * n1 + a2 * trans * trans)
                             * rng.normal(rng.mix32(key)))
            trans_hat = trans - ti.sqrt(a3 * trans * trans + a4 * n1 * n1 + a4 * n2 * n2) \
                * rng.normal(rng.mix32(key + 1))
            rot2_hat = wrap(rot2 - ti.sqrt(a1 * n2 * n2 + a2 * trans * trans)
                             * rng.normal(rng.mix32(key + 2)))
            th = ti.cast(particles[b, r, i, 2], ti.f64)
            particles[b, r, i, 0] += ti.cast(trans_hat * ti.cos(th + rot1_hat), ti.f32)
            particles[b, r, i, 1] += ti.cast(trans_hat * ti.sin(th + rot1_hat), ti.f32)
            particles[b, r, i, 2] = ti.cast(wrap(th + rot1_hat + rot2_hat), ti.f32)


@ti.kernel
def weigh(particles: ti.template(), weights: ti.template(), lik: ti.template(),
          ends: ti.types.ndarray(dtype=ti.f64, ndim=3),
          counts: ti.types.ndarray(dtype=ti.i32, ndim=1),
          rows: ti.types.ndarray(dtype=ti.i32, ndim=2), frame: ti.types.ndarray(ndim=1),
          lik_outside: ti.f64):
    """weights *= 1 + sum over used beams of pz^3 (amcl's likelihood field model).

    lik: (B, H, W) pz^3 of a beam ending in each cell (taiphero.robot.amcl's
    `beam_likelihood` of the distance to the nearest obstacle: a table, so no exp
    per beam), lik_outside the value off the grid (pz^3 at max_dist); frame =
    (origin x, origin y, yaw, resolution) of that grid. rows: the (b, r) of the
    robots to weigh; ends[j, :counts[j]]: the used beams' end points of row j in the
    robot frame, in cells (taiphero.robot.amcl's `beam_ends`), so a beam costs a
    rotation and a lookup.
    """
    H, W = lik.shape[1], lik.shape[2]
    ox, oy, yaw, res = frame[0], frame[1], frame[2], frame[3]
    cy, sy = ti.cos(yaw), ti.sin(yaw)
    for j, i in ti.ndrange(rows.shape[0], particles.shape[2]):
        b, r = rows[j, 0], rows[j, 1]
        px = ti.cast(particles[b, r, i, 0], ti.f64) - ox
        py = ti.cast(particles[b, r, i, 1], ti.f64) - oy
        gx0 = (cy * px + sy * py) / res
        gy0 = (-sy * px + cy * py) / res
        th = ti.cast(particles[b, r, i, 2], ti.f64) - yaw
        c = ti.cos(th)
        s = ti.sin(th)
        p = ti.f64(1.0)
        for k in range(counts[j]):
            ex = ends[j, k, 0]
            ey = ends[j, k, 1]
            gx = gx0 + (c * ex - s * ey)
            gy = gy0 + (s * ex + c * ey)
            q = lik_outside
            if 0 <= gx < W and 0 <= gy < H:
                q = ti.cast(lik[b, ti.cast(gy, ti.i32), ti.cast(gx, ti.i32)], ti.f64)
            p += q
        weights[b, r, i] *= p


@ti.kernel
def normalize_and_estimate(particles: ti.template(), weights: ti.template(),
                           active: ti.types.ndarray(dtype=ti.u8, ndim=2),
                           estimate: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    """Normalize the weights of active robots; estimate = weighted mean (circular for
    the heading). A cloud whose weights all vanished restarts from equal weights."""
    n = particles.shape[2]
    for b, r in ti.ndrange(particles.shape[0], particles.shape[1]):
        if active[b, r] != 0:
            total = ti.f64(0.0)
            for i in range(n):
                total += weights[b, r, i]
            if not total > 0:
                for i in range(n):
                    weights[b, r, i] = 1.0
                total = ti.cast(n, ti.f64)
            mx = ti.f64(0.0)
            my = ti.f64(0.0)
            mc = ti.f64(0.0)
            ms = ti.f64(0.0)
            for i in range(n):
                w = weights[b, r, i] / total
                weights[b, r, i] = w
                th = ti.cast(particles[b, r, i, 2], ti.f64)
                mx += w * ti.cast(particles[b, r, i, 0], ti.f64)
                my += w * ti.cast(particles[b, r, i, 1], ti.f64)
                mc += w * ti.cos(th)
                ms += w * ti.sin(th)
            estimate[b, r, 0] = mx
            estimate[b, r, 1] = my
            estimate[b, r, 2] = ti.atan2(ms, mc)


@ti.kernel
def resample(src: ti.template(), dst: ti.template(), weights: ti.template(),
             active: ti.types.ndarray(dtype=ti.u8, ndim=2),
             seeds: ti.types.ndarray(dtype=ti.u32, ndim=1),
             counters: ti.types.ndarray(dtype=ti.u32, ndim=2)):
    """Low-variance resampling of active robots' clouds from src into dst (Thrun,
    Table 4.4): one random offset, N evenly spaced pointers into the cumulative
    weights; equal weights after. Inactive robots are copied unchanged."""
    n = src.shape[2]
    for b, r in ti.ndrange(src.shape[0], src.shape[1]):
        if active[b, r] != 0:
            u0 = rng.uniform01(rng.key4(seeds[b], counters[b, r], r, 0x7FFFFFFF)) / n
            c = weights[b, r, 0]
            j = 0
            for i in range(n):
                u = u0 + ti.cast(i, ti.f64) / n
                while u > c and j < n - 1:
                    j += 1
                    c += weights[b, r, j]
                for k in ti.static(range(3)):
                    dst[b, r, i, k] = src[b, r, j, k]
            for i in range(n):
                weights[b, r, i] = 1.0 / n
        else:
            for i in range(n):
                for k in ti.static(range(3)):
                    dst[b, r, i, k] = src[b, r, i, k]
