"""Rigid-body world of TurtleBot3 Burgers: one pymunk Space per world.

Walls are static boxes merged from the occupancy grid's occupied cells
(:func:`wall_boxes`); robots are dynamic polygons with the Burger's navigation
footprint, driven as a differential drive the way pymunk's ``examples/tank.py``
drives its tank: every robot is tied to a shapeless kinematic *control body* by

- a :class:`pymunk.PivotJoint` (``max_bias = 0``, so only velocities are matched,
  never positions) whose finite ``max_force`` plays the wheels' traction: it
  pulls the robot's axle to the control body's velocity, holds it against
  sideways sliding, and loses against a wall or a robot that pushes harder;
- a :class:`pymunk.GearJoint` (``max_bias = 0``, finite ``max_force``) that
  matches the angular velocity in the same way.

A control step (:meth:`PhysicsWorld.step`) limits the commanded ``(v, w)`` by
the Burger's speed and acceleration limits, sets each control body's velocity
along the robot's heading, and advances the space by ``substeps`` fixed steps.
The heading used is the *midpoint* heading ``theta + w*dt/2``, so that a step
ends on the chord of the commanded arc (exact to second order in ``w*dt``)
without touching Python objects once per substep.

The limits act on the command once per control step, as a velocity smoother
does: at every step boundary the actual velocity equals the limited command on
open floor, so speed and acceleration measured at the control rate respect the
Burger's limits; inside a step the joint reaches the new command within a few
milliseconds (at most ``drive_force / mass`` = 10 m/s^2), not on a linear ramp.

Per-body Python attribute access costs about 1.4 us per body in pymunk, more
than the physics itself (about 0.2 us per body per substep), so every per-step
read and write goes through ``pymunk.batch`` (one native pass over all bodies,
straight into numpy arrays); no Python loop over robots runs in :meth:`step`,
:meth:`PhysicsWorld.poses` or :meth:`PhysicsWorld.velocities`.

Units: metres, seconds, radians, kilograms; world frame as taiphero.core.grid.
The body origin of a robot is ``base_link`` (the wheel axle centre), which is
also its centre of gravity and the point the pivot joint drives.

Determinism: pymunk runs single-threaded here and nothing in this module draws
random numbers, so the same inputs give bit-identical poses.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.batch as pmb

from taiphero.core.geometry import wrap_angle
from taiphero.core.grid import GridFrame
from taiphero.core.maps import OccupancyMap
from taiphero.core.robot import ACC_V, ACC_W, FOOTPRINT, MASS, MAX_V, MAX_W

# --- traction (the Burger's limits are taiphero.core.robot's) -------------------

#: traction limit of the two wheels: mu ~ 1 on a 1 kg robot gives about 10 N,
#: well below the XL430 motors' stall force (2 x 1.4 N m / 0.033 m ~ 85 N)
DRIVE_FORCE = 10.0  # N
#: the same traction at half the wheel separation (0.16 m / 2)
DRIVE_TORQUE = 0.8  # N m
#: metres: pymunk's default (0.1, meant for pixels) let robots sink 0.1 m into walls
COLLISION_SLOP = 0.001

# Wall shapes produced (measured with wall_boxes / PhysicsWorld defaults):
#   map                       occupied cells -> boxes   occupied+unknown -> boxes   shapes
#   scenario "one"  150x102              908 -> 24                3070 -> 23            27
#   scenario "two"  158x202             1580 -> 32               14662 -> 27            31
#   turtlebot3_world 384x384             795 -> 242             139517 -> 162          166
# "shapes" = PhysicsWorld's static shapes: unknown_is_wall=True plus the four border boxes.
# (Treating unknown as wall *reduces* the count: the unknown outside fills the gaps
# between wall fragments, so the runs get longer.)


# --- walls ---------------------------------------------------------------------


def wall_boxes(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of ``occupied[iy, ix]`` exactly with few rectangles.

    Greedy: maximal horizontal runs in every row, then runs with identical
    ``(ix0, ix1)`` in consecutive rows are merged into one box. The boxes are
    disjoint and their union is exactly the mask.

    Returns half-open cell boxes ``(ix0, iy0, ix1, iy1)``: the box covers cells
    ``ix0 <= ix < ix1``, ``iy0 <= iy < iy1``, i.e. continuous cell coordinates
    ``[ix0, ix1] x [iy0, iy1]`` (taiphero.core.grid). Sorted by ``(ix0, ix1, iy0)``.
    """
    occ = np.asarray(occupied, dtype=bool)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be a 2-D (H, W) mask, got shape {occ.shape}")
    h, w = occ.shape
    if occ.size == 0 or not occ.any():
        return []
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = occ
    d = np.diff(padded, axis=1)  # +1 where a run starts, -1 one past its end
    sy, sx = np.nonzero(d == 1)
    ey, ex = np.nonzero(d == -1)  # row-major order: the k-th start pairs the k-th end
    assert np.array_equal(sy, ey)
    iy, ix0, ix1 = sy, sx, ex
    order = np.lexsort((iy, ix1, ix0))
    iy, ix0, ix1 = iy[order], ix0[order], ix1[order]
    new = np.ones(len(iy), dtype=bool)
    new[1:] = (ix0[1:] != ix0[:-1]) | (ix1[1:] != ix1[:-1]) | (iy[1:] != iy[:-1] + 1)
    first = np.flatnonzero(new)
    last = np.append(first[1:] - 1, len(iy) - 1)
    return [
        (int(a), int(b), int(c), int(e) + 1)
        for a, b, c, e in zip(ix0[first], iy[first], ix1[first], iy[last], strict=True)
    ]


