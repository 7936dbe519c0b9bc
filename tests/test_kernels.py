"""Every kernel against its numpy reference, plus the properties the thesis relies on."""

import math

import numpy as np
import pytest
import taichi as ti

from taiphero import kernels as K
from taiphero.core import backend
from taiphero.kernels import lidar, rng
from taiphero.kernels import reference as ref


@pytest.fixture(scope="module", autouse=True)
def _taichi():
    backend.init("cpu")


def field(arr, dtype=None):
    arr = np.ascontiguousarray(arr)
    f = ti.field(dtype or (ti.u8 if arr.dtype == np.uint8 else ti.f32), arr.shape)
    f.from_numpy(arr)
    return f


def random_poses(gen, B, R, H, W, margin=1.0):
    return np.stack([gen.uniform(margin, W - margin, (B, R)),
                     gen.uniform(margin, H - margin, (B, R)),
                     gen.uniform(-2 * math.pi, 2 * math.pi, (B, R))], axis=-1).astype(np.float32)


def random_walls(gen, B, H, W, p=0.08):
    occ = (gen.random((B, H, W)) < p).astype(np.uint8)
    occ[:, [0, -1], :] = 1
    occ[:, :, [0, -1]] = 1
    return occ


# --- deposit ------------------------------------------------------------------


def test_blob_normalizations():
    peak = K.gaussian_blob(11, 1.2, "peak")
    unit = K.gaussian_blob(11, 1.2, "sum")
    assert peak.shape == (11, 11) and peak[5, 5] == pytest.approx(1.0)
    assert unit.sum() == pytest.approx(1.0, rel=1e-6)
    np.testing.assert_allclose(peak, peak.T)
    np.testing.assert_allclose(peak, peak[::-1, ::-1])
    assert peak[5, 6] == pytest.approx(math.exp(-1 / (2 * 1.44)), rel=1e-6)
    for bad in [dict(size=10), dict(size=0), dict(sigma=0.0), dict(normalization="max")]:
        with pytest.raises(ValueError):
            K.gaussian_blob(**{"size": 11, "sigma": 1.2, "normalization": "peak", **bad})


@pytest.mark.parametrize("integer", [True, False])
@pytest.mark.parametrize("normalization", ["peak", "sum"])
def test_deposit_matches_reference(integer, normalization):
    gen = np.random.default_rng(1)
    B, R, H, W = 3, 4, 30, 41
    blob = K.gaussian_blob(11, 1.2, normalization)
    maps = np.floor(gen.uniform(0, 60, (B, R, H, W))).astype(np.float32)
    f, bf = field(maps), field(blob)
    expect = maps.copy()
    for _ in range(4):
        pose = random_poses(gen, B, R, H, W, margin=-3.0)  # some blobs cross the edge
        amount = gen.uniform(0, 100, (B, R)).astype(np.float32)
        amount[gen.random((B, R)) < 0.3] = 0.0
        K.deposit(f, bf, pose, amount, integer)
        ref.deposit(expect, blob, pose, amount, integer)
    got = f.to_numpy()
    np.testing.assert_array_equal(got, expect)
    assert got.min() >= 0 and got.max() <= 100
    if integer:
        np.testing.assert_array_equal(got, np.floor(got))


def test_deposit_near_edge_is_cut_not_wrapped():
    H, W = 20, 30
    blob = K.gaussian_blob()
    f, bf = field(np.zeros((1, 1, H, W), np.float32)), field(blob)
    pose = np.array([[[0.5, 0.5, 0.0]]], np.float32)  # cell (0, 0): the lower-left corner
    K.deposit(f, bf, pose, np.array([[100.0]], np.float32), integer=False)
    got = f.to_numpy()[0, 0]
    np.testing.assert_allclose(got[:6, :6], 100 * blob[5:, 5:], rtol=1e-6)
    assert got[6:, :].sum() == 0 and got[:, 6:].sum() == 0  # nothing wrapped to far edges
    assert got[0, 0] == pytest.approx(100.0)


