"""Noisy wheel odometry from ground truth, vectorized over robots.

The noise model is AMCL's ``diff`` odometry model (amcl_odom.cpp,
``ODOM_MODEL_DIFF``), which is Thrun, Burgard and Fox's
``sample_motion_model_odometry`` (Probabilistic Robotics, table 5.6). Between
two consecutive true poses ``(x, y, theta) -> (x', y', theta')`` the motion is
split into a first rotation, a translation and a second rotation::

    trans = hypot(x' - x, y' - y)
    rot1  = atan2(y' - y, x' - x) - theta
    rot2  = theta' - theta - rot1

and each part is perturbed by zero-mean Gaussian noise whose *variance* is::

    rot1_hat  = rot1  - N(alpha1 * r1^2 + alpha2 * trans^2)
    trans_hat = trans - N(alpha3 * trans^2 + alpha4 * r1^2 + alpha4 * r2^2)
    rot2_hat  = rot2  - N(alpha1 * r2^2 + alpha2 * trans^2)

where ``r1 = min(|rot1|, |pi - |rot1||)`` (likewise ``r2``), so that driving
backwards does not count as a half turn. The odometry pose then accumulates::

    x_o     += trans_hat * cos(theta_o + rot1_hat)
    y_o     += trans_hat * sin(theta_o + rot1_hat)
    theta_o += rot1_hat + rot2_hat

alpha1: rotation noise from rotation, alpha2: rotation noise from translation,
alpha3: translation noise from translation, alpha4: translation noise from
rotation (ROS amcl's odom_alpha1..4; turtlebot3_navigation sets all to 0.1).

Like AMCL, a step shorter than ``min_trans`` (0.01 m) counts as a pure rotation
*for the noise* (its rot1 noise term is 0), so a robot at rest, or one nudged a
millimetre sideways by a contact, does not draw a rotation noise of order
``sqrt(alpha1) * pi/2``; unlike AMCL the mean motion still uses the true
direction, so with zero alphas the odometry follows the truth to rounding.

What the rest of taiphero sees: the localizer (AMCL) is given only odometry
deltas, i.e. consecutive :meth:`Odometry.update` outputs, never the truth.

Notes for users choosing alphas:

- The model is applied once per :meth:`Odometry.update` call (once per control
  step, 0.1 s in taiphero), and its standard deviations scale with the step's
  own length, so the accumulated variance per metre falls as the update rate
  rises: a drift level belongs to an update rate. With alphas 0.1 at 10 Hz and
  0.22 m/s (2.2 cm steps), heading drift is about ``sqrt(2 * 0.1) * 0.022 *
  sqrt(N)`` rad after N straight steps, i.e. about 0.3 rad after 20 m, which
  gives position errors of metres: AMCL's alphas are meant to spread particles
  generously, and are pessimistic as a description of a real Burger's drift.
- This odometry sees all true motion, including being pushed sideways, which
  wheel encoders would not.

Randomness comes only from the numpy Generator passed in (seeded by the
caller): one ``standard_normal((n, 3))`` draw per update, so the same seed and
the same true poses give the same odometry.
"""

from __future__ import annotations

import math

import numpy as np

from taiphero.core.geometry import angle_diff

AMCL_ALPHAS = (0.1, 0.1, 0.1, 0.1)  # turtlebot3_navigation amcl.launch odom_alpha1..4
MIN_TRANS = 0.01  # m: amcl_odom.cpp treats shorter moves as pure rotation


class Odometry:
    """Odometry poses of ``n`` robots, driven by their consecutive true poses.

    ``update(true_poses)`` returns the odometry poses (n, 3) after the motion
    since the previous call (or since :meth:`reset`). Before the first update
    or reset the odometry frame is set to coincide with the truth at the first
    poses given (odometry pose = true pose there), as if the odom frame had
    been aligned with the map at start.
    """

    def __init__(self, n: int, alphas=AMCL_ALPHAS, rng: np.random.Generator | None = None,
                 min_trans: float = MIN_TRANS):
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        a = np.asarray(alphas, dtype=np.float64)
        if a.shape != (4,) or not np.isfinite(a).all() or (a < 0).any():
            raise ValueError(f"alphas must be 4 non-negative numbers, got {alphas!r}")
        if rng is None and (a > 0).any():
            raise ValueError("a numpy Generator (rng) is required when any alpha > 0")
        self.n = int(n)
        self.alphas = tuple(float(v) for v in a)
        self.rng = rng
        self.min_trans = float(min_trans)
        self._true: np.ndarray | None = None
        self._odom: np.ndarray | None = None

    def reset(self, true_poses, odom_poses=None) -> None:
        """Restart from ``true_poses`` (n, 3); odometry poses default to them."""
        t = self._check(true_poses)
        self._true = t.copy()
        self._odom = t.copy() if odom_poses is None else self._check(odom_poses).copy()

    @property
    def poses(self) -> np.ndarray:
        """Current odometry poses (n, 3) (a copy)."""
        if self._odom is None:
            raise RuntimeError("Odometry has no pose yet: call reset() or update() first")
        return self._odom.copy()

    def _check(self, poses) -> np.ndarray:
        p = np.asarray(poses, dtype=np.float64)
        if p.shape != (self.n, 3) or not np.isfinite(p).all():
            raise ValueError(f"poses must be finite ({self.n}, 3), got shape {p.shape}")
        return p

    def update(self, true_poses) -> np.ndarray:
        """Advance by the true motion since the last call; returns odometry poses (n, 3)."""
        new = self._check(true_poses)
        if self._true is None:
            self.reset(new)
            return self._odom.copy()
        z = None if self._noiseless() else self.rng.standard_normal((self.n, 3))
        self._odom = _advance(self._true, new, self._odom, z, self.alphas, self.min_trans)
        self._true = new.copy()
        return self._odom.copy()

    def _noiseless(self) -> bool:
        return all(a == 0.0 for a in self.alphas)


