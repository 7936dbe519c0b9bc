"""pymunk world of Burgers (taiphero.world.physics) and noisy odometry (taiphero.world.odometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taiphero.core.config import load_scenario
from taiphero.core.grid import GridFrame
from taiphero.core.maps import OccupancyMap, load_ros_map
from taiphero.world import physics as ph
from taiphero.world import walls
from taiphero.world.arena import scenario_map
from taiphero.world.odometry import Odometry


@pytest.fixture(scope="module")
def one():
    sc = load_scenario("one")
    return sc, scenario_map(sc)


def _paint(boxes, shape):
    count = np.zeros(shape, dtype=np.int32)
    for ix0, iy0, ix1, iy1 in boxes:
        assert 0 <= ix0 < ix1 <= shape[1] and 0 <= iy0 < iy1 <= shape[0]
        count[iy0:iy1, ix0:ix1] += 1
    return count


def _assert_exact_cover(mask):
    boxes = walls.wall_boxes(mask)
    count = _paint(boxes, mask.shape)
    assert count.max(initial=0) <= 1, "boxes overlap"
    np.testing.assert_array_equal(count.astype(bool), mask)
    return boxes


def _walls(m):
    """Physical wall cells of a map as PhysicsWorld builds them (unknown_is_wall)."""
    return m.occupied_mask() | m.unknown_mask()


_footprint_points = walls.footprint_points
_in_wall = walls.in_wall


def _overlap_depth(pa, pb):
    """Penetration depth of two convex polygons (k, 2) by separating axes (0 if apart)."""
    depth = math.inf
    for poly in (pa, pb):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        a, b = pa @ normals.T, pb @ normals.T
        overlap = np.minimum(a.max(0), b.max(0)) - np.maximum(a.min(0), b.min(0))
        depth = min(depth, float(overlap.min()))
    return max(depth, 0.0)


def _max_pair_overlap(poses):
    polys = walls.footprint_polygons(poses)
    n = len(polys)
    return max(
        (_overlap_depth(polys[i], polys[j]) for i in range(n) for j in range(i + 1, n)),
        default=0.0,
    )


# --- wall boxes ------------------------------------------------------------------


@pytest.mark.parametrize("density", [0.0, 0.05, 0.3, 0.7, 1.0])
def test_wall_boxes_cover_random_masks_exactly(density):
    rng = np.random.default_rng(int(density * 100))
    for shape in [(1, 1), (1, 17), (13, 1), (40, 57)]:
        mask = rng.random(shape) < density
        boxes = _assert_exact_cover(mask)
        if density == 1.0:
            assert len(boxes) == 1
        if density == 0.0:
            assert boxes == []


def test_wall_boxes_cover_blocky_masks_with_few_boxes():
    rng = np.random.default_rng(7)
    mask = np.zeros((60, 80), dtype=bool)
    for _ in range(15):
        x, y = rng.integers(0, 70), rng.integers(0, 50)
        mask[y : y + rng.integers(1, 10), x : x + rng.integers(1, 10)] = True
    boxes = _assert_exact_cover(mask)
    assert len(boxes) < mask.sum() / 5


@pytest.mark.parametrize("name", ["one", "two", "three"])
def test_wall_boxes_cover_builtin_maps(name):
    m = scenario_map(load_scenario(name))
    for mask in (m.occupied_mask(), _walls(m)):
        boxes = _assert_exact_cover(mask)
        assert len(boxes) < mask.sum() / 20


def test_wall_boxes_cover_turtlebot3_world(shared_maps_dir):
    m = load_ros_map(shared_maps_dir / "turtlebot3_world.yaml")
    for mask in (m.occupied_mask(), _walls(m)):
        boxes = _assert_exact_cover(mask)
        assert len(boxes) < mask.sum() / 3


def test_wall_rects_are_the_cells_in_world_coordinates():
    data = np.zeros((4, 6), dtype=np.int8)
    data[1:3, 2:5] = 100
    m = OccupancyMap(data, GridFrame(6, 4, 0.5, (10.0, -2.0, 0.0)))
    rects = walls.wall_rects(m, border=0.0)
    np.testing.assert_allclose(rects, [[11.0, -1.5, 12.5, -0.5]])
    assert len(walls.wall_rects(m, border=1.0)) == 5


def test_rotated_maps_are_refused():
    m = OccupancyMap(np.zeros((4, 4), np.int8), GridFrame(4, 4, 0.1, (0.0, 0.0, 0.3)))
    with pytest.raises(ValueError, match="yaw"):
        ph.PhysicsWorld(m, 1, [[0.2, 0.2, 0.0]])


# --- driving ---------------------------------------------------------------------


def test_straight_drive_follows_limits(one):
    _, m = one
    w = ph.PhysicsWorld(m, 1, [[1.0, 2.0, 0.0]])
    vs = [w.velocities()[0]]
    for _ in range(100):  # 10 s
        w.step([[0.5, 0.0]])  # above the limit: clipped to 0.22
        vs.append(w.velocities()[0])
    vs = np.array(vs)
    p = w.poses()[0]
    ramp_loss = ph.MAX_V**2 / (2 * ph.ACC_V)
    expected = ph.MAX_V * 10.0 - ramp_loss
    assert abs((p[0] - 1.0) - expected) < 0.02 * expected
    assert abs(p[1] - 2.0) < 1e-6 and abs(p[2]) < 1e-6
    assert np.abs(vs[:, 0]).max() <= ph.MAX_V + 1e-9
    assert np.abs(np.diff(vs[:, 0])).max() <= ph.ACC_V * w.dt + 1e-9
    np.testing.assert_allclose(w.commanded(), [[ph.MAX_V, 0.0]])


def test_rotation_respects_limits(one):
    _, m = one
    w = ph.PhysicsWorld(m, 1, [[3.0, 2.0, 0.0]])
    ws = [0.0]
    for _ in range(30):
        w.step([[0.0, 5.0]])
        ws.append(w.velocities()[0, 1])
    ws = np.array(ws)
    assert ws.max() <= ph.MAX_W + 1e-9
    assert ws[-1] == pytest.approx(ph.MAX_W, abs=1e-6)
    assert np.abs(np.diff(ws)).max() <= ph.ACC_W * w.dt + 1e-9
    # turning in place: the axle stays put
    np.testing.assert_allclose(w.poses()[0, :2], [3.0, 2.0], atol=1e-6)
    # braking obeys the acceleration limit too
    w.step([[0.0, 0.0]])
    assert w.velocities()[0, 1] == pytest.approx(ph.MAX_W - ph.ACC_W * w.dt, abs=1e-6)


def test_free_driving_follows_the_unicycle_model(one):
    """On open floor the pose follows exact arcs of the applied (limited) commands."""
    _, m = one
    w = ph.PhysicsWorld(m, 1, [[3.5, 2.3, 0.0]])
    x, y, th = 3.5, 2.3, 0.0
    for k in range(200):  # 20 s: circles of radius 0.2 m, then straight
        w.step([[0.2, 1.0 if k < 150 else 0.0]])
        v, om = w.commanded()[0]
        if om != 0.0:
            x += v / om * (math.sin(th + om * w.dt) - math.sin(th))
            y -= v / om * (math.cos(th + om * w.dt) - math.cos(th))
        else:
            x, y = x + v * w.dt * math.cos(th), y + v * w.dt * math.sin(th)
        th += om * w.dt
        p = w.poses()[0]
        assert math.hypot(p[0] - x, p[1] - y) < 0.01
        assert abs((p[2] - th + math.pi) % (2 * math.pi) - math.pi) < 0.02


@pytest.mark.parametrize(
    "theta, v",
    [(0.0, 0.22), (0.6, 0.22), (math.pi, -0.22), (math.pi / 4, 0.22)],
    ids=["head-on", "oblique", "reversing", "into-corner"],
)
def test_pushing_into_a_wall_does_not_penetrate(one, theta, v):
    _, m = one
    w = ph.PhysicsWorld(m, 1, [[5.5, 3.0, theta]])
    worst = 0.0
    for _ in range(200):  # 20 s: reaches the wall within ~8 s, then pushes
        w.step([[v, 0.0]])
        p = w.poses()
        # analytic depth into the right wall (its face is at x = 6.95)
        worst = max(worst, float(walls.footprint_polygons(p)[0, :, 0].max()) - 6.95)
        assert not _in_wall(m, _footprint_points(p, inset=0.02)).any()
    assert 0.0 < worst < 0.02
    assert w.poses()[0, 0] < 6.95  # did not pass through
    assert np.abs(w.velocities()).max() < 1e-3  # stopped by the wall


def test_robots_spawned_on_one_point_separate(one):
    sc, m = one
    home = [sc.home.x, sc.home.y, 0.0]
    w = ph.PhysicsWorld(m, 3, [home] * 3)
    assert _max_pair_overlap(w.poses()) > 0.1  # they do start on top of each other
    for _ in range(20):  # 2 s at rest
        w.step(np.zeros((3, 2)))
    p = w.poses()
    assert _max_pair_overlap(p) < 0.005
    assert not _in_wall(m, _footprint_points(p, inset=0.02)).any()
    assert np.abs(w.velocities()).max() < 0.05  # pushed apart, not flung
    assert np.hypot(p[:, 0] - home[0], p[:, 1] - home[1]).max() < 0.3


@pytest.mark.parametrize("dy", [0.0, 0.1])
def test_head_on_robots_collide(one, dy):
    _, m = one
    w = ph.PhysicsWorld(m, 2, [[2.5, 2.0, 0.0], [3.5, 2.0 + dy, math.pi]])
    for _ in range(80):
        w.step([[0.22, 0.0], [0.22, 0.0]])
        p = w.poses()
        assert p[1, 0] - p[0, 0] > 0.05  # never pass through each other
        assert _max_pair_overlap(p) < 0.02
    assert np.abs(w.poses()[:, 0] - [2.5, 3.5]).max() < 0.5  # stopped well short of 0.9 m


def test_set_pose(one):
    _, m = one
    w = ph.PhysicsWorld(m, 2, [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    w.step([[0.22, 1.0], [0.22, 0.0]])
    w.set_pose(0, 4.0, 2.0, 1.0)
    np.testing.assert_allclose(w.poses()[0], [4.0, 2.0, 1.0])
    np.testing.assert_array_equal(w.velocities()[0], [0.0, 0.0])
    np.testing.assert_array_equal(w.commanded()[0], [0.0, 0.0])


def test_bad_inputs(one):
    _, m = one
    with pytest.raises(ValueError, match="start_poses"):
        ph.PhysicsWorld(m, 2, [[1.0, 1.0, 0.0]])
    w = ph.PhysicsWorld(m, 2, [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="shape"):
        w.step([[0.1, 0.0]])
    with pytest.raises(ValueError, match="non-finite"):
        w.step([[0.1, 0.0], [math.nan, 0.0]])


def test_a_batch_of_worlds_moves_each_world_as_it_moves_alone(one):
    """PhysicsBatch's (B, n) rows are each world's own: two worlds stepped together
    (one crowded at home, robots pushing each other) give the trajectories each gives
    alone, bit for bit, through a teleport too."""
    sc, m = one
    home = [sc.home.x, sc.home.y, 0.0]
    starts = np.array([[home] * 3, [[1.0, 1.0, 0.0], [2.0, 1.0, 1.0], [1.5, 2.0, -1.0]]])
    batch = ph.PhysicsBatch(m, starts)
    alone = [ph.PhysicsWorld(m, 3, s) for s in starts]
    rng = np.random.default_rng(3)
    for k in range(80):
        cmd = rng.uniform([-0.1, -2.0], [0.22, 2.0], size=(2, 3, 2))
        batch.step(cmd)
        for b, w in enumerate(alone):
            w.step(cmd[b])
        if k == 40:
            batch.set_pose(1, 2, 3.0, 2.0, 0.5)
            alone[1].set_pose(2, 3.0, 2.0, 0.5)
        np.testing.assert_array_equal(batch.poses(), np.stack([w.poses() for w in alone]))
        np.testing.assert_array_equal(batch.velocities(),
                                      np.stack([w.velocities() for w in alone]))
        np.testing.assert_array_equal(batch.commanded(),
                                      np.stack([w.commanded() for w in alone]))
    with pytest.raises(ValueError, match="shape"):
        batch.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="start_poses"):
        ph.PhysicsBatch(m, starts[0])


def _run(m, starts, steps):
    n = len(starts)
    w = ph.PhysicsWorld(m, n, starts)
    out = []
    for k in range(steps):
        cmd = np.stack([np.full(n, 0.22), 2.0 * np.sin(0.1 * k + np.arange(n))], axis=1)
        w.step(cmd)
        out.append(w.poses())
    return np.array(out)


def test_determinism(one):
    sc, m = one
    starts = [[sc.home.x, sc.home.y, 0.0]] * 4 + [[1.5, 1.0, 2.0], [1.0, 1.5, -2.0]]
    a = _run(m, starts, 60)
    b = _run(m, starts, 60)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, :, 0]) > 0.3  # they did move (and collide)


def _random_walk(n, steps, seed):
    rng = np.random.default_rng(seed)
    t = np.zeros((n, 3))
    for _ in range(steps):
        t = t.copy()
        t[:, 0:2] += rng.normal(0.0, 0.02, (n, 2))
        t[:, 2] = (t[:, 2] + rng.normal(0.0, 0.2, n) + math.pi) % (2 * math.pi) - math.pi
        yield t


def test_odometry_without_noise_is_the_truth():
    o = Odometry(5, alphas=(0.0, 0.0, 0.0, 0.0))
    for t in _random_walk(5, 500, 3):
        od = o.update(t)
    np.testing.assert_allclose(od, t, atol=1e-9)


def _straight_drive(n, seed, length=20.0, step=0.022):
    o = Odometry(n, rng=np.random.default_rng(seed))
    t = np.zeros((n, 3))
    o.reset(t)
    errors = {}
    steps = round(length / step)
    for k in range(1, steps + 1):
        t = t.copy()
        t[:, 0] += step
        od = o.update(t)
        if k in (steps // 4, steps):
            errors[k] = np.hypot(od[:, 0] - t[:, 0], od[:, 1] - t[:, 1])
    return od, errors, steps


def test_odometry_error_grows_with_distance_and_is_seeded():
    od, errors, steps = _straight_drive(50, seed=11)
    e5, e20 = errors[steps // 4].mean(), errors[steps].mean()
    assert 0.01 < e5 < e20 < 10.0
    # heading: rot1 and rot2 noise each add alpha2 * trans^2 of variance per step
    predicted = math.sqrt(2 * 0.1 * steps) * 0.022
    assert 0.7 * predicted < np.std(od[:, 2]) < 1.3 * predicted
    od2, _, _ = _straight_drive(50, seed=11)
    np.testing.assert_array_equal(od, od2)
    od3, _, _ = _straight_drive(50, seed=12)
    assert not np.array_equal(od, od3)


def test_odometry_step_noise_matches_the_diff_model():
    """One step of known (rot1, trans, rot2): the three parts get the model's variances."""
    n = 40_000
    alphas = (0.2, 0.05, 0.01, 0.01)  # distinct, and trans_hat stays > 0 (4.9 sigma)
    rot1, trans, rot2 = 0.3, 0.2, -0.2
    o = Odometry(n, alphas=alphas, rng=np.random.default_rng(5))
    o.reset(np.zeros((n, 3)))
    od = o.update(np.tile([trans * math.cos(rot1), trans * math.sin(rot1), rot1 + rot2], (n, 1)))
    r1_hat = np.arctan2(od[:, 1], od[:, 0])
    got = {"rot1": r1_hat, "trans": np.hypot(od[:, 0], od[:, 1]), "rot2": od[:, 2] - r1_hat}
    a1, a2, a3, a4 = alphas
    want = {
        "rot1": (rot1, math.sqrt(a1 * rot1**2 + a2 * trans**2)),
        "trans": (trans, math.sqrt(a3 * trans**2 + a4 * rot1**2 + a4 * rot2**2)),
        "rot2": (rot2, math.sqrt(a1 * rot2**2 + a2 * trans**2)),
    }
    for key, (mean, sd) in want.items():
        assert np.mean(got[key]) == pytest.approx(mean, abs=4 * sd / math.sqrt(n)), key
        assert np.std(got[key]) == pytest.approx(sd, rel=0.03), key


