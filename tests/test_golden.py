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


def test_short_runs_reproduce_their_golden_digests():
    done = subprocess.run([sys.executable, "-m", "tests.golden"], cwd=ROOT,
                          env=portable.environment(), capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    got, want = json.loads(done.stdout), json.loads(DIGESTS.read_text())
    changed = sorted(k for k in want if got.get(k) != want[k])
    assert not changed and got.keys() == want.keys(), (
        f"{changed or sorted(got.keys() ^ want.keys())} no longer give the golden outputs; if "
        f"the model was meant to change, rewrite them with `python -m tests.golden --write` "
        f"in their own commit")
