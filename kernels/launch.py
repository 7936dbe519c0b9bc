"""Kernel launches without Taichi's per-call Python work, for the kernels of every step.

A Taichi kernel call spends 100-400 us in Python before its machine code runs (each
argument's type features for the template key, the field-tree checks over every field
ever made, one ctypes object per numpy array): 120-136 us for six numpy arrays and four
scalars, against 35-37 us here. `fast(kernel)` keeps, per argument signature (the
fields and Taichi ndarrays by identity, the dtype and ndim of each numpy array), the
compiled kernel that Taichi's own first call made, and launches it again with the
arguments set directly. The machine code and its arguments are Taichi's own, so the
results are the same bytes.

Anything else (struct or matrix arguments, numpy arrays that are not C-ordered, a
kernel that prints or returns, one called under Taichi's autodiff) goes through
Taichi's own call; `taichi_calls` counts those calls.
"""

from __future__ import annotations

import functools

import numpy as np
import taichi as ti
from taichi.lang import impl
from taichi.lang._ndarray import ScalarNdarray
from taichi.lang.util import cook_dtype
from taichi.types import ndarray_type, primitive_types
from taichi.types.annotations import template
from taichi.types.utils import is_signed

_FLOAT, _INT, _UINT, _ARRAY, _TEMPLATE = range(5)


def _kinds(primal) -> list[int] | None:
    """Each argument's kind, or None when the kernel has one the fast path does not set."""
    kinds = []
    for arg in primal.arguments:
        ann = arg.annotation
        if isinstance(ann, template):
            kinds.append(_TEMPLATE)
        elif isinstance(ann, ndarray_type.NdarrayType):
            if ann.dtype is not None and id(ann.dtype) not in primitive_types.type_ids:
                return None  # a vector or matrix element: Taichi strips its dims
            kinds.append(_ARRAY)
        elif id(ann) in primitive_types.real_type_ids:
            kinds.append(_FLOAT)
        elif id(ann) in primitive_types.integer_type_ids:
            kinds.append(_INT if is_signed(cook_dtype(ann)) else _UINT)
        else:
            return None
    return kinds


class _Entry:
    __slots__ = ("kernel", "compiled", "pinned")

    def __init__(self, kernel, compiled, pinned):
        self.kernel, self.compiled = kernel, compiled
        self.pinned = pinned  # the template objects, kept alive so their ids stay theirs


def fast(kernel):
    """`kernel` (a @ti.kernel) with Taichi's Python launch path cached per signature."""
    primal = kernel._primal
    kinds = _kinds(primal)
    if kinds is None or primal.return_type is not None or primal.has_print:
        return kernel
    n = len(kinds)
    # argument slots of the launch context: templates take none
    slot, k = [], 0
    for kind in kinds:
        slot.append((k,) if kind != _TEMPLATE else None)
        k += kind != _TEMPLATE
    plan = tuple(zip(kinds, slot, strict=True))
    cache: dict[tuple, _Entry] = {}

    def signature(args) -> tuple | None:
        sig = []
        for (kind, _), v in zip(plan, args, strict=True):
            if kind == _ARRAY:
                if type(v) is np.ndarray:
                    if not v.flags.c_contiguous:
                        return None
                    sig.append(v.dtype)
                    sig.append(v.ndim)
                elif type(v) is ScalarNdarray and v.grad is None:
                    sig.append(id(v))  # by identity (pinned): its type and shape are its own
                else:
                    return None
            elif kind == _TEMPLATE:
                sig.append(id(v) if not isinstance(v, (bool, int, float, str)) else (v,))
        return tuple(sig)

    @functools.wraps(kernel)
    def call(*args):
        runtime = impl.get_runtime()
        if len(args) != n or runtime.target_tape or runtime.fwd_mode_manager \
                or primal.has_print:
            call.taichi_calls += 1
            return kernel(*args)
        sig = signature(args)
        entry = cache.get(sig) if sig is not None else None
        if entry is None:
            call.taichi_calls += 1
            kernel(*args)  # Taichi's own call: checks, compiles, launches
            if sig is not None:
                key = primal.ensure_compiled(*args)
                t_kernel = primal.compiled_kernels[key]
                prog = runtime.prog
                compiled = prog.compile_kernel(prog.config(), prog.get_device_caps(), t_kernel)
                pinned = tuple(v for (kind, _), v in zip(plan, args, strict=True)
                               if kind == _TEMPLATE or type(v) is ScalarNdarray)
                cache[sig] = _Entry(t_kernel, compiled, pinned)
            return None
        ctx = entry.kernel.make_launch_context()
        for (kind, at), v in zip(plan, args, strict=True):
            if kind == _ARRAY:
                if type(v) is np.ndarray:
                    ctx.set_arg_external_array_with_shape(
                        at, v.__array_interface__["data"][0], v.nbytes, v.shape, 0)
                else:
                    ctx.set_arg_ndarray(at, v.arr)
            elif kind == _FLOAT:
                ctx.set_arg_float(at, _real(v))
            elif kind == _INT:
                ctx.set_arg_int(at, _integer(v))
            elif kind == _UINT:
                ctx.set_arg_uint(at, _integer(v))
        runtime.prog.launch_kernel(entry.compiled, ctx)
        return None

    call._primal = primal
    call.fast_cache = cache
    call.taichi_calls = 0  # calls that went through Taichi's own path
    return call


def kernel(func):
    """@ti.kernel with the fast launch (use as a decorator in place of @ti.kernel)."""
    return fast(ti.kernel(func))


def _real(v) -> float:
    if not isinstance(v, (float, int, np.floating, np.integer)):
        raise TypeError(f"a real kernel argument, not {type(v).__name__}")
    return float(v)


def _integer(v) -> int:
    if not isinstance(v, (int, np.integer)):
        raise TypeError(f"an integer kernel argument, not {type(v).__name__}")
    return int(v)


def one_thread() -> bool:
    """Whether Taichi runs on the CPU with one thread: then a kernel's loops run serially
    (`ti.loop_config(serialize=ti.static(one_thread()))`, read as the kernel compiles).
    A parallel loop on Taichi's thread pool costs about 35 us a launch even with one
    thread, and a call of its body per index; one thread runs the indices in order
    either way, so the results are the same."""
    cfg = impl.current_cfg()
    return cfg.arch in (ti.x64, ti.arm64) and cfg.cpu_max_num_threads == 1