def test_odometry_rest_adds_no_noise_and_checks_inputs():
    o = Odometry(3, rng=np.random.default_rng(0))
    p = np.array([[1.0, 2.0, 0.5], [0.0, 0.0, -3.0], [4.0, 1.0, 3.1]])
    assert np.array_equal(o.update(p), p)  # first call aligns odom with truth
    for _ in range(10):
        od = o.update(p)
    np.testing.assert_array_equal(od, p)
    with pytest.raises(ValueError):
        o.update(p[:2])
    with pytest.raises(ValueError, match="rng"):
        Odometry(2)


def test_odometry_of_all_worlds_at_once_equals_each_world_alone():
    """update_worlds (one vectorized pass, each world's own generator) gives every
    world bit for bit the odometry of its own updates."""
    from taiphero.world.odometry import update_worlds

    B, n = 4, 3
    walks = [list(_random_walk(n, 60, seed)) for seed in range(B)]
    alone = [Odometry(n, rng=np.random.default_rng(100 + b)) for b in range(B)]
    together = [Odometry(n, rng=np.random.default_rng(100 + b)) for b in range(B)]
    for b in range(B):
        alone[b].reset(walks[b][0])
        together[b].reset(walks[b][0])
    for k in range(1, 60):
        for b in range(B):
            alone[b].update(walks[b][k])
        update_worlds(together, np.stack([walks[b][k] for b in range(B)]))
    for a, t in zip(alone, together, strict=True):
        np.testing.assert_array_equal(a.poses, t.poses)
    with pytest.raises(ValueError):
        update_worlds(together, np.zeros((B, n + 1, 3)))



def test_reads_follow_the_state(one):
    """Poses and velocities are read once per physics state (a step reads each twice):
    a step or a teleport makes the next read fresh, and callers get their own copies."""
    _, m = one
    w = ph.PhysicsWorld(m, 1, [[1.0, 1.0, 0.0]])
    first = w.poses()
    first[0, 0] = 99.0  # the caller's copy
    assert w.poses()[0, 0] == pytest.approx(1.0)
    for _ in range(5):
        w.step([[0.22, 0.0]])
    assert w.poses()[0, 0] > 1.05 and w.velocities()[0, 0] > 0.1
    w.set_pose(0, 2.0, 1.0, 0.0)
    assert w.poses()[0, 0] == 2.0 and w.velocities()[0, 0] == 0.0