def test_deposit_saturates_at_100_and_only_where_asked():
    blob = K.gaussian_blob()
    f, bf = field(np.zeros((2, 2, 15, 15), np.float32)), field(blob)
    pose = np.full((2, 2, 3), 7.5, np.float32)
    amount = np.array([[100, 0], [0, 15]], np.float32)
    for _ in range(5):
        K.deposit(f, bf, pose, amount)
    got = f.to_numpy()
    assert got[0, 0, 7, 7] == 100 and got[0, 0].max() == 100
    assert got[0, 1].sum() == 0 and got[1, 0].sum() == 0
    assert got[1, 1, 7, 7] == 75  # 5 x 15, floored integers
    assert got[1, 1, 7, 8] == 5 * math.floor(15 * blob[5, 6])


# --- merge --------------------------------------------------------------------


def test_merge_is_clamped_sum_of_local_maps():
    gen = np.random.default_rng(2)
    local = np.floor(gen.uniform(0, 70, (3, 5, 17, 23))).astype(np.float32)
    central = field(np.zeros((3, 1, 17, 23), np.float32))
    K.merge(field(local), central)
    got = central.to_numpy()
    np.testing.assert_array_equal(got, ref.merge(local))
    assert got.max() == 100 and (got < 100).any()
    np.testing.assert_array_equal(got[:, 0], np.minimum(local.sum(axis=1), 100))


def test_merge_is_idempotent():
    local = field(np.full((1, 2, 4, 4), 30, np.float32))
    central = field(np.zeros((1, 1, 4, 4), np.float32))
    K.merge(local, central)
    K.merge(local, central)  # a duplicated broadcast changes nothing
    assert (central.to_numpy() == 60).all()


def test_accumulate_adds_each_robots_map_in_turn_clamped():
    """The thesis's central_p_map: P = clamp_i(P + P_r) for each received map in robot
    order; the robots' maps are emptied once sent."""
    gen = np.random.default_rng(5)
    local = gen.uniform(0, 60, (2, 3, 13, 17)).astype(np.float32)
    start = np.floor(gen.uniform(0, 80, (2, 1, 13, 17))).astype(np.float32)
    for integer in (True, False):
        lf, cf = field(local.copy()), field(start.copy())
        K.accumulate(lf, cf, integer)
        want_local, want = local.copy(), start.copy()
        ref.accumulate(want_local, want, integer)
        np.testing.assert_array_equal(cf.to_numpy(), want)
        assert not lf.to_numpy().any()
        # by hand for one cell: clamp after each robot, not once at the end
        v = start[1, 0, 4, 6]
        for r in range(3):
            v = min(max(v + local[1, r, 4, 6], 0), 100)
            v = np.floor(v) if integer else v
        assert cf.to_numpy()[1, 0, 4, 6] == pytest.approx(v)
    # a message is added once: a second accumulate of the emptied maps changes nothing
    before = cf.to_numpy()
    K.accumulate(lf, cf, False)
    np.testing.assert_array_equal(cf.to_numpy(), before)


