"""Tolerance-study throughput: runs per minute per core of the Saltelli design of paper-table2-trans
(every source drawn), on local processes (1 and 2 workers) and a 2-worker Dask local cluster.

Run: python benchmarks/bench_tolerance.py   (the Dask row needs pip install 'vservo[dask]')
Target: the paper suite's default study (16 base samples) within 10 minutes on two cores.
Measured on the compiled kernels beside the pure-Python ones (the code before them) in the same run.
"""

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report

from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.experiment.tolerance import SOURCES, make_task

SAMPLES = 4  # 4 × (7 sources + 2) = 36 runs


def timed(executor: str, workers: int) -> tuple[int, float]:
    task = make_task("paper-table2-trans", [], SAMPLES, 0, SOURCES)
    folder = Path(tempfile.mkdtemp())
    try:
        store = ResultStore(folder / "results.csv", ["task", "sample"], task.sobol_jobs())
        t0 = time.perf_counter()
        execute(store, workers, executor)
        return len(store.jobs), len(store.jobs) / ((time.perf_counter() - t0) / 60) / workers
    finally:
        shutil.rmtree(folder)


SETUPS = (("local", 1), ("local", 2), ("dask", 2))


def measure() -> dict[str, list]:
    out = {}
    for executor, workers in SETUPS:
        try:
            out[f"{executor} {workers}"] = [*timed(executor, workers), ""]
        except Exception as e:  # Dask absent: the row says so
            out[f"{executor} {workers}"] = [0, float("nan"), type(e).__name__]
    return out


def main() -> None:
    here, python = on_both_paths(__file__, measure)
    rows = []
    for executor, workers in SETUPS:
        (n, per_core, note), (_, per_core_python, _) = (
            here[f"{executor} {workers}"],
            python[f"{executor} {workers}"],
        )
        rows.append([executor, workers, n, per_core, per_core_python, note])
    report(
        "tolerance",
        [
            "executor",
            "workers",
            "runs",
            "runs_per_minute_per_core",
            "runs_per_minute_per_core_python",
            "note",
        ],
        rows,
        samples=SAMPLES,
        kernels=kernels(),
    )


if __name__ == "__main__":
    main()
