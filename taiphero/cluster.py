"""Batches on a Dask distributed cluster: `taiphero batch ... --scheduler ADDRESS`.

The same groups of runs as a local batch (taiphero.batch), each a task on the
cluster. A worker simulates its group in a temporary folder of its own and sends
the run folders back as file contents, so workers need no shared filesystem; the
client writes each folder atomically where a local batch would and rebuilds
summary.csv, so the batch folder is the same as a local one (and `--resume` works
on it either way). A worker lost mid-run (killed, out of memory, its machine gone)
loses nothing: the scheduler runs its task again on another worker.

`--scheduler local` starts a cluster of `--jobs` worker processes on this machine
(loopback only), for trying it out and for the tests.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import tempfile
from pathlib import Path

from taiphero.batch import Task, run_group
from taiphero.errors import InputError
from taiphero.record import atomic_folder

log = logging.getLogger(__name__)

RUN_FILES = ("summary.json", "events.csv", "trajectory.csv", "pheromone.npz", "map.yaml",
             "map.pgm", "config.json", "error.json")


def run_group_packed(group: list[Task]) -> list[tuple[str, dict[str, bytes]]]:
    """On a worker: run the group in a private temporary folder; returns, per task,
    its batch folder and its run folder's files (error.json alone for a failed run)."""
    from taiphero import backend

    backend.init(threads=1)  # one task per worker thread; the workers are the parallelism
    with tempfile.TemporaryDirectory(prefix="taiphero-") as tmp:
        local = [dataclasses.replace(t, folder=os.path.join(tmp, t.condition, str(t.seed)))
                 for t in group]
        run_group(local)
        packed = []
        for task, here in zip(group, local, strict=True):
            files = {name: (Path(here.folder) / name).read_bytes() for name in RUN_FILES
                     if (Path(here.folder) / name).is_file()}
            packed.append((task.folder, files))
        return packed


def install_folder(folder: str, files: dict[str, bytes]) -> None:
    """Write a run folder received from a worker, atomically, replacing any older one."""
    def fill(tmp: Path) -> None:
        for name, data in files.items():
            (tmp / name).write_bytes(data)

    atomic_folder(Path(folder), fill)


def connect(scheduler: str, jobs: int):
    """A dask Client for the scheduler address, or for a new local cluster ("local")."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        return Client(cluster)
    try:
        return Client(scheduler, timeout=20)
    except (OSError, TimeoutError, ValueError) as e:
        raise InputError("--scheduler", None,
                         f"cannot reach a Dask scheduler at {scheduler!r}: {e}") from None


def run_on_cluster(work: list[list[Task]], client, on_group=None) -> None:
    """Run the groups on the client's cluster; each finished group's folders are
    installed at once, then on_group(group) (summary.csv, progress)."""
    from distributed import as_completed

    futures = {client.submit(run_group_packed, g, pure=False, retries=2): g for g in work}
    for future in as_completed(futures):
        for folder, files in future.result():
            install_folder(folder, files)
        if on_group is not None:
            on_group(futures[future])


def close(client) -> None:
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()