def wall_mask(occ_map: OccupancyMap, unknown_is_wall: bool = True, threshold: int = 65):
    """Cells that become physical walls: occupied (>= threshold), and unknown if asked."""
    mask = occ_map.occupied_mask(threshold)
    if unknown_is_wall:
        mask = mask | occ_map.unknown_mask()
    return mask


def wall_rects(
    occ_map: OccupancyMap,
    unknown_is_wall: bool = True,
    border: float = 1.0,
    threshold: int = 65,
) -> np.ndarray:
    """World rectangles ``(x0, y0, x1, y1)`` (float64 (k, 4)) of the map's walls.

    ``border > 0`` adds four boxes of that thickness just outside the grid, so no
    robot can leave it. Only unrotated maps (origin yaw 0) are supported.
    """
    frame = occ_map.frame
    _check_unrotated(frame)
    boxes = wall_boxes(wall_mask(occ_map, unknown_is_wall, threshold))
    cells = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    x0, y0 = frame.cell_to_world(cells[:, 0], cells[:, 1])
    x1, y1 = frame.cell_to_world(cells[:, 2], cells[:, 3])
    rects = np.stack([x0, y0, x1, y1], axis=1).reshape(-1, 4)
    if border > 0:
        bx0, by0, bx1, by1 = frame.bounds()
        b = float(border)
        ring = np.array(
            [
                (bx0 - b, by0 - b, bx1 + b, by0),  # bottom
                (bx0 - b, by1, bx1 + b, by1 + b),  # top
                (bx0 - b, by0, bx0, by1),  # left
                (bx1, by0, bx1 + b, by1),  # right
            ]
        )
        rects = np.concatenate([rects, ring])
    return rects


def _check_unrotated(frame: GridFrame) -> None:
    if frame.yaw != 0.0:
        raise ValueError(
            f"physics supports only unrotated maps (origin yaw 0); this map has yaw "
            f"{frame.yaw!r} rad"
        )


# --- robots ----------------------------------------------------------------------


def footprint_polygons(poses: np.ndarray, inset: float = 0.0) -> np.ndarray:
    """World vertices (n, 4, 2) of the footprints at ``poses`` (n, 3).

    ``inset > 0`` shrinks the footprint by that margin on every side.
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    fp = FOOTPRINT.copy()
    fp[:, 0] = np.where(fp[:, 0] > 0, fp[:, 0] - inset, fp[:, 0] + inset)
    fp[:, 1] = np.where(fp[:, 1] > 0, fp[:, 1] - inset, fp[:, 1] + inset)
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    x = p[:, 0, None] + c * fp[None, :, 0] - s * fp[None, :, 1]
    y = p[:, 1, None] + s * fp[None, :, 0] + c * fp[None, :, 1]
    return np.stack([x, y], axis=-1)


def footprint_points(poses, inset: float = 0.0, spacing: float = 0.01) -> np.ndarray:
    """World points (n, k, 2) filling each footprint shrunk by ``inset`` (a 1 cm lattice)."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    (x0, y0), (x1, y1) = FOOTPRINT.min(axis=0), FOOTPRINT.max(axis=0)
    lx = np.arange(x0 + inset, x1 - inset + 1e-12, spacing)
    ly = np.arange(y0 + inset, y1 - inset + 1e-12, spacing)
    gx, gy = np.meshgrid(np.append(lx, x1 - inset), np.append(ly, y1 - inset))
    gx, gy = gx.ravel(), gy.ravel()
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    return np.stack([p[:, 0, None] + c * gx - s * gy, p[:, 1, None] + s * gx + c * gy], -1)


