"""The golden outputs (tests/golden.py): every case reproduces its committed digests
exactly, so results do not change under a refactor or a faster step, nor from one
processor to another (CI runs this on its own machine). The cases run in a process
of their own under taiphero.core.portable's environment, as the `taiphero` command
runs."""

import json
import subprocess
import sys
from pathlib import Path

from taiphero.core import portable
from tests.golden import DIGESTS

ROOT = Path(__file__).resolve().parents[1]


def _golden(*argv: str) -> dict:
    done = subprocess.run([sys.executable, "-m", "tests.golden", *argv], cwd=ROOT,
                          env=portable.environment(), capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


def _check(got: dict, want: dict) -> None:
    changed = sorted(k for k in want if got.get(k) != want[k])
    assert not changed and got.keys() == want.keys(), (
        f"{changed or sorted(got.keys() ^ want.keys())} no longer give the golden outputs; if "
        f"the model was meant to change, rewrite them with `python -m tests.golden --write` "
        f"in their own commit")


def test_short_runs_reproduce_their_golden_digests():
    # on one thread, as every batch worker runs: each kernel loop runs serially
    _check(_golden("--threads", "1"), json.loads(DIGESTS.read_text()))


def test_the_same_digests_on_two_threads():
    # the kernels' loops in parallel on Taichi's thread pool: the same bytes
    key = "small-pheromone-150s"
    _check(_golden("--threads", "2", "--only", key), {key: json.loads(DIGESTS.read_text())[key]})
