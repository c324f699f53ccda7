"""Sweeps: grids, resumption after a kill, Dask against local processes, failures as rows."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import read_csv, run_vservo
from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.sweep.grid import grid_runs, parse_vary, sample_runs


def test_lists_and_ranges_parse():
    """Ranges include their end; lists keep brackets whole; several --vary make a product."""
    grid = parse_vary(
        ["camera_error=-0.4:0.4:0.2", "q0=[0,0,0,0,0.5,0],[0.1,0,0,0,0.5,0]", "pantilt_control=true,false"]
    )
    assert grid["camera_error"] == [-0.4, -0.2, 0.0, 0.2, 0.4]
    assert grid["q0"] == [[0, 0, 0, 0, 0.5, 0], [0.1, 0, 0, 0, 0.5, 0]]
    assert grid["pantilt_control"] == [True, False]
    runs = grid_runs(grid)
    assert len(runs) == 20 and runs[0] == {
        "camera_error": -0.4,
        "q0": [0, 0, 0, 0, 0.5, 0],
        "pantilt_control": True,
    }
    draws = sample_runs(parse_vary(["camera_error=-0.2:0.2:0.1"]), 50, seed=3)
    assert len(draws) == 50 and all(-0.2 <= d["camera_error"] <= 0.2 for d in draws)
    assert draws == sample_runs(parse_vary(["camera_error=-0.2:0.2:0.1"]), 50, seed=3)
    for bad in (["camera_error=0.4:-0.4:0.1"], ["camera_error=0:1:0"], ["camera_error="], ["=1"]):
        with pytest.raises(VservoError):
            parse_vary(bad)


def kill_once_written(args: list, table: Path, rows: int) -> int:
    """Run `vservo ARGS`, SIGKILL its process group once ``table`` holds ``rows`` rows; returns how
    many rows it kept."""
    cmd = [sys.executable, "-m", "vservo_cli", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    wait_rows(table, rows)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return len(read_csv(table))


def wait_rows(table: Path, rows: int) -> None:
    deadline = time.time() + 120
    while time.time() < deadline and not (table.exists() and len(read_csv(table)) >= rows):
        time.sleep(0.05)


# 13 × 6 × 5 = 390 runs: long enough on one worker (three seconds of runs through the compiled loop,
# on an idle core) that a kill after the first write of results.csv (at most once a second) finds
# runs still to make
SWEEP = [
    "sweep",
    "paper-table2-rot",
    "--vary",
    "camera_error=-0.3:0.3:0.05",
    "--vary",
    "pixel_noise=0,0.1,0.2,0.3,0.45,0.6",
    "--vary",
    "seed=1,2,3,4,5",
]
SWEEP_RUNS = 390


@pytest.mark.slow
def test_interrupted_sweep_resumes_to_the_same_results(tmp_path):
    """A sweep killed mid-way keeps its finished runs; the same command again runs only the missing
    ones, and the file equals that of a sweep that ran straight through."""
    whole = run_vservo(*SWEEP, "--workers", "2", "--out", tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    assert len(read_csv(tmp_path / "whole" / "results.csv")) == SWEEP_RUNS
    results = tmp_path / "cut" / "results.csv"
    kept = kill_once_written([*SWEEP, "--workers", "1", "--out", tmp_path / "cut"], results, 3)
    assert 3 <= kept < SWEEP_RUNS
    again = run_vservo(*SWEEP, "--workers", "2", "--out", tmp_path / "cut", "--json")
    assert again.returncode == 0, again.stderr
    assert f'"made": {SWEEP_RUNS - kept}' in again.stdout
    assert results.read_text() == (tmp_path / "whole" / "results.csv").read_text()


@pytest.mark.slow
def test_dask_and_local_executors_give_identical_results(tmp_path):
    """A local Dask cluster of 2 workers and local processes give the same results.csv."""
    pytest.importorskip("distributed")
    args = ["sweep", "paper-table2-trans", "--vary", "camera_error=0,0.2", "--vary", "seed=1,2"]
    local = run_vservo(*args, "--out", tmp_path / "local")
    dask = run_vservo(*args, "--executor", "dask", "--workers", "2", "--out", tmp_path / "dask")
    assert local.returncode == 0 and dask.returncode == 0, dask.stderr
    assert (tmp_path / "local" / "results.csv").read_text() == (tmp_path / "dask" / "results.csv").read_text()


@pytest.mark.slow
def test_a_failing_run_is_a_row(tmp_path):
    """A run that fails (the head turned away: the target is never seen) is a row with its status;
    the others are fine."""
    r = run_vservo("sweep", "paper-table2-rot", "--vary", "pantilt0=[0,0],[1.5,0]", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    rows = read_csv(tmp_path / "results.csv")
    assert rows[0]["status"] == "converged"
    assert rows[1]["status"] == "target-lost" and rows[1]["converged"] == "False"


def test_a_value_a_run_would_refuse_is_refused_before_any_run(tmp_path):
    """q0 of the wrong length is refused as replay refuses it (exit 2 naming it), before any run;
    the same value written twice (0.1, 1e-1) is one run."""
    r = run_vservo("sweep", "paper-table2-rot", "--vary", "q0=[0,0,0,0,0.5,0],[0,0,0]", "--out", tmp_path / "a")
    assert r.returncode == 2 and "--vary q0=[0, 0, 0]: paper-table2-rot: q0 has 3 values; gantry6 has 6 joints" in r.stderr
    assert not (tmp_path / "a" / "results.csv").exists()
    r = run_vservo("sweep", "paper-table2-rot", "--vary", "camera_error=0.1,0.1,1e-1", "--out", tmp_path / "b", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["runs"] == 1, r.stderr
    assert len(read_csv(tmp_path / "b" / "results.csv")) == 1


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,needle",
    [
        (["--vary", "camera_eror=0.1"], "camera_eror: unknown key"),
        (["--vary", "camera_error=0.4:0:0.1"], "the range is empty"),
        (
            ["--vary", "camera_error=0.1", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"],
            "cannot reach the Dask scheduler",
        ),
    ],
)
def test_sweep_bad_input(tmp_path, args, needle):
    """An unknown key, an empty range and an unreachable scheduler: exit 2, one line."""
    if "dask" in args:
        pytest.importorskip("distributed")
    r = run_vservo("sweep", "paper-table2-trans", *args, "--out", tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_monte_carlo_over_intrinsics_and_rig(tmp_path):
    """--samples draws runs within the --vary ranges (a rig coordinate picked by its index), each with
    its own seed; the same draw again finds them all done."""
    args = [
        "sweep",
        "paper-table2-rot",
        "--samples",
        "6",
        "--seed",
        "4",
        "--vary",
        "camera_error=-0.2:0.2:0.1",
        "--vary",
        "rig_error.pt_M_m.t.0=-0.02:0.02:0.01",
        "--out",
        tmp_path,
    ]
    r = run_vservo(*args)
    assert r.returncode == 0, r.stderr
    rows = read_csv(tmp_path / "results.csv")
    assert len(rows) == 6 and list(rows[0])[:3] == ["camera_error", "rig_error.pt_M_m.t.0", "seed"]
    assert all(
        -0.2 <= float(x["camera_error"]) <= 0.2 and -0.02 <= float(x["rig_error.pt_M_m.t.0"]) <= 0.02
        for x in rows
    )
    assert len({x["seed"] for x in rows}) == 6 and all(x["status"] == "converged" for x in rows)
    again = run_vservo(*args, "--json")
    assert '"made": 0' in again.stdout


def test_a_results_table_of_an_older_vservo_resumes(tmp_path):
    """A results.csv written before the missed_frames and mistaken_features columns, the path
    measures and the true displacement is read (those unknown, empty cells) and written back with
    the columns."""
    from vservo_cli.experiment.sweep.jobs import AXES, OUTCOME, PATH, Job, Outcome
    from vservo_cli.experiment.sweep.store import ResultStore

    job = Job("paper-table2-trans", {"camera_error": 0.2})
    true = [f"true_{a}" for a in AXES]
    old = [c for c in OUTCOME if c not in ("missed_frames", "mistaken_features", *PATH, *true)]
    cells = Outcome("converged", True, 12, (1.0,) * 6, (2.0,) * 6, 0, 0.5, 0.1, None).cells()
    (tmp_path / "results.csv").write_text(
        ",".join(["scenario", "camera_error", *old]) + "\n"
        + ",".join(["paper-table2-trans", "0.2", *(cells[c] for c in old)]) + "\n"
    )
    store = ResultStore(tmp_path / "results.csv", ["scenario", "camera_error"], [job])
    outcome = store.outcome(job)
    assert store.done(job) and outcome.missed_frames is None is outcome.mistaken_features and outcome.iterations == 12
    store.flush()
    header, row = (tmp_path / "results.csv").read_text().splitlines()
    assert header.endswith(",missed_frames,mistaken_features," + ",".join([*PATH, *true]))
    assert row.endswith("," * (2 + len(PATH) + len(true)))
    assert math.isnan(store.outcome(job).path.retreat_mm) and store.outcome(job).true_achieved is None


def test_a_row_read_back_takes_its_runs_cells_once_the_run_joins(tmp_path):
    """A row read from results.csv with no run of the sweep behind it is written back as read (its
    value as written, 0.00001, its label); once a run of that key joins (a design grown), the row
    is written with the run's cells (1e-05, the run's label), not the line kept from before."""
    from vservo_cli.experiment.sweep.jobs import Job, Outcome
    from vservo_cli.experiment.sweep.store import ResultStore

    outcome = Outcome("converged", True, 3, (1.0,) * 6, (2.0,) * 6)
    path, keys = tmp_path / "results.csv", ["task", "sample", "x"]
    first = Job("s", {"x": 1e-05}, labels={"task": "t", "sample": "s1", "draws": "old"})
    store = ResultStore(path, keys, [first], ["draws"])
    store.add(first, outcome)
    store.flush()
    path.write_text(path.read_text().replace("1e-05", "0.00001"))
    other = Job("s", {"x": 2.0}, labels={"task": "t", "sample": "s0", "draws": "a"})
    store = ResultStore(path, keys, [other], ["draws"])
    store.add(other, outcome)
    store.flush()
    assert [line.split(",")[:4] for line in path.read_text().splitlines()[1:]] == [
        ["t", "s0", "2.0", "a"], ["t", "s1", "0.00001", "old"],
    ]  # fmt: skip
    store.extend([Job("s", {"x": 1e-05}, labels={"task": "t", "sample": "s1", "draws": "new"})])
    store.flush()
    assert [line.split(",")[:4] for line in path.read_text().splitlines()[1:]] == [
        ["t", "s0", "2.0", "a"], ["t", "s1", "1e-05", "new"],
    ]  # fmt: skip