@pytest.mark.parametrize("integer", [True, False])
def test_accumulate_over_the_deposits_boxes_is_the_whole_grids(integer):
    """Deposits tracked by deposit_boxes (some cut at the map's edge or off it, some
    robots laying nothing), then accumulate over those boxes only: every deposit lies
    in its robot's box, and the central maps are the whole grid's (the numpy
    reference), bit for bit, with every local map emptied."""
    gen = np.random.default_rng(11)
    B, R, H, W = 2, 4, 30, 41
    blob = field(K.gaussian_blob(11, 1.2, "peak"))
    lf = field(np.zeros((B, R, H, W), np.float32))
    start = gen.uniform(0, 100, (B, 1, H, W)).astype(np.float32)
    start = np.floor(start) if integer else start
    cf = field(start.copy())
    boxes = np.empty((B, R, 4), np.int32)
    boxes[...] = (H, -1, W, -1)
    for _ in range(5):
        pose = gen.uniform(-8, [W + 8, H + 8], (B, R, 2)).astype(np.float32)
        amount = np.where(gen.random((B, R)) < 0.6, gen.choice([15.0, 100.0], (B, R)),
                          0.0).astype(np.float32)
        K.deposit(lf, blob, pose, amount, integer)
        K.deposit_boxes(boxes, pose, amount, 11, (H, W))
    local = lf.to_numpy()
    outside = np.ones(local.shape, bool)
    for b in range(B):
        for r in range(R):
            y0, y1, x0, x1 = boxes[b, r]
            outside[b, r, y0:y1 + 1, x0:x1 + 1] = False
    assert local.any() and not local[outside].any()
    want_local, want = local.copy(), start.copy()
    ref.accumulate(want_local, want, integer)
    K.accumulate(lf, cf, integer, boxes=boxes)
    np.testing.assert_array_equal(cf.to_numpy(), want)
    assert not lf.to_numpy().any()


# --- evaporation and diffusion ---------------------------------------------------


@pytest.mark.parametrize("integer", [True, False])
@pytest.mark.parametrize("shape", [(2, 3, 25, 37), (1, 1, 1, 9), (1, 1, 7, 1), (1, 2, 240, 400)])
def test_stencil_matches_reference(integer, shape):
    gen = np.random.default_rng(3)
    B, M, H, W = shape
    p = np.floor(gen.uniform(0, 100, shape)).astype(np.float32)
    free = (1 - random_walls(gen, B, H, W, p=0.15)).astype(np.uint8) if H > 2 and W > 2 \
        else np.ones((B, H, W), np.uint8)
    src, dst, ff = field(p), field(np.zeros_like(p)), field(free)
    expect = p
    for _ in range(3):
        K.evaporate_diffuse(src, dst, ff, 0.02, 0.2, 1.0, integer)
        expect = ref.evaporate_diffuse(expect, free, 0.02, 0.2, 1.0, integer)
        src, dst = dst, src
    got = src.to_numpy()
    # Same float32 operations in the same order (fast_math is off): bit-identical,
    # which integer mode's floor() would expose at once if it were not.
    np.testing.assert_array_equal(got, expect)
    assert got.min() >= 0 and got.max() <= 100
    if integer:
        np.testing.assert_array_equal(got, np.floor(got))


def test_mass_conserved_without_evaporation_in_closed_arena():
    gen = np.random.default_rng(4)
    H, W = 50, 60
    free = 1 - random_walls(gen, 1, H, W, p=0.1)
    p = (gen.uniform(0, 100, (1, 2, H, W)) * free[:, None]).astype(np.float32)
    src, dst, ff = field(p), field(np.zeros_like(p)), field(free)
    total = p.astype(np.float64).sum()
    for _ in range(200):
        K.evaporate_diffuse(src, dst, ff, 0.0, 0.25, 1.0, integer=False)
        src, dst = dst, src
    got = src.to_numpy()
    assert got.astype(np.float64).sum() == pytest.approx(total, rel=1e-5)
    assert (got[:, :, free[0] == 0] == 0).all()  # nothing flowed into the walls
    assert got.std() < p.std()  # and it did diffuse


def test_integer_mode_loses_mass_and_stays_in_range():
    gen = np.random.default_rng(5)
    p = np.floor(gen.uniform(0, 100, (1, 1, 30, 30))).astype(np.float32)
    free = np.ones((1, 30, 30), np.uint8)
    src, dst, ff = field(p), field(np.zeros_like(p)), field(free)
    last = p.sum()
    for _ in range(20):
        K.evaporate_diffuse(src, dst, ff, 0.0, 0.1, 1.0, integer=True)
        src, dst = dst, src
        now = src.to_numpy()
        assert now.sum() <= last and now.min() >= 0 and now.max() <= 100
        np.testing.assert_array_equal(now, np.floor(now))
        last = now.sum()
    assert last < p.sum()


