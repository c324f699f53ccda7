"""`vservo sweep`: a scenario over a grid or random draws of its parameters."""

import os
import sys
from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import MAX_WORKERS, emit_json, info, note_workers, refuse_folder_outputs, state
from vservo_cli.core import interrupts
from vservo_cli.core.errors import InterruptError, VservoError


def sweep(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help="Scenario file, or a built-in name."),
    vary: list[str] = typer.Option(..., help="key=v1,v2,... or key=start:stop:step (repeat: a product)."),
    samples: int | None = typer.Option(
        None, help="Draw this many random runs within the --vary ranges instead."
    ),
    seed: int = typer.Option(0, min=0, help="Seed of the --samples draws."),
    max_runs: int = typer.Option(
        100_000, min=1, max=10_000_000, help="Refuse a sweep of more runs than this (at most ten million)."
    ),
    workers: int = typer.Option(
        os.cpu_count() or 1, min=1, max=MAX_WORKERS, help="Parallel runs (default, and at most, the cores)."
    ),
    executor: Literal["local", "dask"] = typer.Option("local", help="local processes, or Dask distributed."),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (default: a local cluster)."),
    out: Path = typer.Option(..., help="Folder for results.csv (resumed if it exists)."),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Run SCENARIO over a grid of parameters and write results.csv, one row per run as it finishes.

    The same command again runs only what is missing: an interrupted sweep loses no finished run. A
    run that fails is a row with its status. Columns: the varied parameters, the achieved tx_mm …
    rz_deg, the same desired, iterations, converged, status.

    Every value is checked against the scenario before anything runs (exit 2 naming it), and a sweep
    of more than --max-runs runs is refused.

    \b
    Example:
      vservo sweep paper-table2-trans --vary camera_error=-0.4:0.4:0.1 --out sweeps/focal
    """
    from vservo_cli.experiment.sweep import plan_sweep, run_sweep

    refuse_folder_outputs(out)
    note_workers(workers, executor, scheduler)
    if executor == "local" and scheduler:
        raise VservoError("--scheduler goes with --executor dask")
    store = plan_sweep(scenario, vary, samples, seed, max_runs, out)
    total, already = len(store.jobs), sum(store.done(j) for j in store.jobs)
    counts = {"done": already, "failed": 0}
    bar = _Bar(total, already)

    def on_done(job, outcome):
        counts["done"] += 1
        counts["failed"] += not outcome.converged
        bar.update(counts)

    parameters = {"scenario": scenario, "vary": vary, "samples": samples, "seed": seed, "executor": executor,
                  "workers": workers}  # fmt: skip
    try:
        summary = run_sweep(store, workers, executor, scheduler, on_done, parameters)
    except KeyboardInterrupt:
        raise InterruptError(
            f"{counts['done']} of {total} runs are in {store.path}; the same command again makes the rest"
        ) from None
    finally:
        bar.close()
    interrupts.finished()
    if json_out:
        emit_json(summary)
    else:
        info(
            f"wrote {store.path}: {total} runs ({summary['made']} made now, {already} already there), "
            f"{summary['not_converged']} did not converge"
        )


class _Bar:
    """Runs done and failed, and the time left, on an interactive terminal."""

    def __init__(self, total: int, done: int):
        self.progress = None
        if state["quiet"] or not sys.stderr.isatty():
            return
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn("sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed"),
            TimeRemainingColumn(),
        )
        self.progress.start()
        self.task = self.progress.add_task("sweep", total=total, completed=done, failed=0)

    def update(self, counts: dict) -> None:
        if self.progress:
            self.progress.update(self.task, completed=counts["done"], failed=counts["failed"])

    def close(self) -> None:
        if self.progress:
            self.progress.stop()
