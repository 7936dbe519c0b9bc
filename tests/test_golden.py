"""The golden outputs (tests/golden.py): every case reproduces its committed digests
exactly, so results do not change under a refactor or a faster step, nor from one
processor to another (CI runs this on its own machine)."""

import json

import pytest

from tests.golden import CASES, DIGESTS, case_key, run_case


@pytest.mark.parametrize("case", CASES, ids=[case_key(*c) for c in CASES])
def test_a_short_run_reproduces_its_golden_digest(case):
    want = json.loads(DIGESTS.read_text())[case_key(*case)]
    assert run_case(*case) == want, (
        f"{case_key(*case)} no longer gives the golden outputs; if the model was meant "
        f"to change, rewrite them with `python -m tests.golden` in their own commit")
