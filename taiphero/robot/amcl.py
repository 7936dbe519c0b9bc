"""amcl: one particle filter per robot, for every robot of every world at once.

The thesis's robots localize with ROS amcl on the recorded map, and everything
virtual (deposits, the pheromone and resource sensors) happens at the estimated
pose. `AMCL` owns the particle fields and runs the kernels of taiphero.kernels.amcl
with turtlebot3_navigation's settings (taiphero.core.config.LocalizationConfig). As
amcl does, it filters
only after a robot moved `update_min_d` or turned `update_min_a` since its last
filter update, and in between it reports the last estimate carried forward by the
odometry since then (amcl's map -> odom correction).

A fixed particle count (500, amcl's min_particles there) stands in for KLD
sampling: the cloud is unimodal after the first updates in these arenas, where
KLD sampling would sit at its minimum too, and a fixed count keeps every robot's
filter one regular block of the kernels.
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


class AMCL:
    """Particle filters for R robots in each of B worlds (one map per world)."""

    def __init__(self, maps: list[OccupancyMap], n_robots: int, beams: int, range_max: float,
                 params: LocalizationConfig | None = None, seeds=None):
        backend.init()
        self.p = params or LocalizationConfig()
        B, R, N = len(maps), int(n_robots), self.p.particles
        shape = maps[0].frame.shape
        if any(m.frame != maps[0].frame for m in maps):
            raise ValueError("all worlds of a batch share one grid frame")
        self.shape = (B, R)
        self.seeds = world_seeds(B, seeds)
        self.particles = ti.field(ti.f32, (B, R, N, 3))
        self._spare = ti.field(ti.f32, (B, R, N, 3))
        self.weights = ti.field(ti.f64, (B, R, N))
        self.range_max = float(range_max)
        self.lik = ti.field(ti.f32, (B, *shape))
        self.lik.from_numpy(np.stack([
            beam_likelihood(likelihood_field(m, self.p.likelihood_max_dist), self.p,
                            self.range_max) for m in maps]).astype(np.float32))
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
        initial pose with its covariance; odom: the odometry poses at that moment."""
        self.counter += 1
        K.init_particles(self.particles, self.weights, np.asarray(initial, np.float64),
                         np.asarray(self.p.init_sigma, np.float64), self.seeds, self.counter)
        self.estimate_at_update = np.array(initial, np.float64)
        self.odom_at_update = np.array(odom, np.float64)

    def update(self, odom: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """Filter the robots that moved enough since their last update; returns that mask.

        odom: (B, R, 3) current odometry poses; ranges: (B, R, beams) float32 scan.
        """
        odom = np.asarray(odom, np.float64)
        delta = odometry_delta(self.odom_at_update, odom)
        moved = (delta[..., 1] >= self.p.update_min_d) | (
            np.abs(angle_diff(odom[..., 2], self.odom_at_update[..., 2])) >= self.p.update_min_a)
        if not moved.any():
            return moved
        active = moved.astype(np.uint8)
        # each robot's randomness counts its own updates: a world's filter does not
        # depend on when the other worlds of a batch move
        counters = (self.updates + _UPDATE_KEY0).astype(np.uint32)
        K.motion(self.particles, delta, active, self._alphas, self.seeds, counters)
        rows = np.argwhere(moved).astype(np.int32)
        ends, counts = beam_ends(np.asarray(ranges)[moved], self._dirs, self._step,
                                 self.range_max, self._frame[3])
        K.weigh(self.particles, self.weights, self.lik, ends, counts, rows, self._frame,
                self._lik_outside)
        self.weighed += int(counts.sum()) * self.p.particles
        est = np.zeros((*self.shape, 3))
        K.normalize_and_estimate(self.particles, self.weights, active, est)
        K.resample(self.particles, self._spare, self.weights, active, self.seeds, counters)
        self.particles, self._spare = self._spare, self.particles
        self.estimate_at_update[moved] = est[moved]
        self.odom_at_update[moved] = odom[moved]
        self.updates += moved
        return moved

    def estimate(self, odom: np.ndarray) -> np.ndarray:
        """(B, R, 3) pose estimates now: the last filter estimate moved by odometry since."""
        return compose_correction(self.estimate_at_update, self.odom_at_update,
                                  np.asarray(odom, np.float64))