def test_walls_are_no_flux():
    H, W = 20, 20
    free = np.ones((1, H, W), np.uint8)
    free[0, :, 10] = 0  # a wall column splits the arena
    p = np.zeros((1, 1, H, W), np.float32)
    p[0, 0, :, :10] = 80
    src, dst, ff = field(p), field(np.zeros_like(p)), field(free)
    for _ in range(100):
        K.evaporate_diffuse(src, dst, ff, 0.0, 0.25, 1.0, integer=False)
        src, dst = dst, src
    got = src.to_numpy()[0, 0]
    assert got[:, 11:].sum() == 0
    np.testing.assert_allclose(got[:, :10], 80)


def test_evaporation_only_is_exponential_decay():
    p = np.full((1, 1, 5, 5), 64.0, np.float32)
    src, dst, ff = field(p), field(np.zeros_like(p)), field(np.ones((1, 5, 5), np.uint8))
    K.evaporate_diffuse(src, dst, ff, 0.5, 0.0, 1.0, integer=False)
    np.testing.assert_allclose(dst.to_numpy(), 32.0)


def test_unstable_or_aliased_stencil_is_rejected():
    f = field(np.zeros((1, 1, 4, 4), np.float32))
    g = field(np.zeros((1, 1, 4, 4), np.float32))
    ff = field(np.ones((1, 4, 4), np.uint8))
    with pytest.raises(ValueError, match="unstable"):
        K.evaporate_diffuse(f, g, ff, 0.0, 0.3, 1.0)
    with pytest.raises(ValueError, match="unstable"):
        K.evaporate_diffuse(f, g, ff, 0.0, 0.1, 3.0)
    with pytest.raises(ValueError):
        K.evaporate_diffuse(f, g, ff, 2.0, 0.1, 1.0)
    with pytest.raises(ValueError):
        K.evaporate_diffuse(f, f, ff, 0.0, 0.1, 1.0)


# --- sector sensor ----------------------------------------------------------------


@pytest.mark.parametrize("n,angle,radius,res", [(5, 180.0, 0.5, 0.05), (4, 120.0, 0.3, 0.05),
                                                (8, 360.0, 0.4, 0.1), (1, 90.0, 0.5, 0.03)])
@pytest.mark.parametrize("per_robot", [False, True])
def test_sector_sums_match_reference(n, angle, radius, res, per_robot):
    gen = np.random.default_rng(6)
    B, R, H, W = 2, 7, 40, 50
    maps = np.floor(gen.uniform(0, 100, (B, R if per_robot else 1, H, W))).astype(np.float32)
    pose = random_poses(gen, B, R, H, W, margin=-2.0)  # some robots near or past the edge
    pose[0, 0, 2] = 0.0
    pose[0, 1, 2] = math.pi / 2
    out = np.zeros((B, R, n), np.float32)
    K.sector_sums(field(maps), pose, out, radius, res, angle, per_robot)
    np.testing.assert_array_equal(out, ref.sector_sums(maps, pose, n, radius, res, angle,
                                                       per_robot))


def test_sector_sums_of_symmetric_field_are_symmetric():
    H = W = 41
    yy, xx = np.mgrid[0:H, 0:W]
    base = np.floor(100 * np.exp(-((xx - 28) ** 2 + (yy - 20) ** 2 * 0.3) / 60.0))
    base = base + (yy - 20) ** 2 % 7  # any field symmetric about the row y = 20
    maps = base.astype(np.float32)[None, None]
    out = np.zeros((1, 1, 5), np.float32)
    K.sector_sums(field(maps), np.array([[[20.5, 20.5, 0.0]]], np.float32), out, 0.5, 0.05)
    np.testing.assert_array_equal(out[0, 0], out[0, 0, ::-1])
    assert out[0, 0, 2] > out[0, 0, 0]  # the blob lies ahead


