"""The one place that initializes Taichi (one `ti.init` per process).

Kernels compile lazily on first call, so importing taiphero.kernels is cheap and
allocates nothing; whoever runs kernels calls `init()` first (idempotent).
fast_math stays off so that the CPU backend matches the numpy references and a
seed gives bit-identical results whatever the thread count.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os

import taichi as ti

log = logging.getLogger(__name__)
_arch: str | None = None

ARCHS = ("cpu", "gpu")


def init(arch: str | None = None, threads: int | None = None, profile: bool = False) -> str:
    """Initialize Taichi once for this process; returns the arch in use.

    arch: "cpu" or "gpu" (CUDA; the CPU, with a warning, where there is none); default the
    environment's TAIPHERO_ARCH, else "cpu". profile: Taichi's kernel profiler on (the
    time of every launch, for `taiphero bench --parts profile`)."""
    global _arch
    arch = arch or os.environ.get("TAIPHERO_ARCH", "cpu")
    if _arch is not None:
        if arch != _arch:
            log.warning("Taichi already runs on %s; ignoring request for %s", _arch, arch)
        return _arch
    if arch not in ARCHS:
        raise ValueError(f"arch must be one of {ARCHS}, not {arch!r}")
    kwargs = dict(fast_math=False, log_level=ti.WARN, random_seed=0)
    if threads:
        kwargs["cpu_max_num_threads"] = int(threads)
    if profile:
        kwargs["kernel_profiler"] = True
    # CUDA, not ti.gpu: probing the other GPU backends can crash a machine without one
    target = ti.cpu if arch == "cpu" else ti.cuda
    with contextlib.redirect_stdout(io.StringIO()):  # Taichi prints "Starting on arch=..."
        ti.init(arch=target, **kwargs)
    actual = "cpu" if ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64) else "gpu"
    if arch == "gpu" and actual == "cpu":
        log.warning("no GPU backend available; Taichi fell back to the CPU")
    _arch = actual
    return _arch


def current() -> str | None:
    """The arch Taichi was initialized with, or None before `init()`."""
    return _arch
