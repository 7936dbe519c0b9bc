"""Taichi fields that a process reuses from one simulation to the next.

A kernel that takes a field as a `ti.template()` is compiled for that field (Taichi
keys the instance on the field's address), and Taichi never frees a field. So every
new simulation in a process used to compile its template kernels anew (about 20 s
on a 2-core machine for a ForagingSim, whatever its length: 19 of the first 21 s of
a 2-world scenario one) and kept the old fields' memory. Here a field is handed to an
owner (an object: an AMCL, a PheromoneMaps, ...) and comes back when the owner is
garbage collected; the next request of the same kind and shape gets it, zeroed, so
it is exactly a fresh field, and the kernels compiled for it run at once.

Never keep a field beyond its owner's life: once the owner is gone, the field may
belong to another simulation.
"""

from __future__ import annotations

import gc
import weakref
from collections import defaultdict

import taichi as ti

_free: dict[tuple, list] = defaultdict(list)  # fields whose owner is gone, by kind
_out = 0  # fields handed out whose owner lives (as far as Python has collected)


def field(owner, dtype, shape) -> ti.Field:
    """A zeroed `ti.field(dtype, shape)` that returns to the pool when owner dies."""
    return _take(owner, dtype, shape, lambda s: ti.field(dtype, s))


def struct_field(owner, members: dict, shape) -> ti.Field:
    """A zeroed `ti.Struct.field(members, shape=shape)`, as `field`."""
    return _take(owner, tuple(members.items()), shape,
                 lambda s: ti.Struct.field(members, shape=s))


def reclaim() -> None:
    """Collect dead owners (simulations hold reference cycles, so they wait for the
    cycle collector) so that their fields can be reused: once at the start of a
    simulation (DriveSim's, before any part of it asks for fields), as a collection
    takes about 60 ms in a process holding one."""
    if _out:
        gc.collect()


def _take(owner, kind, shape, make):
    global _out
    shape = tuple(int(s) for s in shape)
    key = (kind, shape)
    free = _free[key]
    if free:
        f = free.pop()
        f.fill(0)
    else:
        f = make(shape)
    _out += 1
    weakref.finalize(owner, _give_back, key, f)
    return f


def _give_back(key, f) -> None:
    global _out
    _out -= 1
    _free[key].append(f)