def test_sector_geometry_one_cell_at_a_time():
    """A single marked cell lands in the sector its bearing says, boundaries in both."""
    H = W = 31
    pose = np.array([[[15.5, 15.5, 0.0]]], np.float32)
    # (row, col) -> sectors, for 5 sectors (boundaries at +-18, +-54, +-90 deg) and
    # for 4 (boundaries at 0, +-45, +-90 deg, which integer offsets hit exactly)
    cases = {5: {(15, 25): [2], (25, 15): [4], (5, 15): [0], (15, 5): [], (10, 20): [1],
                 (18, 24): [3]},
             4: {(10, 20): [0, 1], (15, 25): [1, 2], (20, 20): [2, 3], (16, 24): [2]}}
    for n, table in cases.items():
        for (y, x), sectors in table.items():
            maps = np.zeros((1, 1, H, W), np.float32)
            maps[0, 0, y, x] = 7
            out = np.zeros((1, 1, n), np.float32)
            K.sector_sums(field(maps), pose, out, 0.5, 0.05)
            got = [i for i in range(n) if out[0, 0, i] == 7]
            assert got == sectors, (n, y, x, out)
    maps = np.zeros((1, 1, H, W), np.float32)
    maps[0, 0, 15, 26] = 9  # 11 cells away: outside r = 0.5 m = 10 cells
    maps[0, 0, 15, 15] = 9  # the robot's own cell has no bearing
    out = np.zeros((1, 1, 5), np.float32)
    K.sector_sums(field(maps), pose, out, 0.5, 0.05)
    assert out.sum() == 0


# --- lidar ------------------------------------------------------------------------


@pytest.mark.parametrize("skip", [False, True])
def test_scan_matches_reference(skip):
    gen = np.random.default_rng(7)
    B, R, H, W = 3, 5, 60, 80
    occ = random_walls(gen, B, H, W, p=0.03)
    pose = random_poses(gen, B, R, H, W)
    pose[0, 0, 2] = 0.0  # axis-aligned beams exercise dx == 0 / dy == 0
    seeds = np.array([1, 2, 3], np.uint32)
    clear = field(lidar.clearance(occ)) if skip else None
    for counter in (0, 17):
        out = np.zeros((B, R, 360), np.float32)
        K.scan(field(occ), pose, out, 0.05, seeds=seeds, counter=counter, clear=clear)
        expect = ref.scan(occ, pose, 360, 0.05, seeds=seeds, counter=counter)
        np.testing.assert_array_equal(np.isposinf(out), np.isposinf(expect))
        np.testing.assert_array_equal(np.isneginf(out), np.isneginf(expect))
        fin = np.isfinite(expect)
        assert fin.mean() > 0.5
        np.testing.assert_allclose(out[fin], expect[fin], atol=1e-5)


def test_clearance_is_the_free_square_around_each_cell():
    gen = np.random.default_rng(3)
    occ = random_walls(gen, 2, 30, 40, p=0.02)
    occ[1] = 0
    occ[1, 29, 5] = 1  # one blocking cell: the grid's edge does not count
    got = lidar.clearance(occ)
    rows, cols = np.mgrid[0:30, 0:40]
    for b in range(2):
        by, bx = np.nonzero(occ[b])
        cheb = np.maximum(np.abs(rows[..., None] - by), np.abs(cols[..., None] - bx)).min(-1)
        np.testing.assert_array_equal(got[b], np.minimum(cheb, lidar.CLEARANCE_MAX))
    assert (lidar.clearance(np.zeros((1, 4, 4), np.uint8)) == lidar.CLEARANCE_MAX).all()


