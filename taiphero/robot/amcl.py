"""amcl: one particle filter per robot, for every robot of every world at once.

The thesis's robots localize with ROS amcl on the recorded map, and everything
virtual (deposits, the pheromone and resource sensors) happens at the estimated
pose. `AMCL` owns the particle fields and runs the kernels of taiphero.kernels.amcl
with turtlebot3_navigation's settings (taiphero.core.config.LocalizationConfig). As
amcl does, it filters
only after a robot moved `update_min_d` or turned `update_min_a` since its last
filter update, and in between it reports the last estimate carried forward by the
odometry since then (amcl's map -> odom correction).

Each cloud holds between min_particles and max_particles (500 and 3000), as
amcl's KLD sampling sets it at every resampling (kernels.amcl.resample_kld), and the
estimate is the mean of the cloud's heaviest cluster, the pose amcl publishes.
"""

from __future__ import annotations

import math

import numpy as np
import taichi as ti
from scipy import ndimage

from taiphero.core import backend
from taiphero.core.config import LocalizationConfig
from taiphero.core.geometry import angle_diff
from taiphero.core.maps import OccupancyMap
from taiphero.kernels import amcl as K
from taiphero.kernels import fields
from taiphero.kernels.angles import beam_directions
from taiphero.kernels.rng import world_seeds


