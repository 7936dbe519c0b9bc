"""amcl: the filter's kernels against numpy, and tracking on real drives."""

import math

import numpy as np
import pytest
import taichi as ti

from taiphero.core import backend
from taiphero.core.config import LocalizationConfig, load_scenario
from taiphero.core.maps import load_ros_map, mark_outside_unknown, rasterize_walls
from taiphero.engine.drive import DriveSim
from taiphero.engine.goals import random_goals
from taiphero.kernels import amcl as K
from taiphero.kernels import reference as ref
from taiphero.robot.amcl import (
    AMCL,
    beam_ends,
    beam_likelihood,
    compose_correction,
    likelihood_field,
    odometry_delta,
)
from taiphero.robot.move_base import Status
from taiphero.world import starts
from taiphero.world.arena import scenario_map


@pytest.fixture(scope="module", autouse=True)
def _taichi():
    backend.init("cpu")


@pytest.fixture(scope="module")
def one():
    return scenario_map(load_scenario("one"))


def test_odometry_delta_and_correction_invert_each_other():
    gen = np.random.default_rng(0)
    old = np.column_stack([gen.uniform(0, 5, 50), gen.uniform(0, 5, 50), gen.uniform(-3, 3, 50)])
    new = old + np.column_stack([gen.normal(0, 0.2, 50), gen.normal(0, 0.2, 50),
                                 gen.normal(0, 0.3, 50)])
    d = odometry_delta(old, new)
    # replaying rot1, trans, rot2 from the old pose lands on the new one
    th = old[:, 2] + d[:, 0]
    np.testing.assert_allclose(old[:, 0] + d[:, 1] * np.cos(th), new[:, 0], atol=1e-9)
    np.testing.assert_allclose(old[:, 1] + d[:, 1] * np.sin(th), new[:, 1], atol=1e-9)
    np.testing.assert_allclose(np.cos(th + d[:, 2]), np.cos(new[:, 2]), atol=1e-9)
    assert (d[:, 3] <= math.pi / 2 + 1e-12).all() and (d[:, 4] >= 0).all()
    # with no correction the estimate is odometry itself; a shifted estimate moves rigidly
    np.testing.assert_allclose(compose_correction(old, old, new)[:, :2], new[:, :2], atol=1e-9)
    est = old + np.array([1.0, -2.0, 0.0])
    np.testing.assert_allclose(compose_correction(est, old, new)[:, :2],
                               new[:, :2] + [1.0, -2.0], atol=1e-9)


def test_initial_cloud_and_exact_motion(one):
    exact = LocalizationConfig(min_particles=4000, max_particles=4000, odom_alpha1=0,
                               odom_alpha2=0, odom_alpha3=0, odom_alpha4=0)
    a = AMCL([one], 2, 360, 3.5, exact, seeds=[3])
    init = np.array([[[2.0, 2.0, 0.5], [4.0, 1.5, -2.0]]])
    a.reset(init, init)
    cloud = a.particles.to_numpy()[0]
    np.testing.assert_allclose(cloud.mean(axis=1)[:, :2], init[0, :, :2], atol=0.03)
    np.testing.assert_allclose(cloud.std(axis=1), [[0.5, 0.5, math.pi / 12]] * 2, rtol=0.05)
    delta = np.zeros((1, 2, 5))
    delta[0, 0] = (0.3, 0.2, -0.1, 0.3, 0.1)
    before = a.particles.to_numpy()
    K.motion(a.particles, a.count, delta, np.array([[0, 0]], np.int32), a._alphas, a.seeds,
             np.full((1, 2), 9, np.uint32))
    after = a.particles.to_numpy()
    th = before[0, 0, :, 2].astype(np.float64)
    np.testing.assert_allclose(after[0, 0, :, 0], before[0, 0, :, 0] + 0.2 * np.cos(th + 0.3),
                               atol=1e-5)
    np.testing.assert_allclose(after[0, 0, :, 1], before[0, 0, :, 1] + 0.2 * np.sin(th + 0.3),
                               atol=1e-5)
    np.testing.assert_array_equal(after[0, 1], before[0, 1])  # inactive robot untouched


