"""Where a batch's groups of runs execute: local worker processes (`--jobs N`) or a
Dask distributed cluster (`--scheduler ADDRESS`). taiphero.runs.batch is handed one.

An executor has one method, ``run(work, done, progress)``: run every group of
``work`` (lists of tasks, each group one simulation), call ``done(group)`` as each
finishes, and report simulated world-seconds to ``progress`` as they go.

Local processes: each worker is a spawned process with its own Taichi runtime and
one kernel thread; the longest groups go first, so that the processes finish
together.

Dask: the same groups of runs as a local batch, each a task on the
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
import multiprocessing
import os
import tempfile
import threading
import time
from pathlib import Path
from queue import Empty

from taiphero.core.errors import InputError
from taiphero.runs.batch import Task, longest_first, run_group, run_here, shapes, world_seconds
from taiphero.runs.record import atomic_folder

log = logging.getLogger(__name__)

RUN_FILES = ("summary.json", "events.csv", "trajectory.csv", "pheromone.npz", "map.yaml",
             "map.pgm", "config.json", "error.json")


def run_group_packed(group: list[Task]) -> list[tuple[str, dict[str, bytes]]]:
    """On a worker: run the group in a private temporary folder; returns, per task,
    its batch folder and its run folder's files (error.json alone for a failed run)."""
    from taiphero.core import backend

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


# seconds to wait for a remote scheduler: a cluster's scheduler may still be starting
CONNECT_TIMEOUT_S = 20


def connect(scheduler: str, jobs: int):
    """A dask Client for the scheduler address, or for a new local cluster ("local")."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        return Client(cluster)
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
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


class Dask:
    """Groups as tasks of the Dask cluster at scheduler ("local": a new cluster of
    jobs worker processes on this machine)."""

    def __init__(self, scheduler: str, jobs: int = 1):
        self.scheduler, self.jobs = scheduler, jobs

    def run(self, work: list[list[Task]], done, progress=None) -> None:
        client = connect(self.scheduler, self.jobs)
        try:
            def finished(group):
                done(group)
                if progress is not None:
                    progress(world_seconds(group))

            run_on_cluster(work, client, finished)
        finally:
            close(client)


# --- local processes -----------------------------------------------------------------

_queue = None  # a worker's progress queue (set by _init_worker)


def _exit_with_parent(parent: int, period_s: float = 1.0) -> None:
    """End this worker when the batch process `parent` that started it is gone (killed
    with SIGKILL, or its terminal closed): an orphan would go on writing run folders of
    a batch nobody watches, perhaps into one a newer batch has started on. The batch
    passes its pid: on a busy machine it can die before a worker's start-up is over,
    and the worker's own first reading of its parent would then be its new one."""
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(period_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _init_worker(queue, parent: int) -> None:
    global _queue
    _queue = queue
    _exit_with_parent(parent)
    from taiphero.core import backend

    backend.init(threads=1)  # the processes are the parallelism; threads would contend


def _run_group_in_worker(group: list[Task]) -> int:
    pending = [0.0]

    def report(seconds):  # batched: a few messages per group, not one per step
        pending[0] += seconds
        if pending[0] >= 60:
            _queue.put(pending[0])
            pending[0] = 0.0

    run_group(group, report)
    if pending[0]:
        _queue.put(pending[0])
    return len(group)


class Processes:
    """Groups on jobs spawned worker processes (here, in order, when only one group or
    one job)."""

    def __init__(self, jobs: int):
        self.jobs = jobs

    def run(self, work: list[list[Task]], done, progress=None) -> None:
        if self.jobs <= 1 or len(work) <= 1:
            run_here(work, done, progress)
            return
        # longest groups first, so that the processes finish together (the order
        # batch.groups plans its splits for)
        work = longest_first(work, shapes(work))
        ctx = multiprocessing.get_context("spawn")  # each worker its own Taichi runtime
        queue = ctx.Queue()  # handed over at spawn; no manager process to outlive us
        with ctx.Pool(min(self.jobs, len(work)), initializer=_init_worker,
                      initargs=(queue, os.getpid()), maxtasksperchild=4) as pool:
            pending = {pool.apply_async(_run_group_in_worker, (g,)): g for g in work}
            while pending:
                try:
                    seconds = queue.get(timeout=0.5)
                    if progress is not None:
                        progress(seconds)
                except Empty:
                    pass
                for r in [r for r in pending if r.ready()]:
                    group = pending.pop(r)
                    r.get()  # a worker's error ends the batch here, finished runs kept
                    done(group)
            while not queue.empty() and progress is not None:
                progress(queue.get())


def executor_for(jobs: int = 1, scheduler: str | None = None):
    """The executor of `--jobs` and `--scheduler`: Dask where a scheduler is named,
    else local processes (None, i.e. in this process, for one job)."""
    if scheduler is not None:
        return Dask(scheduler, jobs)
    return Processes(jobs) if jobs > 1 else None