def test_skipping_free_cells_reads_exactly_the_same():
    """The jumps over free squares land on the DDA's own steps: bit-equal readings, in an
    open room where most beams jump, from cell corners and along the axes and diagonals
    (ties between row and column crossings), with and without robots."""
    gen = np.random.default_rng(21)
    B, R, H, W = 2, 6, 120, 200
    occ = random_walls(gen, B, H, W, p=0.002)
    pose = separated_robots(gen, B, R, H, W, 0.05)
    pose[0, :, :2] = np.round(pose[0, :, :2])
    pose[0, :, 2] = [0.0, math.pi / 2, math.pi / 4, math.pi, -3 * math.pi / 4, 0.3]
    for b in range(B):
        for r in range(R):
            x, y = int(pose[b, r, 0]), int(pose[b, r, 1])
            occ[b, y - 3:y + 4, x - 3:x + 4] = 0
    walls, clear = field(occ), field(lidar.clearance(occ))
    layer = K.RobotLayer(B, (H, W), FOOTPRINT, 0.05)
    layer.update(pose)
    # more robots than DIRECT_ROBOTS: the robot grid, and jumps by its own clearance
    many = separated_robots(gen, B, 3 * lidar.DIRECT_ROBOTS, H, W, 0.05)
    many[:, :R] = pose
    stamped = K.RobotLayer(B, (H, W), FOOTPRINT, 0.05)
    stamped.update(many)
    jumping = K.RobotLayer(B, (H, W), FOOTPRINT, 0.05, walls=lidar.clearance(occ))
    jumping.update(many)
    assert not stamped.direct and stamped.clear is None and jumping.clear is not None
    for robots, poses, same in ((None, pose, None), (layer, pose, layer),
                                (stamped, many, jumping)):
        plain = np.zeros((B, poses.shape[1], 360), np.float32)
        skipped = np.zeros_like(plain)
        K.scan(walls, poses, plain, 0.05, seeds=[4, 5], robots=robots)
        K.scan(walls, poses, skipped, 0.05, seeds=[4, 5], robots=same, clear=clear)
        np.testing.assert_array_equal(skipped, plain)
        assert np.isfinite(plain).mean() > 0.3
        # every beam jumps: the walls themselves are not needed
        K.scan(None, poses, skipped, 0.05, seeds=[4, 5], robots=same, clear=clear)
        np.testing.assert_array_equal(skipped, plain)
    with pytest.raises(ValueError, match="needs occ"):
        K.scan(None, many, np.zeros((B, many.shape[1], 360), np.float32), 0.05, robots=stamped)
    moved = separated_robots(gen, B, 3 * lidar.DIRECT_ROBOTS, H, W, 0.05)
    for _ in range(2):  # the robots move: the clearance around their old poses is restored
        stamped.update(moved)
        jumping.update(moved)
        plain = np.zeros((B, moved.shape[1], 360), np.float32)
        skipped = np.zeros_like(plain)
        K.scan(walls, moved, plain, 0.05, seeds=[4, 5], robots=stamped)
        K.scan(walls, moved, skipped, 0.05, seeds=[4, 5], robots=jumping, clear=clear)
        np.testing.assert_array_equal(skipped, plain)
        moved = moved.copy()
        moved[..., :2] += gen.uniform(-2, 2, moved[..., :2].shape).astype(np.float32)


def test_scan_in_square_room_sees_walls_at_known_range():
    H = W = 60  # 3 m x 3 m at 5 cm
    occ = np.zeros((1, H, W), np.uint8)
    occ[0, [0, -1], :] = 1
    occ[0, :, [0, -1]] = 1
    pose = np.array([[[30.0, 30.0, 0.0]]], np.float32)  # centre, on a cell corner
    out = np.zeros((1, 1, 360), np.float32)
    K.scan(field(occ), pose, out, 0.05, sigma=0.0)
    # walls' inner faces are 29 cells = 1.45 m away along the axes
    for k in (0, 90, 180, 270):
        assert out[0, 0, k] == pytest.approx(1.45, abs=1e-6)
    assert out[0, 0, 45] == pytest.approx(1.45 * math.sqrt(2), abs=0.06)
    noisy = np.zeros_like(out)
    K.scan(field(occ), pose, noisy, 0.05, sigma=0.01, seeds=[9])
    err = noisy - out
    assert 0.007 < err.std() < 0.013 and abs(err.mean()) < 0.002