def test_motion_noise_follows_the_diff_model(one):
    a = AMCL([one], 1, 360, 3.5, LocalizationConfig(max_particles=20000), seeds=[4])
    a.reset(np.array([[[3.0, 2.0, 0.0]]]), np.zeros((1, 1, 3)))
    start = a.particles.to_numpy()[0, 0].astype(np.float64)
    K.motion(a.particles, a.count, np.array([[[0.0, 0.5, 0.0, 0.0, 0.0]]]),
             np.zeros((1, 2), np.int32), a._alphas, a.seeds, np.full((1, 1), 5, np.uint32))
    moved = a.particles.to_numpy()[0, 0].astype(np.float64)
    step = np.hypot(moved[:, 0] - start[:, 0], moved[:, 1] - start[:, 1])
    # trans_hat = 0.5 - N(0, sqrt(alpha3) 0.5): mean 0.5, spread 0.158
    assert step.mean() == pytest.approx(0.5, abs=0.01)
    assert np.std(step) == pytest.approx(math.sqrt(0.1) * 0.5, rel=0.05)


def test_weigh_matches_reference(one):
    gen = np.random.default_rng(5)
    a = AMCL([one], 2, 360, 3.5, LocalizationConfig(min_particles=64, max_particles=64), seeds=[6])
    # the second cloud around the grid's corner: many beams end off the grid
    x0, y0 = one.frame.origin[:2]
    a.reset(np.array([[[2.0, 2.0, 0.3], [x0, y0, 2.0]]]), np.zeros((1, 2, 3)))
    ranges = gen.uniform(0.05, 4.0, (1, 2, 360)).astype(np.float32)
    ranges[0, :, ::7] = np.inf
    ranges[0, :, ::11] = -np.inf
    # the second cloud ends mid-way through a group of the kernel's lanes
    a.count[0, 1] = 64 - K.LANES - 1
    parts, w0 = a.particles.to_numpy(), a.weights.to_numpy()
    ends, counts = beam_ends(ranges[0], a._dirs, a._step, a.range_max, a._frame[3])
    K.weigh(a.particles, a.count, a.weights, a.lik_index, a.lik_values, ends, counts,
            np.array([[0, 0], [0, 1]], np.int32), a._frame, a._lik_outside,
            a.grid_width)
    expect = ref.amcl_weigh(parts, w0, a.likelihood(), ranges, a._dirs, a._frame, a._step,
                            a.range_max, a._lik_outside)
    got = a.weights.to_numpy()
    n = a.count[0, 1]
    np.testing.assert_allclose(got[0, 0], expect[0, 0], rtol=1e-9)
    np.testing.assert_allclose(got[0, 1, :n], expect[0, 1, :n], rtol=1e-9)
    np.testing.assert_array_equal(got[0, 1, n:], w0[0, 1, n:])  # past the cloud: untouched


def test_likelihood_table_holds_every_cell(one):
    """The index grid and its values give back each cell's pz^3 exactly, in the
    smallest index type that holds the distinct values."""
    from taiphero.robot.amcl import likelihood_table

    gen = np.random.default_rng(3)
    for distinct, dtype in ((7, np.uint8), (256, np.uint8), (257, np.uint16)):
        lik = gen.permutation(np.arange(distinct, dtype=np.float32) / 7.0)
        lik = np.concatenate([lik, gen.choice(lik, 100)]).reshape(1, -1, 1)
        values, index = likelihood_table(lik)
        assert index.dtype == dtype and len(values) == distinct
        np.testing.assert_array_equal(values[index], lik)
    a = AMCL([one], 1, 360, 3.5, LocalizationConfig())
    assert a.lik_index.dtype == ti.u8  # 141 distances in the room


