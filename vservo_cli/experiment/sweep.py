"""Parameter sweeps of a scenario: grids and Monte Carlo draws, run by local processes or on Dask,
into a results table that is written atomically after every run and resumed where it stopped.
"""

import contextlib
import csv
import io
import itertools
import json
import logging
import math
import os
import re
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.core import interrupts
from vservo_cli.core.errors import VservoError
from vservo_cli.core.names import FEATURES, IMAGES
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.io.atomic import write_meta, write_text

FLUSH_S = 1.0  # results.csv is rewritten at most this often while runs finish (a kill loses less)

AXES = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
OUTCOME = (
    *AXES, *(f"desired_{a}" for a in AXES), "iterations", "converged", "status", "unreachable_iterations",
    "error_mm", "error_deg",
)  # fmt: skip


NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
INTEGER = re.compile(r"[-+]?\d+")
MAX_RUNS = 100_000  # a sweep larger than this is refused before anything runs (--max-runs)


def parse_values(text: str, key: str, max_runs: int = MAX_RUNS) -> list:
    """``v1,v2,...`` (numbers as numbers, anything else read as YAML) or an inclusive range
    ``start:stop:step`` of numbers.

    A ``:`` outside brackets or quotes is always a range: YAML would read ``0:0.4`` as a base-60
    number. A range of more than ``max_runs`` values is refused before it is built.
    """
    text = text.strip()
    if not text:
        raise VservoError(f"--vary {key}=: no value")
    items = _split(text, key)
    if len(items) == 1 and _unquoted_colon(text):
        return _range(text, key, max_runs)
    values = []
    for item in items:
        if _unquoted_colon(item):
            raise VservoError(
                f"--vary {key}={text}: {item.strip()!r} is neither a value nor a range start:stop:step"
            )
        if NUMBER.fullmatch(item.strip()):  # as a number, not YAML's (which reads 1e-05 as a text)
            values.append(int(item) if INTEGER.fullmatch(item.strip()) else float(item))
            continue
        try:
            values.append(yaml.safe_load(item))
        except yaml.YAMLError:
            raise VservoError(f"--vary {key}={text}: {item.strip()!r} is not a value") from None
    return values


def _unquoted_colon(item: str) -> bool:
    return ":" in item and not item.strip().startswith(("[", "{", '"', "'"))


def _range(text: str, key: str, max_runs: int) -> list[float]:
    parts = text.split(":")
    try:
        start, stop, step = (float(x) for x in parts) if len(parts) == 3 else (None,) * 3
    except ValueError:
        start = None
    if start is None:
        raise VservoError(f"--vary {key}={text}: a range is start:stop:step, three numbers")
    if not all(map(math.isfinite, (start, stop, step))):
        raise VservoError(f"--vary {key}={text}: a range's bounds and step must be finite numbers")
    if step == 0 or (stop - start) / step < -1e-9:
        raise VservoError(f"--vary {key}={text}: the range is empty")
    n = math.floor((stop - start) / step + 1e-9) + 1
    if n > max_runs:
        raise VservoError(f"--vary {key}={text}: {n:.3g} values, more than --max-runs {max_runs}")
    return [round(start + i * step, 12) for i in range(n)]


def _split(text: str, key: str) -> list[str]:
    """Split on commas outside brackets, so that [0,0,1] stays one value."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    if any(not v.strip() for v in out):
        raise VservoError(f"--vary {key}={text}: an empty item")
    return out


def parse_vary(items: list[str], max_runs: int = MAX_RUNS) -> dict[str, list]:
    grid = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip():
            raise VservoError(f"--vary {item!r}: expected key=v1,v2,... or key=start:stop:step")
        if key.strip() in grid:
            raise VservoError(f"--vary {key.strip()}: given twice")
        grid[key.strip()] = parse_values(values, key.strip(), max_runs)
    return grid


def count_runs(grid: dict[str, list]) -> int:
    return math.prod(len(v) for v in grid.values())


def grid_runs(grid: dict[str, list]) -> list[dict]:
    """Every combination of the varied values (a product), in a stable order."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in keys))]


def sample_runs(grid: dict[str, list], samples: int, seed: int) -> list[dict]:
    """Monte Carlo: each key drawn uniformly between the smallest and largest of its values, and the
    scenario's seed drawn too, so that every run also has its own noise."""
    rng = np.random.default_rng(seed)
    runs = []
    for _ in range(samples):
        run = {}
        for k, values in grid.items():
            nums = [v for v in values if _is_number(v)]
            if len(nums) != len(values):
                run[k] = values[int(rng.integers(len(values)))]
            else:
                run[k] = round(float(rng.uniform(min(nums), max(nums))), 9)
        run.setdefault("seed", int(rng.integers(1 << 31)))
        runs.append(run)
    return runs


