"""The kernels on the GPU backend (CUDA): the kernel tests rerun with TAIPHERO_ARCH=gpu, in a
subprocess (one Taichi runtime per process), where Taichi finds a GPU."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

PROBE = ("from taiphero import backend; import taichi as ti; backend.init('gpu'); "
         "print('ARCH', ti.lang.impl.current_cfg().arch)")


def _gpu_arch() -> str | None:
    try:
        done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                              timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return None
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("ARCH ")]
    if done.returncode != 0 or not lines:
        return None
    arch = lines[-1].split()[1]
    return None if arch.endswith(("x64", "arm64")) else arch


def test_kernels_match_numpy_on_the_gpu():
    arch = _gpu_arch()
    if arch is None:
        pytest.skip("no GPU backend here (Taichi falls back to the CPU)")
    tests = Path(__file__).parent
    env = {**os.environ, "TAIPHERO_ARCH": "gpu"}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(tests / "test_kernels.py"), str(tests / "test_localization.py"),
                           "-k", "not 600_s"], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
