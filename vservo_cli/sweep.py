"""Parameter sweeps of a scenario: grids and Monte Carlo draws, run by local processes or on Dask,
into a results table that is written atomically after every run and resumed where it stopped.
"""

import csv
import io
import itertools
import json
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.errors import VservoError
from vservo_cli.io.atomic import write_text

AXES = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
OUTCOME = (*AXES, *(f"desired_{a}" for a in AXES), "iterations", "converged", "status")


def parse_values(text: str, key: str) -> list:
    """``v1,v2,...`` (each read as YAML) or an inclusive range ``start:stop:step``."""
    text = text.strip()
    if not text:
        raise VservoError(f"--vary {key}=: no value")
    if text.count(":") == 2 and not text.startswith("["):
        try:
            start, stop, step = (float(x) for x in text.split(":"))
        except ValueError:
            raise VservoError(f"--vary {key}={text}: a range is start:stop:step, three numbers") from None
        if step == 0 or (stop - start) / step < -1e-9:
            raise VservoError(f"--vary {key}={text}: the range is empty")
        n = math.floor((stop - start) / step + 1e-9) + 1
        return [round(start + i * step, 12) for i in range(n)]
    try:
        return [yaml.safe_load(v) for v in _split(text)]
    except yaml.YAMLError:
        raise VservoError(f"--vary {key}={text}: not a list of values") from None


def _split(text: str) -> list[str]:
    """Split on commas outside brackets, so that [0,0,1] stays one value."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    if any(not v.strip() for v in out):
        raise VservoError(f"--vary value list {text!r} has an empty item")
    return out


def parse_vary(items: list[str]) -> dict[str, list]:
    grid = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip():
            raise VservoError(f"--vary {item!r}: expected key=v1,v2,... or key=start:stop:step")
        grid[key.strip()] = parse_values(values, key.strip())
    return grid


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
            nums = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
            if len(nums) != len(values):
                run[k] = values[int(rng.integers(len(values)))]
            else:
                run[k] = round(float(rng.uniform(min(nums), max(nums))), 9)
        run.setdefault("seed", int(rng.integers(1 << 31)))
        runs.append(run)
    return runs


def key_of(params: dict) -> str:
    """A run's identity: its parameters, canonically."""
    return json.dumps(params, sort_keys=True)


def check_keys(scenario: str, runs: list[dict]) -> None:
    """Every varied key must be a key of the scenario: validated before any run starts."""
    from vservo_cli.scenario import load_scenario

    if runs:
        load_scenario(scenario, [f"{k}={json.dumps(v)}" for k, v in runs[0].items()])


def run_one(scenario: str, params: dict) -> dict:
    """One run of the sweep; a failure is a row with its status, never an exception."""
    from vservo_cli.loop import run
    from vservo_cli.scenario import load_scenario

    row = {**{k: math.nan for k in OUTCOME}, "iterations": 0, "converged": False}
    try:
        sc = load_scenario(scenario, [f"{k}={json.dumps(v)}" for k, v in params.items()])
        r = run(sc)
        row.update(dict(zip(AXES, map(float, r.achieved), strict=True)) if r.achieved is not None else {})
        if r.desired is not None:
            row.update({f"desired_{a}": float(v) for a, v in zip(AXES, r.desired, strict=True)})
        row.update(iterations=r.iterations, converged=r.converged, status=r.status)
    except Exception as e:  # the sweep records the failure and goes on
        row["status"] = f"error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:200]
    return row


def run_many(scenario: str, params: list[dict]) -> list[dict]:
    """Several runs in one task (Dask)."""
    return [run_one(scenario, p) for p in params]


@dataclass
class ResultStore:
    """results.csv: one row per finished run, rewritten atomically after each, read back to resume.

    Rows stay in the order of ``runs`` whatever order they finish in, so that a sweep resumed after
    an interruption writes the same file as one that ran straight through.
    """

    path: Path
    keys: list[str]
    runs: list[dict]

    def __post_init__(self):
        self.rows: dict[str, dict] = {}
        if self.path.exists():
            with open(self.path, newline="", encoding="utf-8") as f:
                reader = csv.DictReader(f)
                if reader.fieldnames and list(reader.fieldnames[: len(self.keys)]) != self.keys:
                    raise VservoError(
                        f"{self.path}: made by a sweep over {reader.fieldnames[: len(self.keys)]}, "
                        f"not {self.keys}; use another --out"
                    )
                for r in reader:
                    params = {k: yaml.safe_load(r[k]) for k in self.keys}
                    self.rows[key_of(params)] = r

    def done(self, params: dict) -> bool:
        return key_of(params) in self.rows

    def add(self, params: dict, outcome: dict) -> None:
        self.rows[key_of(params)] = {**{k: json.dumps(v) for k, v in params.items()}, **outcome}
        self._write()

    def _write(self) -> None:
        order = {key_of(p): i for i, p in enumerate(self.runs)}
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([*self.keys, *OUTCOME])
        for _, r in sorted(self.rows.items(), key=lambda kv: order.get(kv[0], len(order))):
            w.writerow([r[k] for k in self.keys] + [_cell(r.get(k)) for k in OUTCOME])
        write_text(self.path, buf.getvalue())


def _cell(v) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return "" if v is None else str(v)


def execute(
    scenario: str,
    runs: list[dict],
    store: ResultStore,
    workers: int,
    executor: str = "local",
    scheduler: str | None = None,
    on_done: Callable[[dict, dict], None] | None = None,
) -> int:
    """Run what the store lacks; returns how many runs were made. Rows are stored as runs finish."""
    todo = [p for p in runs if not store.done(p)]
    if not todo:
        return 0
    results = (
        _dask(scenario, todo, workers, scheduler) if executor == "dask" else _local(scenario, todo, workers)
    )
    for params, outcome in results:
        store.add(params, outcome)
        if on_done:
            on_done(params, outcome)
    return len(todo)


def _local(scenario: str, todo: list[dict], workers: int) -> Iterator[tuple[dict, dict]]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if workers <= 1:
        for p in todo:
            yield p, run_one(scenario, p)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_one, scenario, p): p for p in todo}
        try:
            for f in as_completed(futures):
                yield futures[f], f.result()
        except KeyboardInterrupt:
            for f in futures:
                f.cancel()
            raise


def _dask(
    scenario: str, todo: list[dict], workers: int, scheduler: str | None
) -> Iterator[tuple[dict, dict]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise VservoError("--executor dask needs Dask: pip install 'vservo[dask]'") from None
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler, timeout="5s")
        else:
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
        futures = {client.submit(run_many, scenario, chunk, pure=False): chunk for chunk in chunks}
        for f in as_completed(futures):
            yield from zip(futures[f], f.result(), strict=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
