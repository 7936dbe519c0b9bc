"""Batches on a Dask cluster on loopback: the same folders and summary as a local
batch, and a worker lost mid-run costs nothing."""

import os
import signal
import threading
import time

import pandas as pd
import pytest

from taiphero.app.cli import main
from taiphero.runs import batch
from taiphero.runs import executors as cluster

from .test_sim import SMALL

pytestmark = pytest.mark.slow  # each test starts a Dask cluster

ARGS = ["--runs", "2", "--duration", "8", "--worlds", "1", "--no-progress"]


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("sc") / "small.toml"
    path.write_text(SMALL)
    return str(path)


@pytest.fixture(scope="module")
def local_batch(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert main(["batch", spec, "--baseline", *ARGS, "--out", str(out)]) == 0
    return out


def same_batches(a, b):
    pd.testing.assert_frame_equal(pd.read_csv(a / "summary.csv").drop(columns="wall_time_s"),
                                  pd.read_csv(b / "summary.csv").drop(columns="wall_time_s"))
    for run in a.glob("runs/*/*"):
        twin = b / run.relative_to(a)
        for name in ("trajectory.csv", "events.csv"):
            assert (run / name).read_bytes() == (twin / name).read_bytes()
        assert sorted(p.name for p in run.iterdir()) == sorted(p.name for p in twin.iterdir())


def test_a_batch_on_a_local_dask_cluster_equals_a_local_batch(spec, local_batch, tmp_path):
    out = tmp_path / "dask"
    assert main(["batch", spec, "--baseline", *ARGS, "--jobs", "2", "--scheduler", "local",
                 "--out", str(out)]) == 0
    same_batches(local_batch, out)


def test_a_worker_lost_mid_run_is_retried(spec, local_batch, tmp_path):
    from distributed import Client, LocalCluster

    out = tmp_path / "lost"
    tasks = batch.plan([spec], 2, out, baseline=True, overrides=["duration_s=8"])
    work = batch.groups(tasks, 1)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as lc, Client(lc) as client:
        killed = []

        def kill_while_busy():  # SIGKILL the worker's process while it runs a task
            deadline = time.time() + 120
            while time.time() < deadline:
                if any(client.processing().values()):
                    time.sleep(1.0)
                    pid = next(iter(client.run(os.getpid).values()))
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_while_busy)
        killer.start()
        cluster.run_on_cluster(work, client, lambda group: batch.write_summary(out))
        killer.join()
    assert killed  # the worker did die, and the nanny's new one took the task over
    batch.write_summary(out)
    same_batches(local_batch, out)


def test_an_unreachable_scheduler_is_one_line(spec, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 2)  # the default waits 20 s
    assert main(["batch", spec, *ARGS, "--scheduler", "tcp://127.0.0.1:9", "--out",
                 str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach a Dask scheduler" in err[0]
