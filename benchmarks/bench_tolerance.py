"""Tolerance-study throughput: runs per minute per core of the Saltelli design (every source drawn,
each run its own noise) on paper-table1 and paper-table2-trans, one process, under the paper's law and
under IBVS and 2½-D (paper-table1); and paper-table2-trans's on local processes (2 workers) and a
2-worker Dask local cluster.

Run: python benchmarks/bench_tolerance.py   (the Dask row needs pip install 'vservo[dask]')
Target (issue 36): ≥ 6 000 runs per minute per core on both paper tasks, ten times the 635 of the
issue. Measured on the compiled kernels beside the pure-Python ones in the same run, and beside the
per-run loop (`experiment.loop` without its compiled iterations, on the compiled kernels: what every
feature-level run went through before `experiment.compiled_loop`), the design's runs one after the
other in this process; BEFORE is what this script gave on the code of commit cf37b46 (this
machine, 2026-12-25, best of three; 175 and 227 in pure Python).
"""

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report

from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.experiment.tolerance import SOURCES, make_task

SAMPLES = 8  # 8 × (8 sources + 2) = 80 runs a task
TARGET = 6000
BEFORE = {"paper-table1 local 1": 506, "paper-table2-trans local 1": 684}
COLUMNS = ["task", "executor", "workers", "runs", "per_minute_per_core", "python", "per_run_loop", "before", "target", "note"]
SETUPS = (  # task, its --set values, executor, workers
    ("paper-table1", [], "local", 1),
    ("paper-table2-trans", [], "local", 1),
    ("paper-table1", ["law=ibvs"], "local", 1),
    ("paper-table1", ["law=2.5d"], "local", 1),
    ("paper-table2-trans", [], "local", 2),
    ("paper-table2-trans", [], "dask", 2),
)


def label(name: str, sets: list[str]) -> str:
    return " ".join([name, *sets])


def timed(name: str, sets: list[str], executor: str, workers: int) -> tuple[int, float]:
    """The design's runs and their rate per core, the best of three (one only on several workers)."""
    best = 0.0
    for _ in range(3 if workers == 1 else 1):
        task = make_task(name, sets, SAMPLES, 0, SOURCES)
        folder = Path(tempfile.mkdtemp())
        try:
            store = ResultStore(folder / "results.csv", ["task", "sample"], task.sobol_jobs())
            t0 = time.perf_counter()
            execute(store, workers, executor)
            best = max(best, len(store.jobs) / ((time.perf_counter() - t0) / 60) / workers)
        finally:
            shutil.rmtree(folder)
    return len(store.jobs), best


def per_run_loop(name: str, sets: list[str]) -> float:
    """The design's runs through the per-run loop, one after the other here: runs per minute."""
    jobs = make_task(name, sets, SAMPLES, 0, SOURCES).sobol_jobs()
    t0 = time.perf_counter()
    for job in jobs:
        Outcome.of(run(load_scenario(job.scenario, params=job.params)))
    return len(jobs) / ((time.perf_counter() - t0) / 60)


def measure() -> dict[str, list]:
    make_task("paper-table2-trans", [], 1, 0, SOURCES)  # imports and first calls, not counted
    out = {f"{label(name, sets)} per-run": per_run_loop(name, sets) for name, sets, _, w in SETUPS if w == 1}
    for name, sets, executor, workers in SETUPS:
        key = f"{label(name, sets)} {executor} {workers}"
        try:
            out[key] = [*timed(name, sets, executor, workers), ""]
        except Exception as e:  # Dask absent: the row says so
            out[key] = [0, float("nan"), type(e).__name__]
    return out


def main() -> None:
    here, python = on_both_paths(__file__, measure)
    rows = []
    for name, sets, executor, workers in SETUPS:
        key = f"{label(name, sets)} {executor} {workers}"
        (n, per_core, note), (_, per_core_python, _) = here[key], python[key]
        before = BEFORE.get(key, "")
        per_run = round(here[f"{label(name, sets)} per-run"]) if workers == 1 else ""
        target = f"≥ {TARGET}" if not sets else ""
        rows.append([label(name, sets), executor, workers, n, per_core, per_core_python, per_run, before, target, note])
    report(
        "tolerance",
        COLUMNS,
        rows,
        samples=SAMPLES,
        kernels=kernels(),
    )


if __name__ == "__main__":
    main()