def test_weigh_reads_a_lost_particle_as_off_the_grid(one):
    """A particle whose pose is not finite scores every beam as off the grid (the
    kernel picks the lookup without a branch, so it must never index with it)."""
    a = AMCL([one], 1, 360, 3.5, LocalizationConfig(min_particles=8, max_particles=8), seeds=[2])
    a.reset(np.array([[[2.0, 2.0, 0.3]]]), np.zeros((1, 1, 3)))
    parts = a.particles.to_numpy()
    parts[0, 0, 0] = (np.nan, 2.0, 0.3)
    parts[0, 0, 1] = (2.0, np.inf, 0.3)
    a.particles.from_numpy(parts)
    w0 = a.weights.to_numpy()
    ranges = np.full((1, 360), 1.0, np.float32)
    ends, counts = beam_ends(ranges, a._dirs, a._step, a.range_max, a._frame[3])
    K.weigh(a.particles, a.count, a.weights, a.lik_index, a.lik_values, ends, counts,
            np.zeros((1, 2), np.int32), a._frame, a._lik_outside,
            a.grid_width)
    got = a.weights.to_numpy()[0, 0]
    expect = w0[0, 0, 0] * (1.0 + counts[0] * a._lik_outside)
    assert got[0] == pytest.approx(expect, rel=1e-12)
    assert got[1] == pytest.approx(expect, rel=1e-12)
    assert np.all(got[2:] > expect)  # on the grid, next to walls: more likely


def test_beam_likelihood_is_amcls_pz_cubed(one):
    """ROS amcl's likelihood field model (amcl_laser.cpp) with turtlebot3_navigation's
    amcl.launch (laser_z_hit 0.5, laser_z_rand 0.5, laser_sigma_hit 0.2, laser_max_range
    3.5): a beam ending d m from the nearest obstacle has
    pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand / range_max and adds pz^3 to the
    particle's weight. By hand, with z_rand / range_max = 0.5 / 3.5 = 1/7:
      d = 0:    pz = 0.5 + 1/7 = 9/14;                        pz^3 = 729/2744
      d = 0.05: exp(-0.0025 / 0.08) = exp(-0.03125) = 0.969233234476,
                pz = 0.484616617238 + 0.142857142857 = 0.627473760095; pz^3 = 0.247051051792
      d = 0.2:  exp(-0.5) = 0.606530659713, pz = 0.446122472713;   pz^3 = 0.088789641418
      d = 0.4:  exp(-2) = 0.135335283237, pz = 0.210524784475;     pz^3 = 0.009330602632
      d = 2.0:  exp(-50) = 2e-22, pz = 1/7;                        pz^3 = 1/343
    """
    from taiphero.core.config import LidarConfig

    p = LocalizationConfig()
    # the defaults are turtlebot3_navigation's
    assert (p.z_hit, p.z_rand, p.sigma_hit, p.likelihood_max_dist) == (0.5, 0.5, 0.2, 2.0)
    assert LidarConfig().range_max == 3.5
    d = np.array([0.0, 0.05, 0.2, 0.4, 2.0])
    by_hand = np.array([729 / 2744, 0.247051051792, 0.088789641418, 0.009330602632, 1 / 343])
    np.testing.assert_allclose(beam_likelihood(d, p, 3.5), by_hand, rtol=1e-10)
    # the range enters only through z_rand / range_max: at d = 0 with a 7 m range,
    # pz = 0.5 + 0.5 / 7 = 4/7
    assert float(beam_likelihood(0.0, p, 7.0)) == pytest.approx((4 / 7) ** 3, rel=1e-12)
    # amcl's field on scenario one's map: pz^3 of each cell's distance to a wall face
    a = AMCL([one], 1, 360, 3.5, p)
    lik = a.likelihood()[0].astype(np.float64)
    field = likelihood_field(one, p.likelihood_max_dist)
    np.testing.assert_allclose(lik, beam_likelihood(field, p, 3.5), rtol=1e-6)
    face, far = field == 0, field >= p.likelihood_max_dist
    assert face.any() and far.any()  # wall faces, and the room's middle 2.3 m from walls
    np.testing.assert_allclose(lik[face], 729 / 2744, rtol=1e-6)
    np.testing.assert_allclose(lik[far], 1 / 343, rtol=1e-6)
    order = np.argsort(field, axis=None, kind="stable")
    assert (np.diff(lik.ravel()[order]) <= 1e-7).all()  # farther from a wall, less likely