def test_scan_infinities_follow_rep117():
    H = W = 200  # 10 m room: most beams see nothing within 3.5 m
    occ = np.zeros((1, H, W), np.uint8)
    occ[0, 100, 101] = 1  # a wall cell right next to robot 1
    pose = np.array([[[100.5, 100.5, 0.0], [10.5, 150.5, 0.0]]], np.float32)
    out = np.zeros((1, 2, 360), np.float32)
    K.scan(field(occ), pose, out, 0.05, sigma=0.0)
    assert np.isneginf(out[0, 0, 0])  # 0.025 m < range_min
    assert np.isposinf(out[0, 0, 180]) and np.isposinf(out[0, 1]).all()


def test_scan_is_independent_of_batch_and_repeatable():
    gen = np.random.default_rng(8)
    occ = random_walls(gen, 4, 50, 50)
    pose = random_poses(gen, 4, 3, 50, 50)
    seeds = np.array([11, 12, 13, 14], np.uint32)
    full = np.zeros((4, 3, 360), np.float32)
    K.scan(field(occ), pose, full, 0.05, seeds=seeds, counter=5)
    again = np.zeros_like(full)
    K.scan(field(occ), pose, again, 0.05, seeds=seeds, counter=5)
    np.testing.assert_array_equal(full, again)
    alone = np.zeros((1, 3, 360), np.float32)
    K.scan(field(occ[2:3]), pose[2:3], alone, 0.05, seeds=seeds[2:3], counter=5)
    np.testing.assert_array_equal(alone[0], full[2])
    other = np.zeros_like(full)
    K.scan(field(occ), pose, other, 0.05, seeds=seeds, counter=6)
    fin = np.isfinite(full) & np.isfinite(other)
    assert (full[fin] != other[fin]).mean() > 0.9  # a new scan draws new noise


def test_rng_twins_agree():
    @ti.kernel
    def draw(out: ti.types.ndarray(dtype=ti.f64, ndim=1), keys: ti.types.ndarray(dtype=ti.u32,
                                                                                   ndim=1)):
        for i in range(out.shape[0]):
            out[i] = rng.normal(rng.key4(keys[i], 3, i, 7))

    keys = np.arange(20000, dtype=np.uint32) * np.uint32(2654435761)
    got = np.zeros(keys.size)
    draw(got, keys)
    expect = rng.normal_np(rng.key4_np(keys, 3, np.arange(keys.size), 7))
    np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-12)
    assert abs(got.mean()) < 0.03 and abs(got.std() - 1) < 0.03


# --- lidar with robots ------------------------------------------------------------

FOOTPRINT = (-0.105, 0.041, -0.105, 0.105)  # Burger navigation footprint, robot frame (m)


def separated_robots(gen, B, R, H, W, res, min_gap_m=0.35):
    pose = np.zeros((B, R, 3), np.float32)
    for b in range(B):
        placed = []
        while len(placed) < R:
            p = (gen.uniform(8, W - 8), gen.uniform(8, H - 8), gen.uniform(-math.pi, math.pi))
            if all(math.hypot(p[0] - q[0], p[1] - q[1]) * res > min_gap_m for q in placed):
                placed.append(p)
        pose[b] = placed
    return pose