def update_worlds(odometries: list[Odometry], true_poses: np.ndarray) -> None:
    """Every world's Odometry.update at once, from (B, n, 3) true poses: one vectorized
    pass, each world still drawing its noise from its own generator, so a world's
    odometry is the same as when it updates alone."""
    first = odometries[0]
    same = all(od.alphas == first.alphas and od.min_trans == first.min_trans
               and od._true is not None and od.n == first.n for od in odometries)
    if not same:
        for od, p in zip(odometries, true_poses, strict=True):
            od.update(p)
        return
    new = np.asarray(true_poses, dtype=np.float64)
    if new.shape != (len(odometries), first.n, 3) or not np.isfinite(new).all():
        raise ValueError(f"poses must be finite ({len(odometries)}, {first.n}, 3), got "
                         f"shape {new.shape}")
    z = None if first._noiseless() else \
        np.stack([od.rng.standard_normal((od.n, 3)) for od in odometries])
    old = np.stack([od._true for od in odometries])
    odom = np.stack([od._odom for od in odometries])
    out = _advance(old, new, odom, z, first.alphas, first.min_trans)
    for b, od in enumerate(odometries):
        od._odom, od._true = out[b], new[b].copy()


def _advance(old, new, odom, z, alphas, min_trans) -> np.ndarray:
    """The odometry poses (..., 3) after the true motion old -> new, with noise z
    (standard normal, (..., 3); None when all alphas are 0)."""
    dx = new[..., 0] - old[..., 0]
    dy = new[..., 1] - old[..., 1]
    trans = np.hypot(dx, dy)
    rot1 = np.where(trans > 0.0, angle_diff(np.arctan2(dy, dx), old[..., 2]), 0.0)
    rot2 = angle_diff(angle_diff(new[..., 2], old[..., 2]), rot1)

    a1, a2, a3, a4 = alphas
    if z is None:
        rot1_hat, trans_hat, rot2_hat = rot1, trans, rot2
    else:
        # AMCL: moves under min_trans count as pure rotation for the noise
        r1_eff = np.where(trans < min_trans, 0.0, rot1)
        r2_eff = angle_diff(angle_diff(new[..., 2], old[..., 2]), r1_eff)
        r1n = np.minimum(np.abs(angle_diff(r1_eff, 0.0)), np.abs(angle_diff(r1_eff, math.pi)))
        r2n = np.minimum(np.abs(angle_diff(r2_eff, 0.0)), np.abs(angle_diff(r2_eff, math.pi)))
        t2 = trans * trans
        sd_r1 = np.sqrt(a1 * r1n * r1n + a2 * t2)
        sd_t = np.sqrt(a3 * t2 + a4 * r1n * r1n + a4 * r2n * r2n)
        sd_r2 = np.sqrt(a1 * r2n * r2n + a2 * t2)
        rot1_hat = angle_diff(rot1, sd_r1 * z[..., 0])
        trans_hat = trans - sd_t * z[..., 1]
        rot2_hat = angle_diff(rot2, sd_r2 * z[..., 2])

    heading = odom[..., 2] + rot1_hat
    out = np.empty_like(odom)
    out[..., 0] = odom[..., 0] + trans_hat * np.cos(heading)
    out[..., 1] = odom[..., 1] + trans_hat * np.sin(heading)
    theta = odom[..., 2] + rot1_hat + rot2_hat
    # wrap only where needed: a robot at rest keeps its heading bit for bit
    out[..., 2] = np.where((theta >= -math.pi) & (theta < math.pi), theta,
                           angle_diff(theta, 0.0))
    return out
