"""The fast kernel launch (taiphero.kernels.launch): the same results as Taichi's own
call for every kind of argument it sets, Taichi's call for anything else, one cached
launch per signature, and a simulation's step launching every kernel the fast way."""

import sys
import tomllib

import numpy as np
import pytest
import taichi as ti

from taiphero.core import backend
from taiphero.kernels import launch
from tests.test_sim import SMALL


def _body(out: ti.types.ndarray(dtype=ti.f64, ndim=2), a: ti.types.ndarray(ndim=2),
          idx: ti.types.ndarray(dtype=ti.i32, ndim=1), f: ti.template(),
          scale: ti.f64, shift: ti.i32, mask: ti.u32):
    for i, j in ti.ndrange(out.shape[0], out.shape[1]):
        k = idx[i]
        out[i, j] = scale * ti.cast(a[i, j], ti.f64) + ti.cast(shift, ti.f64) \
            + ti.cast(f[k], ti.f64) + ti.cast(ti.u32(j) & mask, ti.f64)


def _setup(seed: int):
    """The same kernel twice (Taichi's own and the fast one), a random generator and a
    field of random values for the kernel's template argument."""
    backend.init()
    rng = np.random.default_rng(seed)
    f = ti.field(ti.f32, shape=4)
    f.from_numpy(rng.normal(size=4).astype(np.float32))
    return ti.kernel(_body), launch.kernel(_body), rng, f


def _args(rng, dtype=np.float32, order="C"):
    a = np.asarray(rng.normal(size=(5, 7)).astype(dtype), order=order)
    idx = rng.integers(0, 4, size=5).astype(np.int32)
    return a, idx, float(rng.normal()), int(rng.integers(-9, 9)), int(rng.integers(0, 8))


def test_the_fast_launch_gives_taichis_results_for_arrays_fields_and_scalars():
    plain, fast, rng, f = _setup(3)
    for _ in range(4):
        a, idx, scale, shift, mask = _args(rng)
        want, got = np.zeros((5, 7)), np.full((5, 7), np.nan)
        plain(want, a, idx, f, scale, shift, mask)
        fast(got, a, idx, f, scale, shift, mask)
        assert np.array_equal(want, got)
    assert len(fast.fast_cache) == 1 and fast.taichi_calls == 1  # only the first call


def test_each_signature_gets_its_own_launch_and_the_rest_goes_through_taichi():
    plain, fast, rng, f = _setup(5)
    g = ti.field(ti.f32, shape=4)
    g.fill(-2.0)
    for field_, dtype, order in [(f, np.float32, "C"), (f, np.float64, "C"),
                                 (g, np.float64, "C"), (f, np.float32, "F"),
                                 (g, np.float64, "C"), (f, np.float32, "F")]:
        a, idx, scale, shift, mask = _args(rng, dtype, order)
        want, got = np.zeros((5, 7)), np.full((5, 7), np.nan)
        plain(want, a, idx, field_, scale, shift, mask)
        fast(got, a, idx, field_, scale, shift, mask)
        assert np.array_equal(want, got), (dtype, order)
    # f32 and f64 arrays, and another field: three launches; the F-ordered array goes
    # through Taichi's call (it copies the array) each time
    assert len(fast.fast_cache) == 3
    assert fast.taichi_calls == 5


def test_a_scalar_of_the_wrong_type_is_refused_on_the_fast_path_too():
    _, fast, rng, f = _setup(9)
    a, idx, scale, shift, mask = _args(rng)
    out = np.zeros((5, 7))
    fast(out, a, idx, f, scale, shift, mask)  # the signature's first, Taichi's call
    for bad in [(out, a, idx, f, "1.5", shift, mask), (out, a, idx, f, scale, 2.5, mask)]:
        with pytest.raises(TypeError):
            fast(*bad)


def test_a_taichi_ndarray_argument_is_set_directly():
    plain, fast, rng, f = _setup(7)
    a, idx, scale, shift, mask = _args(rng)
    nd = ti.ndarray(ti.f32, (5, 7))
    nd.from_numpy(a)
    want, got = np.zeros((5, 7)), np.full((5, 7), np.nan)
    for _ in range(2):
        plain(want, nd, idx, f, scale, shift, mask)
        fast(got, nd, idx, f, scale, shift, mask)
    assert np.array_equal(want, got)
    assert fast.taichi_calls == 1


def test_a_simulation_step_launches_every_kernel_the_fast_way():
    from taiphero.core.config import from_dict
    from taiphero.foraging.sim import ForagingSim

    sim = ForagingSim(from_dict(tomllib.loads(SMALL), "small.toml"), seeds=[1, 2])
    sim.run(20.0)
    kernels = [k for m in list(sys.modules.values()) if m and m.__name__.startswith(
        "taiphero.kernels.") for k in vars(m).values() if hasattr(k, "fast_cache")
        and isinstance(k.fast_cache, dict)]
    before = {k: (k.taichi_calls, len(k.fast_cache)) for k in kernels}
    sim.run(60.0)  # the robots find the resource, lay, merge and follow
    # Taichi's own call only for a signature's first launch, which it then caches
    slow = {k.__name__: k.taichi_calls - before[k][0] for k in kernels
            if k.taichi_calls - before[k][0] != len(k.fast_cache) - before[k][1]}
    assert slow == {}
    assert sum(len(k.fast_cache) for k in kernels) >= 12