@pytest.mark.parametrize("R", [2, 6, 12])
def test_scan_sees_other_robots_like_the_reference(R):
    """Up to DIRECT_ROBOTS a world, beams test the robots directly (and skip free cells);
    beyond, they read the robot grid cell by cell."""
    gen = np.random.default_rng(9)
    B, H, W, res = 3, 50, 60, 0.05
    occ = random_walls(gen, B, H, W, p=0.01)
    pose = separated_robots(gen, B, R, H, W, res)
    for b in range(B):  # keep robots off wall cells
        for r in range(R):
            occ[b, int(pose[b, r, 1]) - 3:int(pose[b, r, 1]) + 4,
                int(pose[b, r, 0]) - 3:int(pose[b, r, 0]) + 4] = 0
    layer = K.RobotLayer(B, (H, W), FOOTPRINT, res, walls=lidar.clearance(occ))
    out = np.zeros((B, R, 360), np.float32)
    clear = field(lidar.clearance(occ))
    for step in range(3):  # robots move between scans: stale stamps must go
        layer.update(pose)
        assert layer.direct == (R <= lidar.DIRECT_ROBOTS)
        K.scan(field(occ), pose, out, res, seeds=[1, 2, 3], counter=step, robots=layer,
               clear=clear)
        expect = ref.scan(occ, pose, 360, res, seeds=[1, 2, 3], counter=step,
                          robot_box=np.asarray(FOOTPRINT) / res)
        np.testing.assert_array_equal(np.isinf(out), np.isinf(expect))
        fin = np.isfinite(expect)
        np.testing.assert_allclose(out[fin], expect[fin], atol=1e-5)
        without = ref.scan(occ, pose, 360, res, seeds=[1, 2, 3], counter=step)
        assert (np.nan_to_num(without, posinf=9) > np.nan_to_num(expect, posinf=9) + 0.05).any()
        pose = pose.copy()
        pose[:, :, 2] += 0.3
        pose[:, :, 0] += gen.uniform(-1, 1, (B, R)).astype(np.float32)


def test_one_robot_sees_the_other_and_not_itself():
    H = W = 100
    occ = np.zeros((1, H, W), np.uint8)
    res = 0.05
    # A at (1.0, 2.5) facing +x; B 1 m ahead, facing A: A's beam 0 meets B's front face
    pose = np.array([[[20.0, 50.0, 0.0], [40.0, 50.0, math.pi]]], np.float32)
    layer = K.RobotLayer(1, (H, W), FOOTPRINT, res)
    layer.update(pose)
    out = np.zeros((1, 2, 360), np.float32)
    K.scan(field(occ), pose, out, res, sigma=0.0, robots=layer)
    assert out[0, 0, 0] == pytest.approx(1.0 - 0.041, abs=1e-5)
    assert out[0, 1, 0] == pytest.approx(1.0 - 0.041, abs=1e-5)
    assert np.isposinf(out[0, 0, 180])  # nothing behind A: its own body is not seen
    moved = pose.copy()
    moved[0, 1, :2] = (20.0, 80.0)  # B drives out of A's line of sight: its old stamp goes
    layer.update(moved)
    K.scan(field(occ), moved, out, res, sigma=0.0, robots=layer)
    assert np.isposinf(out[0, 0, 0])
    assert out[0, 0, 90] == pytest.approx(1.5 - 0.105, abs=1e-5)  # B's side, seen at 90 deg


def test_the_kernels_angle_wrap_equals_numpys():
    import taichi as ti

    from taiphero.core import backend
    from taiphero.core.geometry import wrap_angle
    from taiphero.kernels.angles import wrap

    backend.init()

    @ti.kernel
    def wrap_all(a: ti.types.ndarray(dtype=ti.f64, ndim=1),
                 out: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in a:
            out[i] = wrap(a[i])

    a = np.concatenate([np.linspace(-40.0, 40.0, 20001), np.pi * np.arange(-9, 10),
                        [0.0, -np.pi, np.pi, 1e-12, -1e-12]])
    out = np.empty_like(a)
    wrap_all(a, out)
    ref = wrap_angle(a)
    # the same angle (exactly at +-pi either end may come out), in [-pi, pi]
    assert np.abs(np.angle(np.exp(1j * (out - ref)))).max() < 1e-12
    assert ((out >= -np.pi) & (out <= np.pi)).all()
    inside = np.abs(np.abs(ref) - np.pi) > 1e-9
    np.testing.assert_allclose(out[inside], ref[inside], rtol=0, atol=1e-12)