@dataclass(frozen=True)
class Job:
    """One run: a scenario and its overrides; ``figures`` a folder for its plots, drawn by ``plot``
    (a module-level function, so that the job pickles: ``plot(result, scenario, folder, suffix)``);
    ``images``: through the image pipeline (rendered frames, the real tracker and pose), not the
    projected dots."""

    scenario: str
    params: dict
    figures: str | None = None
    plot: Callable | None = None
    images: bool = False
    labels: dict = field(default_factory=dict)  # columns of its own (a tolerance run's task, sample, draws)

    def sets(self) -> list[str]:
        return [f"{k}={json.dumps(v)}" for k, v in self.params.items()]

    def cell(self, key: str) -> str:
        """The run's cell in a results table: a label, ``scenario``, ``set`` (every override, as
        JSON) or one varied key's value, as JSON: compared as written, so 1e-05 matches 1e-05."""
        if key in self.labels:
            v = self.labels[key]
            return v if isinstance(v, str) else _cell(v) if isinstance(v, float) else json.dumps(v)
        if key == "scenario":
            return self.scenario
        if key == "set":
            return json.dumps(self.params, sort_keys=True)
        if key == "pipeline":
            return IMAGES if self.images else FEATURES
        return json.dumps(self.params[key])


@dataclass(frozen=True)
class Outcome:
    """What one run gave: the displacements (tx_mm … rz_deg; None when the run never started), how
    it ended, and how many of its iterations had no inverse-geometric solution."""

    status: str
    converged: bool = False
    iterations: int = 0
    achieved: tuple[float, ...] | None = None
    desired: tuple[float, ...] | None = None
    unreachable_iterations: int = 0
    error_mm: float = math.nan  # the true distance from the goal (true arm, true e_M_o)
    error_deg: float = math.nan

    @classmethod
    def of(cls, r) -> "Outcome":
        """From a loop result."""
        return cls(
            r.status,
            r.converged,
            r.iterations,
            None if r.achieved is None else tuple(map(float, r.achieved)),
            None if r.desired is None else tuple(map(float, r.desired)),
            r.unreachable_iterations,
            *map(float, r.true_error),
        )

    def cells(self) -> dict[str, str]:
        nan = (math.nan,) * 6
        values = [*(self.achieved or nan), *(self.desired or nan)]
        out = {k: _cell(v) for k, v in zip(OUTCOME[:12], values, strict=True)}
        return {
            **out,
            "iterations": str(self.iterations),
            "converged": str(self.converged),
            "status": self.status,
            "unreachable_iterations": str(self.unreachable_iterations),
            "error_mm": _cell(self.error_mm),
            "error_deg": _cell(self.error_deg),
        }

    @classmethod
    def from_cells(cls, row: dict[str, str]) -> "Outcome":
        """Read back from results.csv; a row that does not parse is a ValueError."""

        def axes(prefix: str) -> tuple[float, ...] | None:
            values = tuple(float(row[f"{prefix}{a}"] or "nan") for a in AXES)
            return None if all(math.isnan(v) for v in values) else values

        if row.get("converged") not in ("True", "False") or not row.get("status"):
            raise ValueError("not a finished row")
        return cls(
            row["status"],
            row["converged"] == "True",
            int(row["iterations"]),
            axes(""),
            axes("desired_"),
            int(row.get("unreachable_iterations") or 0),
            float(row.get("error_mm") or "nan"),
            float(row.get("error_deg") or "nan"),
        )


