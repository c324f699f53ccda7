"""Tolerance-study throughput: runs per minute per core of the Saltelli design of paper-table2-trans
(every source drawn), on local processes (1 and 2 workers) and a 2-worker Dask local cluster.

Run: python benchmarks/bench_tolerance.py   (the Dask row needs pip install 'vservo[dask]')
Target: the paper suite's default study (16 base samples) within 10 minutes on two cores.
"""

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.sweep import ResultStore, execute
from vservo_cli.tolerance import SOURCES, make_task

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


def main() -> None:
    rows = []
    for executor, workers in (("local", 1), ("local", 2), ("dask", 2)):
        try:
            n, per_core = timed(executor, workers)
        except Exception as e:  # Dask absent: the row says so
            rows.append([executor, workers, 0, float("nan"), f"{type(e).__name__}"])
            continue
        rows.append([executor, workers, n, per_core, ""])
    report(
        "tolerance",
        ["executor", "workers", "runs", "runs_per_minute_per_core", "note"],
        rows,
        samples=SAMPLES,
    )


if __name__ == "__main__":
    main()