def test_likelihood_field_measures_to_wall_faces(one):
    d = likelihood_field(one, 2.0)
    occ, free = one.occupied_mask(), one.free_mask()
    assert d.max() <= 2.0 and (d[free] > 0).all()
    # the bottom wall is two cells thick: its face row is 0, the row behind it is not
    col = one.data.shape[1] // 2
    rows = np.flatnonzero(occ[:, col])
    assert d[rows[rows < 10].max(), col] == 0 and d[rows[rows < 10].min(), col] > 0


def _resample(a, clouds, weights, counter=7):
    """Load clouds (R, n, 3) with weights (R, n) into AMCL a's first world, run
    resample_kld over every robot; returns (counts, particles, estimates)."""
    R, n = weights.shape
    pts = np.zeros((1, R, a.p.max_particles, 3), np.float32)
    pts[0, :, :n] = clouds
    w = np.zeros((1, R, a.p.max_particles))
    w[0, :, :n] = weights
    a.particles.from_numpy(pts)
    a.weights.from_numpy(w)
    a.count[:] = n
    rows = np.array([[0, r] for r in range(R)], np.int32)
    est = np.zeros((R, 3))
    K.resample_kld(a.particles, a._spare, a.weights, a._cum, a._bins, a.count, rows, a.seeds,
                   np.full((1, R), counter, np.uint32), a.p.min_particles, a.p.kld_err,
                   a.p.kld_z, est)
    return a.count[0].copy(), a.particles.to_numpy()[0], est


def test_kld_resampling_matches_the_reference(one):
    """resample_kld against a plain transcription of amcl's pf_update_resample and
    pf_cluster_stats: the same particles drawn, the same count, the same estimate,
    for clouds tight and spread, one mode and several, and one whose weights vanished."""
    gen = np.random.default_rng(8)
    a = AMCL([one], 5, 360, 3.5, LocalizationConfig(min_particles=100, max_particles=1500),
             seeds=[11])
    n = 800
    clouds = np.zeros((5, n, 3), np.float32)
    clouds[0] = np.column_stack([gen.normal(2, 0.03, n), gen.normal(2, 0.03, n),
                                 gen.normal(0.5, 0.02, n)])  # converged, near one bin
    clouds[1] = np.column_stack([gen.normal(3, 0.5, n), gen.normal(2, 0.5, n),
                                 gen.normal(3.1, 0.26, n)])  # amcl's initial spread, at +-pi
    two = gen.random(n) < 0.6  # two modes 3 m apart
    clouds[2] = np.column_stack([np.where(two, 1.0, 4.0) + gen.normal(0, 0.05, n),
                                 gen.normal(2, 0.05, n), gen.normal(0, 0.05, n)])
    clouds[3] = np.column_stack([gen.uniform(0, 7, n), gen.uniform(0, 4.6, n),
                                 gen.uniform(-np.pi, np.pi, n)])  # lost
    clouds[4] = clouds[1]
    weights = gen.random((5, n)) ** 4
    weights[4] = 0.0  # all vanished: drawn uniformly
    counts, parts, est = _resample(a, clouds, weights)
    for r in range(5):
        cloud, e = ref.amcl_resample_kld(clouds[r], weights[r], 11, 7, r, 100, 1500, 0.02, 0.99)
        assert counts[r] == len(cloud)
        np.testing.assert_array_equal(parts[r, :counts[r]], cloud)
        np.testing.assert_allclose(est[r], e, atol=1e-9)
    assert counts[3] == 1500 and counts[1] > counts[2] >= 100  # spread clouds keep more
    np.testing.assert_allclose(a.weights.to_numpy()[0, 0, :counts[0]], 1.0 / counts[0])


