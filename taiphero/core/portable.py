"""The same results on every processor.

numpy and glibc's libm each pick their code paths by the processor they start on, and
those paths round differently in the last bit: numpy's AVX-512 loops (Intel's SVML
for sin, cos, arctan2, power and more) against its baseline ones, libm's FMA variants
of exp, log, sin, cos, atan2 and pow against its SSE2 ones (which Python's math,
numpy's scalar loops, pymunk and Taichi's kernels all call). Measured here: a 60-s
run of scenario one with numpy's AVX-512 paths switched off, or with libm's FMA and
AVX2 ones, is no longer the same run after the first seconds. Taichi's own arithmetic
does not depend on the processor (fast_math is off, so nothing is fused or reordered).

Both libraries choose once, as a process starts, from its environment.
`environment()` adds what pins them to the baseline paths that every x86-64-v2
processor has; the `taiphero` command re-executes itself under it once
(`reexec`), and the worker processes it starts inherit it (Dask workers started
elsewhere do not: start them as `env $(python -m taiphero.core.portable) dask worker
...`). Its cost is within this machine's run-to-run noise (README, "The same
results on every machine"). TAIPHERO_NATIVE_MATH=1 keeps the processor's own paths.
"""

from __future__ import annotations

import os
import platform
import sys

FLAG = "TAIPHERO_PORTABLE_MATH"  # set in a process that runs under environment()
NATIVE = "TAIPHERO_NATIVE_MATH"  # "1": do not re-execute
# glibc's x86-64 selectors of libm (and string) variants read these; without them
# every selector returns its SSE2 baseline
GLIBC_HWCAPS_OFF = ("AVX", "AVX2", "FMA", "FMA4", "AVX512F", "AVX512DQ", "AVX512VL",
                    "AVX512BW")


def _numpy_dispatched() -> list[str]:
    """numpy's optional SIMD targets that this processor has (its baseline stays)."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # numpy 1.x
        from numpy.core import _multiarray_umath as umath
    have = umath.__cpu_features__
    return [name for name in umath.__cpu_dispatch__ if have.get(name)]


def _on_glibc_x86_64() -> bool:
    return sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64") \
        and platform.libc_ver()[0] == "glibc"


def environment(base: dict | None = None) -> dict:
    """A copy of `base` (default os.environ) with numpy's optional SIMD targets and
    glibc's AVX/FMA variants switched off, and FLAG set."""
    env = dict(os.environ if base is None else base)
    off = ",".join(_numpy_dispatched())  # numpy splits on commas too: no quoting needed
    if off:
        env["NPY_DISABLE_CPU_FEATURES"] = ",".join(
            v for v in (env.get("NPY_DISABLE_CPU_FEATURES", ""), off) if v)
    if _on_glibc_x86_64():
        hwcaps = "glibc.cpu.hwcaps=" + ",".join("-" + f for f in GLIBC_HWCAPS_OFF)
        env["GLIBC_TUNABLES"] = ":".join(v for v in (env.get("GLIBC_TUNABLES", ""), hwcaps) if v)
    env[FLAG] = "1"
    return env


def active() -> bool:
    """Whether this process started under environment()."""
    return os.environ.get(FLAG) == "1"


def reexec(args: list[str]) -> None:
    """Replace this process by `python *args` under environment(), unless it already
    runs under it or the user asked for the native paths; returns only then."""
    if active() or os.environ.get(NATIVE) == "1":
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *args], environment())


if __name__ == "__main__":  # the variables, as NAME=VALUE words for `env`
    own = {k: v for k, v in os.environ.items() if k in ("NPY_DISABLE_CPU_FEATURES",
                                                          "GLIBC_TUNABLES")}
    print(" ".join(f"{k}={v}" for k, v in environment(own).items()))
