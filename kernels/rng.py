"""Counter-based random numbers: a pure hash of (seed, counters), no state.

A value depends only on its key, never on thread scheduling or batch size, so a
run is bit-identical on the CPU backend whatever the number of threads or worlds.
The hash is Chris Wellons' "lowbias32" integer mixer; each Taichi function has
a numpy twin so references and tests draw the very same numbers.
"""

import numpy as np
import taichi as ti

_M1 = 0x7FEB352D
_M2 = 0x846CA68B


@ti.func
def mix32(x):
    x = ti.cast(x, ti.u32)
    x ^= x >> 16
    x *= ti.u32(_M1)
    x ^= x >> 15
    x *= ti.u32(_M2)
    x ^= x >> 16
    return x


@ti.func
def key3(seed, a, b):
    """The part of key4(seed, a, b, c) that does not depend on c: a loop over c takes
    it once (the compiler does not hoist it, since the loop's stores might, for it,
    change the arrays it is read from)."""
    h = mix32(ti.cast(seed, ti.u32))
    h = mix32(h ^ ti.cast(a, ti.u32))
    return mix32(h ^ ti.cast(b, ti.u32))


@ti.func
def key_at(prefix, c):
    """key4(seed, a, b, c) from key3(seed, a, b)."""
    return mix32(prefix ^ ti.cast(c, ti.u32))


@ti.func
def key4(seed, a, b, c):
    """One 32-bit key from a seed and three counters (e.g. step, world, robot*beams+beam)."""
    return key_at(key3(seed, a, b), c)


@ti.func
def uniform01(h):
    """A uniform float64 in (0, 1] from 32 hash bits (never 0, so log() is safe)."""
    return (ti.cast(h, ti.f64) + 1.0) * (1.0 / 4294967296.0)


@ti.func
def normal(key):
    """A standard normal (Box-Muller) from one key."""
    u1 = uniform01(mix32(key ^ ti.u32(0x9E3779B9)))
    u2 = uniform01(mix32(key ^ ti.u32(0x85EBCA6B)))
    return ti.sqrt(-2.0 * ti.log(u1)) * ti.cos(ti.f64(2.0 * np.pi) * u2)


# numpy twins -------------------------------------------------------------------


def mix32_np(x):
    x = np.asarray(x, dtype=np.uint32).copy()
    x ^= x >> np.uint32(16)
    x *= np.uint32(_M1)
    x ^= x >> np.uint32(15)
    x *= np.uint32(_M2)
    x ^= x >> np.uint32(16)
    return x


def key4_np(seed, a, b, c):
    u = np.uint32
    h = mix32_np(np.asarray(seed).astype(u))
    h = mix32_np(h ^ np.asarray(a).astype(u))
    h = mix32_np(h ^ np.asarray(b).astype(u))
    return mix32_np(h ^ np.asarray(c).astype(u))


def uniform01_np(h):
    return (np.asarray(h, dtype=np.float64) + 1.0) * (1.0 / 4294967296.0)


def normal_np(key):
    key = np.asarray(key, dtype=np.uint32)
    u1 = uniform01_np(mix32_np(key ^ np.uint32(0x9E3779B9)))
    u2 = uniform01_np(mix32_np(key ^ np.uint32(0x85EBCA6B)))
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def world_seeds(n_worlds: int, seeds=None) -> np.ndarray:
    """uint32 (n_worlds,) seeds: zeros by default, else the given ones (masked to 32 bits)."""
    if seeds is None:
        return np.zeros(n_worlds, np.uint32)
    seeds = np.asarray(seeds, dtype=np.uint64) & np.uint64(0xFFFFFFFF)
    if seeds.shape != (n_worlds,):
        raise ValueError(f"need one seed per world: shape ({n_worlds},), not {seeds.shape}")
    return seeds.astype(np.uint32)