def in_wall(occ_map: OccupancyMap, pts: np.ndarray, unknown_is_wall: bool = True) -> np.ndarray:
    """True for world points (..., 2) in a wall cell (as PhysicsWorld builds them) or off
    the grid."""
    frame = occ_map.frame
    ix, iy = frame.cell_of(pts[..., 0], pts[..., 1])
    h, w = frame.shape
    walls = wall_mask(occ_map, unknown_is_wall)[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
    return walls | ~frame.inside(ix, iy)


def penetrates_wall(occ_map: OccupancyMap, poses, depth: float = 0.02) -> np.ndarray:
    """(n,) True where a robot's footprint reaches more than ``depth`` into a wall: the
    footprint shrunk by ``depth`` already touches a wall cell (the run invariant)."""
    return in_wall(occ_map, footprint_points(poses, inset=depth)).any(axis=-1)


def spawn_jitter(index: int, scale: float = 1e-3) -> tuple[float, float]:
    """Deterministic small offset (m) for the ``index``-th robot sharing a start point.

    A golden-angle spiral: distinct directions, so coincident robots get a
    well-defined contact normal and the contact solver pushes them apart.
    """
    ang = index * math.pi * (3.0 - math.sqrt(5.0))
    r = scale * math.sqrt(index)
    return r * math.cos(ang), r * math.sin(ang)


_F_ANGLE_VEL = pmb.BodyFields.ANGLE | pmb.BodyFields.VELOCITY | pmb.BodyFields.ANGULAR_VELOCITY
_F_VEL = pmb.BodyFields.VELOCITY | pmb.BodyFields.ANGULAR_VELOCITY
_F_POSE = pmb.BodyFields.ANGLE | pmb.BodyFields.POSITION


class PhysicsWorld:
    """A pymunk Space with the map's walls and ``n_robots`` Burgers.

    Parameters
    ----------
    occ_map: the world's occupancy map (unrotated).
    n_robots: number of robots.
    start_poses: (n, 3) world ``(x, y, theta)``. Robots that start on the same
        point as an earlier robot (within 1 mm) are moved by
        :func:`spawn_jitter` (1-10 mm); physics then pushes them apart.
    dt: control step (s); ``substeps`` fixed pymunk steps of ``dt/substeps``.
    unknown_is_wall: unknown cells (-1) become walls as well as occupied ones.
    border: thickness (m) of the walls added around the grid (0: none).
    """

    def __init__(
        self,
        occ_map: OccupancyMap,
        n_robots: int,
        start_poses,
        dt: float = 0.1,
        substeps: int = 10,
        *,
        unknown_is_wall: bool = True,
        border: float = 1.0,
        max_v: float = MAX_V,
        max_w: float = MAX_W,
        acc_v: float = ACC_V,
        acc_w: float = ACC_W,
        mass: float = MASS,
        drive_force: float = DRIVE_FORCE,
        drive_torque: float = DRIVE_TORQUE,
        collision_slop: float = COLLISION_SLOP,
        iterations: int = 10,
        friction: float = 0.5,
    ):
        n = int(n_robots)
        if n < 0 or n != n_robots:
            raise ValueError(f"n_robots must be a non-negative integer, got {n_robots!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be > 0 seconds, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        poses = np.asarray(start_poses, dtype=np.float64)
        if poses.shape != (n, 3) or not np.isfinite(poses).all():
            raise ValueError(f"start_poses must be finite (n_robots, 3) = ({n}, 3), "
                             f"got shape {poses.shape}")
        _check_unrotated(occ_map.frame)

        self.occ_map = occ_map
        self.n = n
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.max_v, self.max_w = float(max_v), float(max_w)
        self.acc_v, self.acc_w = float(acc_v), float(acc_w)
        self._maxcmd = np.array([self.max_v, self.max_w])
        self._dcmd = np.array([self.acc_v, self.acc_w]) * self.dt

        space = pymunk.Space()
        space.collision_slop = float(collision_slop)
        space.iterations = int(iterations)
        space.gravity = (0.0, 0.0)
        space.damping = 1.0  # no drag: the drive joints hold robots still
        self.space = space

        self.wall_rects = wall_rects(occ_map, unknown_is_wall, border)
        static = space.static_body
        walls = []
        for x0, y0, x1, y1 in self.wall_rects.tolist():
            shape = pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            shape.friction = friction
            walls.append(shape)
        space.add(*walls)
        self.n_wall_shapes = len(walls)

        verts = [tuple(v) for v in FOOTPRINT.tolist()]
        moment = pymunk.moment_for_poly(mass, verts)  # about base_link, the CoG
        self.bodies: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        starts = poses.copy()
        for i in range(n):
            for j in range(i):
                if math.hypot(*(starts[i, :2] - poses[j, :2])) < 1e-3:
                    jx, jy = spawn_jitter(i)
                    starts[i, 0] += jx
                    starts[i, 1] += jy
                    break
        for i in range(n):
            body = pymunk.Body(mass, moment)
            body.position = (starts[i, 0], starts[i, 1])
            body.angle = starts[i, 2]
            shape = pymunk.Poly(body, verts)
            shape.friction = friction
            space.add(body, shape)
            self.bodies.append(body)
        for i in range(n):
            ctrl = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            ctrl.position = (starts[i, 0], starts[i, 1])
            ctrl.angle = starts[i, 2]
            space.add(ctrl)
            pivot = pymunk.PivotJoint(ctrl, self.bodies[i], (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias = 0.0
            pivot.max_force = float(drive_force)
            gear = pymunk.GearJoint(ctrl, self.bodies[i], 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = float(drive_torque)
            space.add(pivot, gear)
            self.controls.append(ctrl)

        # pymunk.batch walks bodies in native order: dynamic and kinematic ones in
        # insertion order (robots rows 0..n-1, control bodies rows n..2n-1), then
        # static ones (the walls' static body). Checked here, not assumed.
        ids = pmb.Buffer()
        pmb.get_space_bodies(space, pmb.BodyFields.BODY_ID, ids)
        native = list(memoryview(ids.int_buf()).cast("P"))
        expected = [b.id for b in self.bodies + self.controls]
        if native[: 2 * n] != expected or any(
            b.body_type != pymunk.Body.STATIC for b in space.bodies if b.id in native[2 * n :]
        ):
            raise RuntimeError("unexpected pymunk body order; batch I/O would mix robots up")
        n_native = len(native)

        self._read = pmb.Buffer()
        self._reads: dict = {}  # fields -> records of the current state (see _get)
        lay = pmb.get_body_layout(_F_ANGLE_VEL)
        self._lay_a = lay[pmb.BodyFields.ANGLE][0]
        self._lay_v = lay[pmb.BodyFields.VELOCITY][0]
        self._lay_w = lay[pmb.BodyFields.ANGULAR_VELOCITY][0]
        self._stride_read = lay.float_stride
        lay = pmb.get_body_layout(_F_POSE)
        self._pose_a = lay[pmb.BodyFields.ANGLE][0]
        self._pose_p = lay[pmb.BodyFields.POSITION][0]
        self._stride_pose = lay.float_stride
        lay = pmb.get_body_layout(_F_VEL)
        assert lay.float_stride == 3
        self._set_vx = lay[pmb.BodyFields.VELOCITY][0]
        self._set_w = lay[pmb.BodyFields.ANGULAR_VELOCITY][0]
        self._set_arr = np.zeros((n_native, 3), dtype=np.float64)  # static rows stay 0
        self._write = pmb.Buffer()
        if n:
            self._write.set_float_buf(self._set_arr.reshape(-1))
        self._cmd = np.zeros((n, 2), dtype=np.float64)  # last applied (v, w)
        self.time = 0.0

    # --- batched reads --------------------------------------------------------

    def _get(self, fields, stride: int) -> np.ndarray:
        """The bodies' records of `fields`, read once per physics state: a step reads
        the velocities twice and the poses twice (before and after), so step() and
        set_pose() are what forget them."""
        rec = self._reads.get(fields)
        if rec is None:
            buf = self._read
            buf.clear()
            pmb.get_space_bodies(self.space, fields, buf)
            rec = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, stride).copy()
            self._reads[fields] = rec
        return rec

    def poses(self) -> np.ndarray:
        """True ``(x, y, theta)`` float64 (n, 3), theta wrapped to [-pi, pi)."""
        rec = self._get(_F_POSE, self._stride_pose)[: self.n]
        out = np.empty((self.n, 3), dtype=np.float64)
        out[:, 0:2] = rec[:, self._pose_p : self._pose_p + 2]
        out[:, 2] = wrap_angle(rec[:, self._pose_a])
        return out

    def velocities(self) -> np.ndarray:
        """Actual ``(v, w)`` float64 (n, 2): forward speed in the robot frame, yaw rate."""
        rec = self._get(_F_ANGLE_VEL, self._stride_read)[: self.n]
        a = rec[:, self._lay_a]
        vx, vy = rec[:, self._lay_v], rec[:, self._lay_v + 1]
        out = np.empty((self.n, 2), dtype=np.float64)
        out[:, 0] = vx * np.cos(a) + vy * np.sin(a)
        out[:, 1] = rec[:, self._lay_w]
        return out

    def commanded(self) -> np.ndarray:
        """The ``(v, w)`` (n, 2) applied in the last step, after the limits."""
        return self._cmd.copy()

    # --- stepping -------------------------------------------------------------

    def limit(self, cmd) -> np.ndarray:
        """``cmd`` (n, 2) clipped to the speed limits, then to the acceleration
        limits relative to the last applied command (a velocity smoother)."""
        c = np.asarray(cmd, dtype=np.float64)
        if c.shape != (self.n, 2):
            raise ValueError(f"cmd must have shape ({self.n}, 2), got {c.shape}")
        if not np.isfinite(c).all():
            raise ValueError("cmd contains non-finite values")
        # prev lies within the speed limits, so one clip to the intersection of the
        # speed window and the acceleration window equals clipping to each in turn
        prev = self._cmd
        lo = np.maximum(prev - self._dcmd, -self._maxcmd)
        hi = np.minimum(prev + self._dcmd, self._maxcmd)
        return np.minimum(np.maximum(c, lo), hi)

    def step(self, cmd) -> None:
        """Advance one control step with commanded ``(v, w)`` per robot (n, 2)."""
        lim = self.limit(cmd)
        self._cmd = lim
        n = self.n
        if n:
            rec = self._get(_F_ANGLE_VEL, self._stride_read)
            arr = self._set_arr
            # robots keep their own velocities (written back unchanged)
            arr[:n, 0:2] = rec[:n, self._lay_v : self._lay_v + 2]
            arr[:n, 2] = rec[:n, self._lay_w]
            heading = rec[:n, self._lay_a] + lim[:, 1] * (0.5 * self.dt)
            arr[n : 2 * n, 0] = lim[:, 0] * np.cos(heading)
            arr[n : 2 * n, 1] = lim[:, 0] * np.sin(heading)
            arr[n : 2 * n, 2] = lim[:, 1]
            pmb.set_space_bodies(self.space, _F_VEL, self._write)
        self._reads.clear()
        space, h = self.space, self.h
        for _ in range(self.substeps):
            space.step(h)
        self.time += self.dt

    def set_pose(self, i: int, x: float, y: float, theta: float) -> None:
        """Teleport robot ``i`` (at rest, command state cleared)."""
        body, ctrl = self.bodies[i], self.controls[i]
        for b in (body, ctrl):
            b.position = (float(x), float(y))
            b.angle = float(theta)
            b.velocity = (0.0, 0.0)
            b.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(body)
        self._reads.clear()
        self._cmd[i] = 0.0


# --- start poses and timing ---------------------------------------------------------


def grid_start_poses(
    occ_map: OccupancyMap,
    n: int,
    near: tuple[float, float],
    spacing: float = 0.35,
    clearance: float = 0.2,
    theta: float = 0.0,
) -> np.ndarray:
    """``n`` start poses (n, 3) on a square lattice of ``spacing`` metres in free
    space, at least ``clearance`` from any wall or unknown cell, nearest to
    ``near`` first (deterministic). Raises ValueError if the map has too few."""
    from scipy import ndimage

    frame = occ_map.frame
    res = frame.resolution
    dist = ndimage.distance_transform_edt(occ_map.free_mask()) * res
    x0, y0, x1, y1 = frame.bounds()
    xs = np.arange(near[0] - math.floor((near[0] - x0) / spacing) * spacing, x1, spacing)
    ys = np.arange(near[1] - math.floor((near[1] - y0) / spacing) * spacing, y1, spacing)
    gx, gy = np.meshgrid(xs, ys)
    gx, gy = gx.ravel(), gy.ravel()
    ix, iy = frame.cell_of(gx, gy)
    ok = frame.inside(ix, iy)
    gx, gy, ix, iy = gx[ok], gy[ok], ix[ok], iy[ok]
    ok = dist[iy, ix] >= clearance + res
    gx, gy = gx[ok], gy[ok]
    order = np.lexsort((gx, gy, np.hypot(gx - near[0], gy - near[1])))
    if len(order) < n:
        raise ValueError(f"only {len(order)} lattice points with {clearance} m clearance "
                         f"for {n} robots")
    sel = order[:n]
    return np.stack([gx[sel], gy[sel], np.full(n, float(theta))], axis=1)
