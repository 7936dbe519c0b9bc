"""Rigid-body worlds of TurtleBot3 Burgers: one pymunk Space per world.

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

import atexit
import math
import weakref

import numpy as np
import pymunk
import pymunk.batch as pmb

try:  # pymunk's cffi handle, to free spaces at exit (below)
    from pymunk._chipmunk_cffi import ffi
except ImportError:  # another pymunk layout: leave the spaces to pymunk
    ffi = None

from taiphero.core.geometry import wrap_angle
from taiphero.core.maps import OccupancyMap
from taiphero.core.robot import ACC_V, ACC_W, FOOTPRINT, MASS, MAX_V, MAX_W
from taiphero.world.walls import check_unrotated, wall_rects

# Every space still alive, freed before the interpreter shuts down: pymunk frees a
# space in a finalizer, and a simulation's spaces, held in reference cycles, are
# otherwise collected after pymunk's module globals are gone, where that finalizer
# fails ("Exception ignored from callback for ffi.gc ... spacefree") once per world.
_SPACES: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _free_spaces() -> None:
    for space in list(_SPACES):
        if ffi is not None and hasattr(space, "_space"):
            ffi.release(space._space)  # runs pymunk's own finalizer now
    _SPACES.clear()

# --- traction (the Burger's limits are taiphero.core.robot's) -------------------

#: traction limit of the two wheels: mu ~ 1 on a 1 kg robot gives about 10 N,
#: well below the XL430 motors' stall force (2 x 1.4 N m / 0.033 m ~ 85 N)
DRIVE_FORCE = 10.0  # N
#: the same traction at half the wheel separation (0.16 m / 2)
DRIVE_TORQUE = 0.8  # N m
#: metres: pymunk's default (0.1, meant for pixels) let robots sink 0.1 m into walls
COLLISION_SLOP = 0.001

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


class PhysicsBatch:
    """B worlds of n Burgers on one map, a pymunk space each, read and written as
    (B, n, ...) arrays: `poses()`, `velocities()`, `step(cmd)`, `commanded()`.

    One space per world, not all worlds in one: a shared space whose worlds never
    touch (a shape filter category per world) steps 16 worlds of scenario one about
    30 % faster, but a world's contacts are then solved in an order that depends on
    the other worlds' shapes, and its results on its batch (see the README's
    Performance).

    Parameters
    ----------
    occ_map: the worlds' occupancy map (unrotated).
    start_poses: (B, n, 3) world ``(x, y, theta)``. Robots that start on the same
        point as an earlier robot of their world (within 1 mm) are moved by
        :func:`spawn_jitter` (1-10 mm); physics then pushes them apart.
    dt: control step (s); ``substeps`` fixed pymunk steps of ``dt/substeps``.
    unknown_is_wall: unknown cells (-1) become walls as well as occupied ones.
    border: thickness (m) of the walls added around the grid (0: none).
    """

    def __init__(
        self,
        occ_map: OccupancyMap,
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
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be > 0 seconds, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        poses = np.asarray(start_poses, dtype=np.float64)
        if poses.ndim != 3 or poses.shape[2] != 3 or not np.isfinite(poses).all():
            raise ValueError(f"start_poses must be finite (worlds, robots, 3), "
                             f"got shape {poses.shape}")
        check_unrotated(occ_map.frame)

        self.occ_map = occ_map
        self.worlds, self.n = B, n = poses.shape[:2]
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.max_v, self.max_w = float(max_v), float(max_w)
        self.acc_v, self.acc_w = float(acc_v), float(acc_w)
        self._maxcmd = np.array([self.max_v, self.max_w])
        self._dcmd = np.array([self.acc_v, self.acc_w]) * self.dt
        self.wall_rects = wall_rects(occ_map, unknown_is_wall, border)

        verts = [tuple(v) for v in FOOTPRINT.tolist()]
        moment = pymunk.moment_for_poly(mass, verts)  # about base_link, the CoG
        self.spaces: list[pymunk.Space] = []
        self.bodies: list[list[pymunk.Body]] = []  # [world][robot]
        self.controls: list[list[pymunk.Body]] = []
        for b in range(B):
            space = pymunk.Space()
            space.collision_slop = float(collision_slop)
            space.iterations = int(iterations)
            space.gravity = (0.0, 0.0)
            space.damping = 1.0  # no drag: the drive joints hold robots still
            walls = []
            for x0, y0, x1, y1 in self.wall_rects.tolist():
                shape = pymunk.Poly(space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
                shape.friction = friction
                walls.append(shape)
            space.add(*walls)
            self.n_wall_shapes = len(walls)
            bodies, controls = _add_robots(space, poses[b], verts, mass, moment, friction,
                                           drive_force, drive_torque)
            self.spaces.append(space)
            _SPACES.add(space)
            self.bodies.append(bodies)
            self.controls.append(controls)

        # pymunk.batch walks bodies in native order: dynamic and kinematic ones in
        # insertion order (robots rows 0..n-1, control bodies rows n..2n-1), then
        # static ones (the walls' static body). Checked here, not assumed. Each space
        # gets the velocity rows it is written from: robots, controls, static (stay 0).
        self._set_arrs, self._writes = [], []
        for b, space in enumerate(self.spaces):
            ids = pmb.Buffer()
            pmb.get_space_bodies(space, pmb.BodyFields.BODY_ID, ids)
            native = list(memoryview(ids.int_buf()).cast("P"))
            if native[: 2 * n] != [body.id for body in self.bodies[b] + self.controls[b]] or any(
                    body.body_type != pymunk.Body.STATIC for body in space.bodies
                    if body.id in native[2 * n:]):
                raise RuntimeError("unexpected pymunk body order; batch I/O would mix "
                                   "robots up")
            arr = np.zeros((len(native), 3), dtype=np.float64)
            write = pmb.Buffer()
            if n:
                write.set_float_buf(arr.reshape(-1))
            self._set_arrs.append(arr)
            self._writes.append(write)

        self._read = pmb.Buffer()
        self._reads: dict = {}  # fields -> (B, 2n, stride) records of the current state
        self.version = 0  # counts the states: step() and set_pose() make a new one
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
        assert lay.float_stride == 3  # the rows of _set_arrs
        self._cmd = np.zeros((B, n, 2), dtype=np.float64)  # last applied (v, w)
        self.time = 0.0

    # --- batched reads --------------------------------------------------------

    def _get(self, fields, stride: int) -> np.ndarray:
        """The robot and control rows of `fields`, (B, 2n, stride), read once per
        physics state: a step reads the velocities twice and the poses twice (before
        and after), so step() and set_pose() are what forget them."""
        rec = self._reads.get(fields)
        if rec is None:
            buf, rows = self._read, 2 * self.n
            rec = np.empty((self.worlds, rows, stride))
            for b, space in enumerate(self.spaces):
                buf.clear()
                pmb.get_space_bodies(space, fields, buf)
                rec[b] = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(
                    -1, stride)[:rows]
            self._reads[fields] = rec
        return rec

    def _forget(self) -> None:
        self._reads.clear()
        self.version += 1

    def poses(self) -> np.ndarray:
        """True ``(x, y, theta)`` float64 (B, n, 3), theta wrapped to [-pi, pi)."""
        rec = self._get(_F_POSE, self._stride_pose)[:, : self.n]
        out = np.empty((self.worlds, self.n, 3), dtype=np.float64)
        out[..., 0:2] = rec[..., self._pose_p : self._pose_p + 2]
        out[..., 2] = wrap_angle(rec[..., self._pose_a])
        return out

    def velocities(self) -> np.ndarray:
        """Actual ``(v, w)`` float64 (B, n, 2): forward speed in the robot frame, yaw rate."""
        rec = self._get(_F_ANGLE_VEL, self._stride_read)[:, : self.n]
        a = rec[..., self._lay_a]
        vx, vy = rec[..., self._lay_v], rec[..., self._lay_v + 1]
        out = np.empty((self.worlds, self.n, 2), dtype=np.float64)
        out[..., 0] = vx * np.cos(a) + vy * np.sin(a)
        out[..., 1] = rec[..., self._lay_w]
        return out

    def commanded(self) -> np.ndarray:
        """The ``(v, w)`` (B, n, 2) applied in the last step, after the limits."""
        return self._cmd.copy()

    # --- stepping -------------------------------------------------------------

    def limit(self, cmd) -> np.ndarray:
        """``cmd`` (B, n, 2) clipped to the speed limits, then to the acceleration
        limits relative to the last applied command (a velocity smoother)."""
        c = np.asarray(cmd, dtype=np.float64)
        if c.shape != self._cmd.shape:
            raise ValueError(f"cmd must have shape {self._cmd.shape}, got {c.shape}")
        if not np.isfinite(c).all():
            raise ValueError("cmd contains non-finite values")
        # prev lies within the speed limits, so one clip to the intersection of the
        # speed window and the acceleration window equals clipping to each in turn
        prev = self._cmd
        lo = np.maximum(prev - self._dcmd, -self._maxcmd)
        hi = np.minimum(prev + self._dcmd, self._maxcmd)
        return np.minimum(np.maximum(c, lo), hi)

    def step(self, cmd) -> None:
        """Advance every world one control step with commanded ``(v, w)`` (B, n, 2)."""
        lim = self.limit(cmd)
        self._cmd = lim
        n = self.n
        if n:
            rec = self._get(_F_ANGLE_VEL, self._stride_read)
            heading = rec[:, :n, self._lay_a] + lim[..., 1] * (0.5 * self.dt)
            vx, vy = lim[..., 0] * np.cos(heading), lim[..., 0] * np.sin(heading)
            for b, (space, arr, write) in enumerate(zip(self.spaces, self._set_arrs,
                                                        self._writes, strict=True)):
                # robots keep their own velocities (written back unchanged)
                arr[:n, 0:2] = rec[b, :n, self._lay_v : self._lay_v + 2]
                arr[:n, 2] = rec[b, :n, self._lay_w]
                arr[n : 2 * n, 0] = vx[b]
                arr[n : 2 * n, 1] = vy[b]
                arr[n : 2 * n, 2] = lim[b, :, 1]
                pmb.set_space_bodies(space, _F_VEL, write)
        self._forget()
        h = self.h
        for space in self.spaces:
            for _ in range(self.substeps):
                space.step(h)
        self.time += self.dt

    def set_pose(self, world: int, i: int, x: float, y: float, theta: float) -> None:
        """Teleport robot ``i`` of ``world`` (at rest, command state cleared)."""
        body, ctrl = self.bodies[world][i], self.controls[world][i]
        for b in (body, ctrl):
            b.position = (float(x), float(y))
            b.angle = float(theta)
            b.velocity = (0.0, 0.0)
            b.angular_velocity = 0.0
        self.spaces[world].reindex_shapes_for_body(body)
        self._forget()
        self._cmd[world, i] = 0.0


def _add_robots(space: pymunk.Space, poses: np.ndarray, verts, mass: float, moment: float,
                friction: float, drive_force: float, drive_torque: float
                ) -> tuple[list[pymunk.Body], list[pymunk.Body]]:
    """One world's Burgers at poses (n, 3), then their control bodies and drive joints."""
    n = len(poses)
    starts = poses.copy()
    for i in range(n):
        for j in range(i):
            if math.hypot(*(starts[i, :2] - poses[j, :2])) < 1e-3:
                jx, jy = spawn_jitter(i)
                starts[i, 0] += jx
                starts[i, 1] += jy
                break
    bodies, controls = [], []
    for i in range(n):
        body = pymunk.Body(mass, moment)
        body.position = (starts[i, 0], starts[i, 1])
        body.angle = starts[i, 2]
        shape = pymunk.Poly(body, verts)
        shape.friction = friction
        space.add(body, shape)
        bodies.append(body)
    for i in range(n):
        ctrl = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        ctrl.position = (starts[i, 0], starts[i, 1])
        ctrl.angle = starts[i, 2]
        space.add(ctrl)
        pivot = pymunk.PivotJoint(ctrl, bodies[i], (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = float(drive_force)
        gear = pymunk.GearJoint(ctrl, bodies[i], 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = float(drive_torque)
        space.add(pivot, gear)
        controls.append(ctrl)
    return bodies, controls


class PhysicsWorld:
    """One world of ``n_robots`` Burgers: a :class:`PhysicsBatch` of one world, with
    (n, ...) arrays; the keyword arguments are PhysicsBatch's."""

    def __init__(self, occ_map: OccupancyMap, n_robots: int, start_poses, dt: float = 0.1,
                 substeps: int = 10, **kwargs):
        n = int(n_robots)
        if n < 0 or n != n_robots:
            raise ValueError(f"n_robots must be a non-negative integer, got {n_robots!r}")
        poses = np.asarray(start_poses, dtype=np.float64)
        if poses.shape != (n, 3) or not np.isfinite(poses).all():
            raise ValueError(f"start_poses must be finite (n_robots, 3) = ({n}, 3), "
                             f"got shape {poses.shape}")
        self.batch = PhysicsBatch(occ_map, poses[None], dt, substeps, **kwargs)
        self.occ_map, self.n, self.dt, self.substeps = occ_map, n, self.batch.dt, substeps
        self.space = self.batch.spaces[0]
        self.bodies, self.controls = self.batch.bodies[0], self.batch.controls[0]
        self.wall_rects, self.n_wall_shapes = self.batch.wall_rects, self.batch.n_wall_shapes

    @property
    def version(self) -> int:
        return self.batch.version

    @property
    def time(self) -> float:
        return self.batch.time

    def poses(self) -> np.ndarray:
        """True ``(x, y, theta)`` float64 (n, 3), theta wrapped to [-pi, pi)."""
        return self.batch.poses()[0]

    def velocities(self) -> np.ndarray:
        """Actual ``(v, w)`` float64 (n, 2): forward speed in the robot frame, yaw rate."""
        return self.batch.velocities()[0]

    def commanded(self) -> np.ndarray:
        """The ``(v, w)`` (n, 2) applied in the last step, after the limits."""
        return self.batch.commanded()[0]

    def step(self, cmd) -> None:
        """Advance one control step with commanded ``(v, w)`` per robot (n, 2)."""
        c = np.asarray(cmd, dtype=np.float64)
        if c.shape != (self.n, 2):
            raise ValueError(f"cmd must have shape ({self.n}, 2), got {c.shape}")
        self.batch.step(c[None])

    def set_pose(self, i: int, x: float, y: float, theta: float) -> None:
        """Teleport robot ``i`` (at rest, command state cleared)."""
        self.batch.set_pose(0, i, x, y, theta)
