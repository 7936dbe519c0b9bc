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
import time
from pathlib import Path

import taichi as ti

log = logging.getLogger(__name__)
_arch: str | None = None
# Taichi holds its offline cache's lock file for the moment it reads or writes the
# cache's index; a process killed in that moment leaves the file behind, and every
# later process then compiles every kernel anew (a minute or more) without saying why
STALE_LOCK_S = 120.0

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
    if arch == "cpu":
        # Taichi's vectors as LLVM vectors (SIMD), for kernels that use them as lanes
        # (kernels.amcl.weigh); each lane rounds as a scalar would, so results stay
        kwargs["real_matrix_scalarize"] = False
    clear_stale_cache_lock()
    # CUDA, not ti.gpu: probing the other GPU backends can crash a machine without one
    target = ti.cpu if arch == "cpu" else ti.cuda
    with contextlib.redirect_stdout(io.StringIO()):  # Taichi prints "Starting on arch=..."
        ti.init(arch=target, **kwargs)
    actual = "cpu" if ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64) else "gpu"
    if arch == "gpu" and actual == "cpu":
        log.warning("no GPU backend available; Taichi fell back to the CPU")
    _arch = actual
    return _arch


def clear_stale_cache_lock(now: float | None = None) -> bool:
    """Remove the offline cache's lock file when it is older than STALE_LOCK_S (left by a
    killed process); True if one was removed."""
    root = os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or \
        ti.lang.impl.default_cfg().offline_cache_file_path
    lock = Path(root) / "ticache.lock"
    try:
        age = (time.time() if now is None else now) - lock.stat().st_mtime
        if age > STALE_LOCK_S:
            lock.unlink()
            log.warning("removed a stale Taichi cache lock (%.0f s old): %s", age, lock)
            return True
    except OSError:  # no lock, or another process took it away first
        pass
    return False


def current() -> str | None:
    """The arch Taichi was initialized with, or None before `init()`."""
    return _arch