def test_kld_limits_and_the_heaviest_cluster(one):
    """The KLD bound by hand, and the estimate taken from the heaviest cluster.

    amcl's pf_resample_limit for k bins, err 0.02, z 0.99:
    n = ceil((k - 1) / (2 err) x^3), x = 1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z.
    k = 2: x = 1 - 0.222222 + 0.471405 * 0.99 = 1.244468, x^3 = 1.927331, n = ceil(48.18) = 49,
    so a cloud of two points 3 m apart is resampled to 50 particles (amcl stops once it
    holds more than the bound). k = 1 returns max_particles: amcl's own rule.
    """
    a = AMCL([one], 3, 360, 3.5, LocalizationConfig(min_particles=1, max_particles=2000),
             seeds=[2])
    clouds = np.zeros((3, 10, 3), np.float32)
    clouds[0, :7] = (1.0, 2.0, 0.1)  # 70 % of the weight here ...
    clouds[0, 7:] = (4.0, 2.0, 0.1)  # ... 30 % 3 m away
    clouds[1] = (2.2, 2.2, 0.05)  # a single point: one bin
    clouds[2] = clouds[0]
    weights = np.ones((3, 10))
    weights[2, :7] = 0.1  # now 3 m away holds the most weight
    counts, parts, est = _resample(a, clouds, weights)
    assert counts[0] == 50 and counts[1] == 2000
    # the weighted mean would be 1.9 m, inside no mode; amcl reports the heavier one
    np.testing.assert_allclose(est[0], (1.0, 2.0, 0.1), atol=1e-6)
    np.testing.assert_allclose(est[2], (4.0, 2.0, 0.1), atol=1e-6)
    assert (parts[0, :50, 0] == 1.0).sum() > (parts[0, :50, 0] == 4.0).sum()


def test_clusters_join_across_the_heading_wrap_and_against_the_offsets_looked_at(one):
    """The clusters are joined whichever of a neighbouring pair of bins looks: resample_kld
    looks at the 13 neighbours with offsets after (0, 0, 0) (in x, then y, then heading)
    and leaves the other 13 to those bins. Robot 0: two groups in the bins of headings
    +177.6 and -177.6 degrees at one place (heading bins 17 and -18, joined only across
    +-pi) hold 60 % of the weight, a third group 3 m away 40 %. Robot 1: a diagonal chain
    of five bins toward -x, +y (each the next one's neighbour at (-1, +1, 0)) holds 60 %,
    a lone group 40 %. Both estimates are the joined clusters', as the reference's."""
    a = AMCL([one], 2, 360, 3.5, LocalizationConfig(min_particles=200, max_particles=2000),
             seeds=[5])
    n = 100
    clouds = np.zeros((2, n, 3), np.float32)
    weights = np.zeros((2, n))
    clouds[0, :30] = (2.2, 2.2, 3.10)
    clouds[0, 30:60] = (2.2, 2.2, -3.10)
    clouds[0, 60:] = (5.2, 3.2, 0.0)
    weights[0] = 1.0
    for i in range(5):  # 12 % each
        clouds[1, 12 * i:12 * (i + 1)] = (3.2 - 0.5 * i, 1.2 + 0.5 * i, 0.3)
    clouds[1, 60:] = (6.2, 4.2, 0.3)
    weights[1] = 1.0
    counts, _, est = _resample(a, clouds, weights)
    assert est[0, 0] == pytest.approx(2.2, abs=1e-6) and est[0, 1] == pytest.approx(2.2, abs=1e-6)
    assert abs(est[0, 2]) > 3.0  # the circular mean of +-3.10 lies near pi
    assert est[1, 0] == pytest.approx(2.2, abs=0.25) and est[1, 1] == pytest.approx(2.2, abs=0.25)
    for r in range(2):
        cloud, e = ref.amcl_resample_kld(clouds[r], weights[r], 5, 7, r, 200, 2000, 0.02, 0.99)
        assert counts[r] == len(cloud)
        np.testing.assert_allclose(est[r], e, atol=1e-9)


def drive_errors(m, home, duration_s, seed, localization="amcl", initial=None):
    """(errors sampled at 1 Hz, sim) of one robot driving to random goals."""
    start = starts.grid_start_poses(m, 1, home)
    sim = DriveSim(m, start, seed=seed, localization=localization)
    if initial is not None:
        sim.amcl.p = LocalizationConfig(init_sigma_xy=0.05, init_sigma_theta=0.05)
        sim.amcl.reset(np.asarray(initial, np.float64)[None, None], sim.odometry_poses())
    goals = random_goals(m, tuple(start[0, :2]), 400, seed)
    errors, k = [], 0
    while sim.t < duration_s:
        if sim.navs[0][0].status is not Status.ACTIVE:
            sim.navs[0][0].set_goal(*goals[k], sim.t, timeout_s=60)
            k += 1
        sim.step()
        if sim.steps % 10 == 0:
            p = sim.physics.poses()[0]
            errors.append(float(np.hypot(*(p[0, :2] - sim.estimates(p)[0, :2]))))
    return np.array(errors), sim


