"""Preloaded into each worker process of a local Dask cluster (distributed's ``preload``): the worker
ignores the terminal's Ctrl-C, which is the parent's to handle, and dies with its parent."""

from vservo_cli.core import interrupts


def dask_setup(worker) -> None:
    """distributed's hook, run in the worker process before it takes tasks."""
    interrupts.worker_init()
