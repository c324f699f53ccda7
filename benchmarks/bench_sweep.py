"""Sweep throughput: runs per second for a 100-run sweep on local processes (1 and 2 workers) and on a
2-worker Dask local cluster, and the scaling efficiency from 1 to 2 workers.

Run: python benchmarks/bench_sweep.py   (the Dask row needs pip install 'vservo[dask]')
Target: scaling efficiency from 1 to 2 workers ≥ 80 %.
"""

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.grid import grid_runs, parse_vary
from vservo_cli.experiment.sweep.jobs import Job
from vservo_cli.experiment.sweep.store import ResultStore

GRID = ["camera_error=-0.2:0.2:0.1", "seed=0:19:1"]  # 5 x 20 = 100 runs


def timed(executor: str, workers: int) -> float:
    runs = grid_runs(parse_vary(GRID))
    folder = Path(tempfile.mkdtemp())
    try:
        store = ResultStore(folder / "results.csv", list(runs[0]), [Job("paper-table2-rot", r) for r in runs])
        t0 = time.perf_counter()
        execute(store, workers, executor)
        return len(runs) / (time.perf_counter() - t0)
    finally:
        shutil.rmtree(folder)


def main() -> None:
    one, two = timed("local", 1), timed("local", 2)
    rows = [["local", 1, one, ""], ["local", 2, two, two / (2 * one)]]
    try:
        import distributed  # noqa: F401

        dask = timed("dask", 2)
        rows.append(["dask (local cluster)", 2, dask, dask / (2 * one)])
    except ImportError:
        rows.append(["dask (not installed)", 2, float("nan"), ""])
    report(
        "sweep",
        ["executor", "workers", "runs_per_second", "efficiency_vs_1_worker"],
        rows,
        runs=100,
        target="efficiency ≥ 0.8 from 1 to 2 workers",
    )


if __name__ == "__main__":
    main()
