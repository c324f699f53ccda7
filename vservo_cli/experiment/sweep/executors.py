"""Where the runs run: local worker processes, or a Dask cluster (local or at a scheduler's address);
either way a Ctrl-C stops them and keeps what finished."""

import logging
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed

from vservo_cli.core import interrupts
from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.sweep.jobs import Job, Outcome, run_many, run_one
from vservo_cli.experiment.sweep.store import ResultStore


def execute(
    store: ResultStore,
    workers: int,
    executor: str = "local",
    scheduler: str | None = None,
    on_done: Callable[[Job, Outcome], None] | None = None,
) -> int:
    """Run the store's jobs that it lacks; returns how many were made. Rows are stored as runs finish."""
    todo = [j for j in store.jobs if not store.done(j)]
    if not todo:
        return 0
    if not (executor == "dask" and scheduler):  # processes of this machine: no more than its cores, or the runs
        workers = max(1, min(workers, len(todo), os.cpu_count() or 1))
    results = _dask(todo, workers, scheduler) if executor == "dask" else _local(todo, workers)
    try:
        for job, outcome in results:
            store.add(job, outcome)
            if on_done:
                on_done(job, outcome)
    finally:  # interrupted or not, the workers are stopped and what finished is on disk
        results.close()
        if store.rows:  # nothing finished (the executor never started): no table of a header alone
            store.flush()
    return len(todo)



def _local(todo: list[Job], workers: int) -> Iterator[tuple[Job, Outcome]]:
    if workers <= 1:
        for j in todo:
            yield j, run_one(j)
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=interrupts.worker_init)
    try:
        with interrupts.workers_started():  # the workers are forked by the submits
            futures = {pool.submit(run_one, j): j for j in todo}
        for f in as_completed(futures):
            yield futures[f], f.result()
        pool.shutdown()
    except BaseException:  # Ctrl-C, or the consumer gone: stop now, not after the queued runs
        _terminate(pool)
        raise



def _terminate(pool) -> None:
    """Kill a process pool's workers and drop its queue (Python 3.14 has ``terminate_workers``;
    before it, the processes are killed by hand, before ``shutdown`` forgets them)."""
    if hasattr(pool, "terminate_workers"):
        pool.terminate_workers()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(timeout=1)
    pool.shutdown(wait=False, cancel_futures=True)



def _dask(todo: list[Job], workers: int, scheduler: str | None) -> Iterator[tuple[Job, Outcome]]:
    # Dask's own log lines (a worker restarted, tasks recomputed) are not the user's business;
    # set before distributed is imported, so that its worker processes read it too
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise VservoError("--executor dask needs Dask: pip install 'vservo[dask]'") from None
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler, timeout="5s")
        else:
            with interrupts.workers_started():  # its worker processes never see the terminal's Ctrl-C
                cluster = LocalCluster(
                    n_workers=max(workers, 1), threads_per_worker=1, processes=True, dashboard_address=None,
                    preload=["vservo_cli.experiment.sweep.dask_worker"],
                )  # fmt: skip
            client = Client(cluster)
    except (OSError, TimeoutError, ValueError) as e:  # ValueError: not an address at all
        raise VservoError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({e})") from None
    try:
        # a few runs per task: the scheduler's round trip costs about as much as a short run
        size = max(1, min(8, len(todo) // (4 * max(workers, 1))))
        chunks = [todo[i : i + size] for i in range(0, len(todo), size)]
        futures = {client.submit(run_many, chunk, pure=False): chunk for chunk in chunks}
        for f in as_completed(futures):
            yield from zip(futures[f], f.result(), strict=True)
    except BaseException:
        # leaving: what distributed logs from here (keys it can no longer gather, workers gone) is of
        # our own making, not the user's business, and would come before vservo's one line
        logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)
        if cluster is not None:  # stop now: the process is leaving, and a clean close waits for the runs
            _abandon(cluster)
            raise
        client.close(timeout=2)
        raise
    with interrupts.deferred():  # every run is in: a Ctrl-C now must not leave the cluster half closed
        client.close(timeout=2)
        if cluster is not None:
            cluster.close(timeout=5)



def _abandon(cluster) -> None:
    """A local Dask cluster left at once: its nannies marked closing (they restart no worker), its
    worker processes killed, and nothing left for distributed's exit hook to close."""
    from distributed.core import Status

    cluster.shutdown_on_close = False
    for nanny in cluster.workers.values():
        nanny.status = Status.closing
    interrupts.kill_children()