def check_values(scenario: str, grid: dict[str, list]) -> None:
    """Every varied value must make a valid scenario: checked before any run starts, one key at a
    time (each distinct value, or only the smallest and largest of more than 1000 numbers: the
    schema's bounds are intervals). The first that does not is a VservoError naming it."""
    for key, values in grid.items():
        distinct = list({json.dumps(v, sort_keys=True): v for v in values}.values())
        if len(distinct) > 1000 and all(_is_number(v) for v in distinct):
            distinct = [min(distinct), max(distinct)]
        for v in distinct:
            try:
                load_scenario(scenario, [f"{key}={json.dumps(v)}"])
            except VservoError as e:
                raise VservoError(f"--vary {key}={json.dumps(v)}: {e}") from None


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def run_one(job: Job) -> Outcome:
    """One run; a failure is an outcome with its status, never an exception."""
    try:
        sc = load_scenario(job.scenario, job.sets())
        r = run(sc, images=job.images)
        if job.figures and job.plot is not None:
            job.plot(r, sc, Path(job.figures), f"-{sc.name}")
        return Outcome.of(r)
    except VservoError as e:
        return Outcome(f"error: {e}"[:200])
    except Exception as e:  # the sweep records the failure and goes on
        return Outcome(f"error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:200])


def run_many(jobs: list[Job]) -> list[Outcome]:
    """Several runs in one task (Dask)."""
    return [run_one(j) for j in jobs]


@dataclass
class ResultStore:
    """results.csv: one row per finished run, rewritten atomically after each, read back to resume.

    ``keys`` are the columns that say which run a row is (see `Job.cell`); a row read back is
    matched to its run by value (1e-05, 0.00001 and 1.0e-5 are one run). Rows stay in the order of
    ``jobs`` whatever order they finish in, so that a sweep resumed after an interruption writes the
    same file as one that ran straight through. A row that does not read back whole (a last line cut
    short, a missing cell) is run again; a file that is not a results table is refused.
    """

    path: Path
    keys: list[str]
    jobs: list[Job]
    extra: list[str] = field(default_factory=list)  # columns after the keys that do not identify a run

    def __post_init__(self):
        self.rows: dict[tuple[str, ...], Outcome] = {}
        self.read_cells: dict[tuple[str, ...], list[str]] = {}  # a row's key and extra cells, as read
        self.written = -math.inf
        if self.path.exists():
            self._read()

    def _read(self) -> None:
        try:
            text = self.path.read_text(encoding="utf-8")
            lines = text.splitlines(keepends=True)
            if lines and not lines[-1].endswith("\n"):  # cut short while written by another tool
                lines.pop()
            reader = csv.DictReader(lines)
            header = reader.fieldnames or []
            rows = list(reader)
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise VservoError(
                f"{self.path}: not a results table ({e}); move it away or use another --out"
            ) from None
        if header[: len(self.keys)] != self.keys:
            raise VservoError(
                f"{self.path}: made by a sweep over {header[: len(self.keys)]}, not {self.keys}; use another --out"
            )
        if not set(OUTCOME) <= set(header):
            raise VservoError(
                f"{self.path}: not a results table (no {', '.join(sorted(set(OUTCOME) - set(header)))} column)"
            )
        for r in rows:
            if None in r or None in r.values():  # too many or too few cells
                continue
            with contextlib.suppress(ValueError, TypeError, KeyError):
                cells = [r[k] for k in self.keys]
                self.rows[_canonical(cells)] = Outcome.from_cells(r)
                self.read_cells[_canonical(cells)] = [*cells, *(r.get(c) or "" for c in self.extra)]

    def extend(self, jobs: list[Job]) -> None:
        """More runs to make (those it has already are not added twice)."""
        known = {self._id(j) for j in self.jobs}
        for j in jobs:
            if self._id(j) not in known:
                known.add(self._id(j))
                self.jobs.append(j)

    def _id(self, job: Job) -> tuple[str, ...]:
        return _canonical([job.cell(k) for k in self.keys])

    def done(self, job: Job) -> bool:
        return self._id(job) in self.rows

    def outcome(self, job: Job) -> Outcome:
        return self.rows[self._id(job)]

    def add(self, job: Job, outcome: Outcome) -> None:
        """Keep a run's outcome; the file is rewritten at most every FLUSH_S seconds (and by flush)."""
        self.rows[self._id(job)] = outcome
        if time.monotonic() - self.written >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        self._write()
        self.written = time.monotonic()

    def _write(self) -> None:
        order = {self._id(j): i for i, j in enumerate(self.jobs)}
        jobs = {self._id(j): j for j in self.jobs}
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([*self.keys, *self.extra, *OUTCOME])
        for key, outcome in sorted(self.rows.items(), key=lambda kv: order.get(kv[0], len(order))):
            cells, job = outcome.cells(), jobs.get(key)
            if job is not None:
                head = [job.cell(k) for k in self.keys]
                head += [job.cell(c) if c in job.labels or c in job.params else "" for c in self.extra]
            else:
                head = self.read_cells[key]
            w.writerow([*head, *(cells[k] for k in OUTCOME)])
        write_text(self.path, buf.getvalue())


def _canonical(cells: list[str]) -> tuple[str, ...]:
    """Cells as values: numbers as floats (1, 1.0 and 1e0 are one value), JSON re-written sorted."""

    def as_floats(v):
        if isinstance(v, list):
            return [as_floats(x) for x in v]
        if isinstance(v, dict):
            return {k: as_floats(x) for k, x in v.items()}
        return float(v) if _is_number(v) else v

    out = []
    for c in cells:
        try:
            out.append(json.dumps(as_floats(json.loads(c)), sort_keys=True))
        except ValueError:
            out.append(c)
    return tuple(out)


def _cell(v: float) -> str:
    """Shortest text that reads back as the same float: a resumed run is the run."""
    return "" if math.isnan(v) else repr(float(v))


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
    results = _dask(todo, workers, scheduler) if executor == "dask" else _local(todo, workers)
    try:
        for job, outcome in results:
            store.add(job, outcome)
            if on_done:
                on_done(job, outcome)
    finally:  # interrupted or not, the workers are stopped and what finished is on disk
        results.close()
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
                    n_workers=max(workers, 1), threads_per_worker=1, processes=True, dashboard_address=None
                )
            client = Client(cluster)
    except (OSError, TimeoutError) as e:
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
    made = execute(store, workers, executor, scheduler, on_done)
    write_meta(store.path, [], parameters)
    return {
        "runs": len(store.jobs),
        "made": made,
        "resumed": already,
        "not_converged": sum(not o.converged for o in store.rows.values()),
    }