def odometry_delta(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """(..., 5) rot1, trans, rot2 and the rotations' noise magnitudes, as amcl_odom.cpp."""
    dx, dy = new[..., 0] - old[..., 0], new[..., 1] - old[..., 1]
    trans = np.hypot(dx, dy)
    rot1 = np.where(trans < 0.01, 0.0, angle_diff(np.arctan2(dy, dx), old[..., 2]))
    rot2 = angle_diff(angle_diff(new[..., 2], old[..., 2]), rot1)
    n1 = np.minimum(np.abs(angle_diff(rot1, 0.0)), np.abs(angle_diff(rot1, math.pi)))
    n2 = np.minimum(np.abs(angle_diff(rot2, 0.0)), np.abs(angle_diff(rot2, math.pi)))
    return np.stack([rot1, trans, rot2, n1, n2], axis=-1)


def update_due(old: np.ndarray, new: np.ndarray, min_d: float, min_a: float) -> np.ndarray:
    """amcl's update trigger: the poses (..., 3) moved min_d or turned min_a since old."""
    moved = np.hypot(new[..., 0] - old[..., 0], new[..., 1] - old[..., 1])
    return (moved >= min_d) | (np.abs(angle_diff(new[..., 2], old[..., 2])) >= min_a)


def compose_correction(est: np.ndarray, odom_then: np.ndarray, odom_now: np.ndarray):
    """est (+) (odom_now relative to odom_then): the estimate carried forward by odometry."""
    dth = odom_now[..., 2] - odom_then[..., 2]
    dx, dy = odom_now[..., 0] - odom_then[..., 0], odom_now[..., 1] - odom_then[..., 1]
    rot = est[..., 2] - odom_then[..., 2]
    c, s = np.cos(rot), np.sin(rot)
    return np.stack([est[..., 0] + c * dx - s * dy, est[..., 1] + s * dx + c * dy,
                     angle_diff(est[..., 2] + dth, 0.0)], axis=-1)


def likelihood_field(occ_map: OccupancyMap, max_dist: float) -> np.ndarray:
    """(H, W) float32: distance (m) to the nearest wall face, capped at max_dist.

    A face is an occupied cell next to a free one: the cells a beam can end in.
    amcl measures to every occupied cell, so inside a wall two or more cells thick
    the field is flat, which lets a particle sit up to a wall's thickness off
    without penalty; measured here, that alone kept the median error near 5 cm.
    """
    occupied = occ_map.occupied_mask()
    free = occ_map.free_mask()
    four = ndimage.generate_binary_structure(2, 1)
    face = occupied & ndimage.binary_dilation(free, structure=four)
    if not face.any():
        return np.full(occupied.shape, max_dist, np.float32)
    d = ndimage.distance_transform_edt(~face) * occ_map.frame.resolution
    return np.minimum(d, max_dist).astype(np.float32)


def beam_likelihood(d, p: LocalizationConfig, range_max: float) -> np.ndarray:
    """pz^3 of a beam ending at distance d (m) from the nearest obstacle, amcl_laser.cpp's
    pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand / range_max, cubed as amcl sums it."""
    d = np.asarray(d, np.float64)
    pz = p.z_hit * np.exp(-d * d / (2.0 * p.sigma_hit ** 2)) + p.z_rand / range_max
    return pz ** 3


_TI_INDEX = {np.uint8: ti.u8, np.uint16: ti.u16, np.int32: ti.i32}


def likelihood_table(lik: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(values, index): the distinct values of lik (float32) and, per cell, which one
    (uint8 when they are at most 256, else uint16 or int32). Distances on a grid take
    few values (141 in scenario one's room), so a world's index grid is a quarter of
    its float grid and stays in the cache while amcl weighs."""
    values, index = np.unique(lik, return_inverse=True)
    dtype = np.uint8 if len(values) <= 256 else np.uint16 if len(values) <= 65536 else np.int32
    return values.astype(np.float32), index.reshape(lik.shape).astype(dtype)


def beam_ends(ranges: np.ndarray, dirs: np.ndarray, step: int, range_max: float,
              resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The beams amcl weighs, per scan row: every step-th beam with a finite return
    inside range_max (amcl skips max-range readings), packed to the front.

    ranges: (n, beams) float32; returns ends (n, used, 2) float64, each used beam's
    end point in the robot frame in cells, and counts (n,) int32.
    """
    z = ranges[:, ::step].astype(np.float64)
    use = (z > 0) & (z < range_max)
    order = np.argsort(~use, axis=1, kind="stable")
    z = np.take_along_axis(np.where(use, z, 0.0), order, axis=1)
    ends = z[..., None] * dirs[::step][order] / resolution
    return np.ascontiguousarray(ends), use.sum(axis=1).astype(np.int32)


# the update counter of the hash starts here, far from reset()'s counters
_UPDATE_KEY0 = 1 << 20


# a robot's bin table (kernels.amcl.resample_kld): the slot fields key, stamp, n,
# index, the list fields slot, parent, total, and of (each particle's slot)
BIN_FIELDS = {"key": ti.i64, "stamp": ti.u32, "n": ti.i32, "index": ti.i32, "slot": ti.i32,
              "parent": ti.i32, "total": ti.i32, "of": ti.i32}
BIN_BYTES = 36  # the fields' sizes


def table_size(max_particles: int) -> int:
    """Slots of a bin table: a power of two above max_particles (the most bins)."""
    return 1 << int(max_particles).bit_length()


def bin_table(shape: tuple[int, int], max_particles: int, owner):
    """Per-robot hash tables of a cloud's histogram bins, (B, R, table_size), owned by
    owner (see taiphero.kernels.fields)."""
    return fields.struct_field(owner, BIN_FIELDS, (*shape, table_size(max_particles)))


def bytes_per_robot(max_particles: int) -> int:
    """The memory one robot's filter takes: two particle buffers (3 float32 each),
    weights and cumulative weights (float64) and its bin table."""
    n = int(max_particles)
    return n * 2 * 12 + (2 * n + 1) * 8 + table_size(n) * BIN_BYTES


class AMCL:
    """Particle filters for R robots in each of B worlds (one map per world)."""

    def __init__(self, maps: list[OccupancyMap], n_robots: int, beams: int, range_max: float,
                 params: LocalizationConfig | None = None, seeds=None):
        backend.init()
        self.p = params or LocalizationConfig()
        B, R, N = len(maps), int(n_robots), self.p.max_particles
        if any(m.frame != maps[0].frame for m in maps):
            raise ValueError("all worlds of a batch share one grid frame")
        self.shape = (B, R)
        self.seeds = world_seeds(B, seeds)
        self.particles = fields.field(self, ti.f32, (B, R, N, 3))
        self._spare = fields.field(self, ti.f32, (B, R, N, 3))
        self.weights = fields.field(self, ti.f64, (B, R, N))
        self._cum = fields.field(self, ti.f64, (B, R, N + 1))
        self._bins = bin_table((B, R), N, owner=self)
        self.count = np.full((B, R), N, np.int32)  # particles each cloud holds now
        self.range_max = float(range_max)
        values, index = likelihood_table(np.stack([
            beam_likelihood(likelihood_field(m, self.p.likelihood_max_dist), self.p,
                            self.range_max) for m in maps]).astype(np.float32))
        # the values in float64 (exactly the float32 ones), the index grid flat: the
        # layout kernels.amcl.weigh reads fastest
        self.lik_values = fields.field(self, ti.f64, values.shape)
        self.lik_values.from_numpy(values.astype(np.float64))
        self.lik_index = fields.field(self, _TI_INDEX[index.dtype.type],
                                      (B, index.shape[1] * index.shape[2]))
        self.lik_index.from_numpy(index.reshape(B, -1))
        self.grid_width = int(index.shape[2])
        self._lik_outside = float(beam_likelihood(self.p.likelihood_max_dist, self.p,
                                                  self.range_max))
        f = maps[0].frame
        self._frame = np.array([f.origin[0], f.origin[1], f.origin[2], f.resolution])
        self._dirs = beam_directions(beams)
        self._step = max(1, beams // self.p.max_beams)
        self._alphas = np.asarray(self.p.alphas, np.float64)
        self.counter = 0
        self.updates = np.zeros((B, R), np.int64)
        self.weighed = 0  # particle-beams weighed so far (the benchmark's profile)
        self.estimate_at_update = np.zeros((B, R, 3))
        self.odom_at_update = np.zeros((B, R, 3))

    def reset(self, initial: np.ndarray, odom: np.ndarray) -> None:
        """Start every filter around the given initial poses (B, R, 3), as amcl's
        initial pose with its covariance: max_particles of them, as amcl's pf_init;
        odom: the odometry poses at that moment."""
        self.counter += 1
        K.init_particles(self.particles, self.weights, np.asarray(initial, np.float64),
                         np.asarray(self.p.init_sigma, np.float64), self.seeds, self.counter)
        self.count[:] = self.p.max_particles
        self.estimate_at_update = np.array(initial, np.float64)
        self.odom_at_update = np.array(odom, np.float64)

    def update(self, odom: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """Filter the robots that moved enough since their last update; returns that mask.

        odom: (B, R, 3) current odometry poses; ranges: (B, R, beams) float32 scan.
        """
        odom = np.asarray(odom, np.float64)
        moved = update_due(self.odom_at_update, odom, self.p.update_min_d, self.p.update_min_a)
        if not moved.any():
            return moved
        delta = odometry_delta(self.odom_at_update, odom)
        # each robot's randomness counts its own updates: a world's filter does not
        # depend on when the other worlds of a batch move
        counters = (self.updates + _UPDATE_KEY0).astype(np.uint32)
        rows = np.ascontiguousarray(np.argwhere(moved), np.int32)  # argwhere is F-ordered
        K.motion(self.particles, self.count, delta, rows, self._alphas, self.seeds, counters)
        ends, counts = beam_ends(np.asarray(ranges)[moved], self._dirs, self._step,
                                 self.range_max, self._frame[3])
        K.weigh(self.particles, self.count, self.weights, self.lik_index, self.lik_values,
                ends, counts, rows, self._frame, self._lik_outside, self.grid_width)
        self.weighed += int((counts * self.count[moved]).sum())
        est = np.zeros((len(rows), 3))
        K.resample_kld(self.particles, self._spare, self.weights, self._cum, self._bins,
                       self.count, rows, self.seeds, counters, self.p.min_particles,
                       self.p.kld_err, self.p.kld_z, est)
        self.estimate_at_update[moved] = est
        self.odom_at_update[moved] = odom[moved]
        self.updates += moved
        return moved

    def likelihood(self) -> np.ndarray:
        """(B, H, W) float32: pz^3 of a beam ending in each cell of each world's map."""
        index = self.lik_index.to_numpy().reshape(self.shape[0], -1, self.grid_width)
        return self.lik_values.to_numpy().astype(np.float32)[index]

    def clouds(self, world: int) -> np.ndarray:
        """(R, max_particles, 3) the particles of one world's robots, NaN past each count."""
        cloud = self.particles.to_numpy()[world].astype(np.float64)
        cloud[np.arange(cloud.shape[1])[None, :] >= self.count[world][:, None]] = np.nan
        return cloud

    def estimate(self, odom: np.ndarray) -> np.ndarray:
        """(B, R, 3) pose estimates now: the last filter estimate moved by odometry since."""
        return compose_correction(self.estimate_at_update, self.odom_at_update,
                                  np.asarray(odom, np.float64))
