"""Results independent of the processor (taiphero.core.portable): what its environment
does to numpy and glibc, as they themselves report it, and that the `taiphero`
command runs under it (the golden digests, tests/test_golden.py, check the results)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from taiphero.core import portable

from .test_cli import GOOD

NUMPY_ACTIVE = ("import numpy._core._multiarray_umath as u; "
                "print(' '.join(k for k in u.__cpu_dispatch__ if u.__cpu_features__.get(k)))")
LD_SO = Path("/lib64/ld-linux-x86-64.so.2")


def test_numpy_runs_its_baseline_loops_only_under_the_environment():
    def active(env):
        return subprocess.run([sys.executable, "-c", NUMPY_ACTIVE], env=env, text=True,
                              capture_output=True, check=True).stdout.split()

    native = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    if not active(native):
        pytest.skip("this processor has none of numpy's optional SIMD targets")
    assert active(portable.environment(native)) == []


def test_the_module_prints_the_environment_for_processes_started_elsewhere():
    """`env $(python -m taiphero.core.portable) CMD`, as for a Dask worker elsewhere."""
    native = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    words = subprocess.run([sys.executable, "-m", "taiphero.core.portable"], env=native,
                           text=True, capture_output=True, check=True).stdout.split()
    env = {**native, **dict(w.split("=", 1) for w in words)}
    assert env[portable.FLAG] == "1"
    done = subprocess.run([sys.executable, "-c", NUMPY_ACTIVE], env=env, text=True,
                          capture_output=True, check=True)
    assert done.stdout.split() == []


def test_glibc_drops_its_avx2_and_fma_variants_under_the_environment():
    if not LD_SO.exists() or subprocess.run([str(LD_SO), "--list-diagnostics"],
                                            capture_output=True).returncode != 0:
        pytest.skip("no x86-64 glibc loader that lists its diagnostics")
    done = subprocess.run([str(LD_SO), "--list-diagnostics"], env=portable.environment(),
                          capture_output=True, text=True, check=True)
    # the platform glibc derives from the usable features: "haswell" needs AVX2 and FMA
    assert 'dl_platform="x86_64"' in done.stdout.splitlines()


@pytest.mark.parametrize("native", [False, True])
def test_the_command_reexecutes_under_the_environment_unless_told_not_to(tmp_path, native):
    spec, out = tmp_path / "room.toml", tmp_path / "run"
    spec.write_text(GOOD)
    env = {k: v for k, v in os.environ.items() if k not in (portable.FLAG, portable.NATIVE)}
    if native:
        env[portable.NATIVE] = "1"
    done = subprocess.run([sys.executable, "-m", "taiphero", "run", str(spec), "--duration", "2",
                           "--no-progress", "--out", str(out)], env=env, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    versions = json.loads((out / "config.json").read_text())["versions"]
    assert versions["portable_math"] is (not native)
    # beside it, the processor: the two facts to compare where runs of a seed differ
    from taiphero.core.procfs import cpu_model
    assert versions["processor"] == cpu_model() != "unknown"
