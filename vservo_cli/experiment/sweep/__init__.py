"""Sweeps: a scenario run over a grid (or random draws) of its parameters, each run a row of
results.csv as it finishes, resumed where it stopped; in local processes or on Dask."""

from pathlib import Path

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.grid import check_values, count_runs, grid_runs, parse_vary, sample_runs
from vservo_cli.experiment.sweep.jobs import AXES, Job, Outcome, run_one
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.io.atomic import locked, write_meta

__all__ = ["AXES", "Job", "Outcome", "ResultStore", "execute", "parse_vary", "plan_sweep", "run_one", "run_sweep"]


def plan_sweep(
    scenario: str, vary: list[str], samples: int | None, seed: int, max_runs: int, out: Path
) -> ResultStore:
    """`vservo sweep`'s runs: the grid of ``vary`` (or ``samples`` random draws in its ranges), every
    value checked against the scenario and the count against ``max_runs`` before anything runs, laid
    out in out/results.csv (what it holds already is kept)."""
    if samples is not None and samples < 1:
        raise VservoError(f"--samples {samples}: at least 1")
    grid = parse_vary(vary, max_runs)
    count = samples or count_runs(grid)
    if count > max_runs:
        raise VservoError(f"the sweep has {count:.3g} runs, more than --max-runs {max_runs}")
    check_values(scenario, grid)
    runs = sample_runs(grid, samples, seed) if samples else grid_runs(grid)
    return ResultStore(Path(out) / "results.csv", list(runs[0]), [Job(scenario, p) for p in runs])


def run_sweep(store: ResultStore, workers: int, executor: str, scheduler: str | None, on_done, parameters: dict) -> dict:
    """The runs of ``store`` not made yet, then its .meta.json; returns what was made and how it went."""
    already = sum(store.done(j) for j in store.jobs)
    with locked(store.path.parent):  # a second sweep on this folder would make every run again
        made = execute(store, workers, executor, scheduler, on_done)
        write_meta(store.path, [], parameters)
    return {
        "runs": len(store.jobs),
        "made": made,
        "resumed": already,
        "not_converged": sum(not o.converged for o in store.rows.values()),
    }
