"""The recorder's trajectory: pose samples kept as arrays, turned into columns once,
against the frame built row by row (one tuple per robot and sample)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from taiphero.foraging.controller import CODES, State
from taiphero.foraging.recorder import TRAJECTORY_COLUMNS, Recorder


def _samples(n: int, count: int, seed: int = 3):
    gen = np.random.default_rng(seed)
    states = list(State)
    for k in range(count):
        t = 0.1 * k + 1e-4 * gen.random()  # times that round to three decimals
        yield (t, gen.normal(size=(n, 3)) * 5, gen.normal(size=(n, 3)) * 5,
               [states[j] for j in gen.integers(0, len(states), n)])


def test_trajectory_columns_equal_the_frame_built_row_by_row():
    n = 4
    rec, rows = Recorder(n), []
    for t, true, est, states in _samples(n, 25):
        # half the samples hand over the states as codes, as the simulation does
        codes = np.array([CODES[s] for s in states], np.int8)
        rec.pose(t, true, est, codes if len(rows) % 8 else states)
        rows += [(round(t, 3), i, *true[i], *est[i], states[i].value) for i in range(n)]
    want = pd.DataFrame(rows, columns=TRAJECTORY_COLUMNS)
    got = rec.trajectory_frame()
    pd.testing.assert_frame_equal(got, want)
    assert got.to_csv(index=False) == want.to_csv(index=False)  # bit for bit, as written
    assert rec.row_count() == len(rows)
    for k in (0, 1, n, len(rows) - 1):
        assert rec.row(k) == rows[k]


def test_a_recorder_keeps_its_own_copy_of_each_sample():
    rec = Recorder(2)
    true, est = np.zeros((2, 3)), np.ones((2, 3))
    codes = np.array([CODES[State.IDLE], CODES[State.FOLLOW]], np.int8)
    rec.pose(0.0, true, est, codes)
    true[:] = 7.0
    codes[:] = CODES[State.DRIVE_HOME]  # the simulation updates its arrays in place
    frame = rec.trajectory_frame()
    assert (frame[["x", "y", "theta"]].to_numpy() == 0.0).all()
    assert frame["state"].tolist() == ["idle", "follow_pheromone"]


def test_an_empty_recorder_gives_the_columns_and_no_rows():
    frame = Recorder(3).trajectory_frame()
    assert list(frame.columns) == TRAJECTORY_COLUMNS and len(frame) == 0