@pytest.mark.slow
@pytest.mark.parametrize("name", ["one", "two"])
def test_amcl_tracks_a_600_s_drive_in_builtin_arenas(name):
    sc = load_scenario(name)
    err, sim = drive_errors(scenario_map(sc), (sc.home.x, sc.home.y), 600, seed=1)
    assert np.median(err) < 0.05 and np.percentile(err, 95) < 0.15, (
        np.median(err), np.percentile(err, 95))
    assert sim.amcl.updates.min() > 300  # it filtered all along, not once


@pytest.mark.slow
def test_amcl_tracks_a_600_s_drive_in_turtlebot3_world(shared_maps_dir):
    m = load_ros_map(shared_maps_dir / "turtlebot3_world.yaml")
    err, _ = drive_errors(m, (-2.0, -0.5), 600, seed=1)
    assert np.median(err) < 0.05 and np.percentile(err, 95) < 0.15, (
        np.median(err), np.percentile(err, 95))


@pytest.mark.slow
def test_odometry_alone_drifts_more_than_amcl(one):
    amcl, _ = drive_errors(one, (0.6, 0.6), 240, seed=2)
    odom, _ = drive_errors(one, (0.6, 0.6), 240, seed=2, localization="odometry")
    assert np.median(odom) > 3 * np.median(amcl)
    assert odom[-30:].mean() > 0.2 > amcl[-30:].mean()


@pytest.mark.slow
def test_a_wrong_initial_pose_in_the_asymmetric_arena_is_corrected(one):
    # told it starts 1.2 m from where it is: the estimate starts wrong, then the laser
    # pulls the cloud back (scenario one has no symmetry to lock onto)
    err, _ = drive_errors(one, (0.6, 0.6), 120, seed=3, initial=(1.8, 1.0, 0.0))
    assert err[:5].min() > 1.0
    assert np.median(err[-30:]) < 0.1


@pytest.mark.slow
def test_a_symmetric_arena_locks_amcl_onto_the_mirror_pose():
    """The thesis's failure: in a symmetric arena amcl can converge to the wrong place.

    The robot stands in the lower left of a plain 6 m x 4 m room, amcl is told it
    stands at the point symmetric to it (upper right, facing the other way), where
    every scan looks the same: it stays there, and only ground truth shows it."""
    room = rasterize_walls([[0, 0, 6, 0], [6, 0, 6, 4], [6, 4, 0, 4], [0, 4, 0, 0]])
    room = mark_outside_unknown(room, 3.0, 2.0)
    err, sim = drive_errors(room, (1.5, 1.0), 60, seed=4, initial=(4.5, 3.0, math.pi))
    p = sim.physics.poses()[0][0]
    est = sim.estimates(sim.physics.poses()[0])[0]
    mirror = (6.0 - p[0], 4.0 - p[1])
    assert np.median(err) > 2.0  # wrong by metres all along ...
    assert math.hypot(est[0] - mirror[0], est[1] - mirror[1]) < 0.2  # ... at the mirror image


@pytest.mark.slow
def test_same_seed_same_estimates(one):
    a, _ = drive_errors(one, (0.6, 0.6), 40, seed=7)
    b, _ = drive_errors(one, (0.6, 0.6), 40, seed=7)
    np.testing.assert_array_equal(a, b)


def test_the_memory_estimate_is_the_filters_fields(one):
    """bytes_per_robot (the swarm's memory check) against the fields AMCL allocates."""
    from taiphero.robot.amcl import bytes_per_robot

    a = AMCL([one], 2, 360, 3.5, LocalizationConfig(min_particles=10, max_particles=300))
    size = {ti.f32: 4, ti.f64: 8, ti.i32: 4, ti.u32: 4, ti.i64: 8}
    fields = [a.particles, a._spare, a.weights, a._cum,
              *(getattr(a._bins, k) for k in a._bins.keys)]
    total = sum(int(np.prod(f.shape)) * size[f.dtype] for f in fields)
    assert total == 2 * bytes_per_robot(300)
