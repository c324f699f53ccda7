"""Ctrl-C, as a terminal sends it (SIGINT to the whole process group, once or twice): exit 130 within
5 s with one line, no partial file, and the same command again finishes to what a straight run gives."""

import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import assert_interrupted, interrupt, run_vservo


def leftovers(folder: Path) -> list[str]:
    """Temporary files of atomic writes, or staging folders, anywhere below ``folder``."""
    return [str(p) for p in folder.rglob("*") if p.name.endswith((".tmp", ".partial"))]


# 9 × 2 × 40 = 720 runs: two to three seconds on two workers through the compiled loop, long enough
# for an interrupt to find runs still to make
SWEEP = ["sweep", "paper-table2-rot", "--vary", "camera_error=-0.2:0.2:0.05", "--vary", "pixel_noise=0,0.3",
         "--vary", "seed=" + ",".join(map(str, range(1, 41)))]  # fmt: skip


@pytest.fixture(scope="module")
def straight_sweep(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("straight") / "sweep"
    r = run_vservo(*SWEEP, "--workers", "2", "--out", out)
    assert r.returncode == 0, r.stderr
    return out / "results.csv"


@pytest.mark.slow
@pytest.mark.parametrize("seed,twice", [(1, False), (2, True)])
def test_sweep_interrupted(straight_sweep, tmp_path, twice, seed):
    """At a random moment (one run or more made), single or double: 130, whole rows, then resumed."""
    out = tmp_path / "sweep"
    results = out / "results.csv"
    delay = random.Random(seed).uniform(0.0, 1.5)
    r = interrupt([*SWEEP, "--workers", "2", "--out", out], results.exists, twice, delay)
    if r.returncode == 0:  # finished before the interrupt arrived: nothing to resume
        assert results.read_text() == straight_sweep.read_text()
        return
    assert_interrupted(r)
    assert not leftovers(tmp_path)
    kept = results.read_text().splitlines()
    assert 2 <= len(kept) and set(kept) <= set(straight_sweep.read_text().splitlines())
    again = run_vservo(*SWEEP, "--workers", "2", "--out", out)
    assert again.returncode == 0, again.stderr
    assert results.read_text() == straight_sweep.read_text()


@pytest.mark.slow
def test_dask_sweep_interrupted(straight_sweep, tmp_path):
    """On a local Dask cluster too: its nannies restart no worker, nothing waits at exit."""
    pytest.importorskip("distributed")
    out = tmp_path / "sweep"
    results = out / "results.csv"
    r = interrupt([*SWEEP, "--executor", "dask", "--workers", "2", "--out", out], results.exists, True, 0.2)
    assert_interrupted(r)
    again = run_vservo(*SWEEP, "--workers", "2", "--out", out)
    assert again.returncode == 0, again.stderr
    assert results.read_text() == straight_sweep.read_text()


TOLERANCE = ["tolerance", "paper-table2-trans", "--samples", "2", "--max-samples", "2", "--budget-runs", "20",
             "--only", "camera", "--only", "rig"]


@pytest.fixture(scope="module")
def straight_tolerance(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("straight") / "tolerance"
    assert run_vservo(*TOLERANCE, "--workers", "2", "--out", out).returncode == 0
    return out


@pytest.mark.slow
@pytest.mark.parametrize("twice", [True])
def test_tolerance_interrupted(straight_tolerance, tmp_path, twice):
    """`vservo tolerance` interrupted keeps its finished runs and, run again, writes what a straight
    run writes."""
    straight = straight_tolerance
    out = tmp_path / "cut"
    r = interrupt([*TOLERANCE, "--workers", "2", "--out", out], (out / "results.csv").exists, twice, 0.3)
    assert_interrupted(r)
    assert not leftovers(tmp_path) and not (out / "tolerance.md").exists()
    again = run_vservo(*TOLERANCE, "--workers", "2", "--out", out)
    assert again.returncode == 0, again.stderr
    for name in ("results.csv", "sensitivity.csv", "budget.csv"):
        assert (out / name).read_text() == (straight / name).read_text(), name


@pytest.fixture
def cluster(tmp_path):
    """A `dask scheduler` and two `dask worker` processes started apart on 127.0.0.1, as on a
    cluster's nodes (no nanny: a worker killed stays dead); yields the scheduler's address and the
    workers' processes, and stops them all."""
    pytest.importorskip("distributed")
    from distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    where = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(where)], **quiet)]  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not where.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(where.read_text())["address"]
        workers = [subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"], **quiet)
                   for _ in range(2)]  # fmt: skip
        procs += workers
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in procs:
            p.kill()
            p.wait()


@pytest.mark.slow
def test_a_tolerance_study_on_a_dask_cluster_survives_a_killed_worker(straight_tolerance, cluster, tmp_path):
    """`vservo tolerance --executor dask --scheduler ADDR` on a scheduler and two workers of their own,
    one of them killed (SIGKILL) once the study's first runs are in: the study completes on the
    other, every run once in results.csv, and its files are the local executor's, run for run."""
    address, workers = cluster
    out = tmp_path / "tolerance"
    results = out / "results.csv"
    study = subprocess.Popen([sys.executable, "-m", "vservo_cli", *TOLERANCE, "--executor", "dask", "--scheduler",
                              address, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 300
    while study.poll() is None and time.monotonic() < deadline and not (results.exists() and
                                                                        len(results.read_text().splitlines()) > 20):  # fmt: skip
        time.sleep(0.1)
    assert study.poll() is None, "the study ended before a worker could be killed"
    workers[0].kill()
    workers[0].wait()
    _, err = study.communicate(timeout=900)
    assert study.returncode == 0, err
    rows = results.read_text().splitlines()
    assert len(rows) == len(set(rows)) == len((straight_tolerance / "results.csv").read_text().splitlines())
    for name in ("results.csv", "sensitivity.csv", "budget.csv"):
        assert (out / name).read_text() == (straight_tolerance / name).read_text(), name


SYNTH = ["synth", "paper-table2-trans", "--format", "ros1"]


@pytest.fixture(scope="module")
def straight_synth(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("straight") / "synth"
    assert run_vservo(*SYNTH, "--out", out).returncode == 0
    return out


@pytest.mark.slow
@pytest.mark.parametrize("twice", [False, True])
def test_synth_interrupted(straight_synth, tmp_path, twice):
    """`vservo synth` interrupted mid-run leaves nothing (not even the folder it made); run again it
    writes the same truth as a straight run."""
    args, straight = SYNTH, straight_synth
    out = tmp_path / "cut"

    def writing() -> bool:  # the recording holds its first frames and is still growing
        return any(p.stat().st_size > 1_000_000 for p in out.glob(".synth-*.partial/recording.bag"))

    r = interrupt([*args, "--out", out], writing, twice, 0.0)
    assert_interrupted(r)
    assert not out.exists() and not leftovers(tmp_path)
    again = run_vservo(*args, "--out", out)
    assert again.returncode == 0, again.stderr
    for name in ("truth_poses.csv", "truth_joints.csv", "pantilt.csv", "camera.yaml", "rig.yaml"):
        assert (out / name).read_text() == (straight / name).read_text(), name
    assert (out / "recording.bag").stat().st_size == (straight / "recording.bag").stat().st_size


def _children(pid: int) -> set[int]:
    """The processes ``pid`` started, and theirs (from /proc: Linux)."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            kids = (task / "children").read_text().split() if (task / "children").exists() else []
            new = {int(k) for k in kids} - out
            out |= new
            todo += list(new)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize(
    "executor,how", [("local", signal.SIGKILL), ("local", signal.SIGTERM), ("dask", signal.SIGKILL)]
)
def test_workers_die_with_their_parent(tmp_path, executor, how):
    """A sweep's parent killed (SIGKILL: it can clean nothing up) or terminated (SIGTERM, as a
    service manager stops it: handled like Ctrl-C): no worker runs on under pid 1, and nothing but
    vservo's own lines on stderr (no "leaked semaphore" from the resource tracker left behind)."""
    if executor == "dask":
        pytest.importorskip("distributed")
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "vservo_cli", *SWEEP, "--executor", executor, "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (len(_children(proc.pid)) >= 2 and (out / "results.csv").exists()):
        time.sleep(0.05)  # the workers up and running (one killed while it starts may print its own end)
    workers = _children(proc.pid)
    assert len(workers) >= 2, "the sweep started no workers"
    proc.send_signal(how)
    _, stderr = proc.communicate(timeout=10)
    gone = time.time() + 5
    while time.time() < gone and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not [w for w in workers if _alive(w)], "workers outlived their parent"
    assert all(line.startswith("vservo") or not line.strip() for line in stderr.splitlines()), stderr
    if how == signal.SIGTERM:
        assert proc.returncode == 130 and stderr.startswith("vservo: interrupted"), stderr


@pytest.mark.slow
def test_a_second_sweep_on_the_same_folder_is_refused_at_once(tmp_path):
    """Two sweeps on one --out would make every run twice: the second is exit 2 naming the first's pid."""
    out = tmp_path / "sweep"
    long = ["sweep", "paper-table2-rot", "--vary", "camera_error=-0.3:0.3:0.0002", "--workers", "1", "--out", str(out)]
    cmd = [sys.executable, "-m", "vservo_cli", *long]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (tmp_path / ".sweep.lock").exists():
            time.sleep(0.05)
        started = time.time()
        second = run_vservo(*long)
        assert second.returncode == 2 and time.time() - started < 10, second.stderr
        assert f"in use by another vservo (pid {first.pid})" in second.stderr, second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=30)
    assert not (tmp_path / ".sweep.lock").exists()


@pytest.mark.slow
def test_track_overlay_interrupted_says_what_it_kept(tmp_path, visp_images):
    """Ctrl-C while `track --overlay` draws: exit 130, one line giving the overlay frames kept (as
    many as are in the folder, each whole) and saying no table was written."""
    overlay = tmp_path / "ov"
    args = ["track", visp_images / "mire-2" / "image.%04d.pgm", "--target", "mire2",
            "--init", Path(__file__).resolve().parents[2] / "calib" / "mire2-init.csv",
            "--out", tmp_path / "t.csv", "--overlay", overlay]  # fmt: skip
    r = interrupt(args, lambda: len(list(overlay.glob("frame_*.png"))) >= 20, False, 0.2)
    assert_interrupted(r)
    drawn = sorted(overlay.glob("frame_*.png"))
    assert f"; {len(drawn)} overlay frames kept in {overlay}; no tracks written" in r.stderr, r.stderr
    assert len(drawn) >= 20 and not (tmp_path / "t.csv").exists() and not leftovers(tmp_path)


@pytest.mark.slow
def test_a_sigterm_at_any_moment_ends_with_a_documented_code(tmp_path):
    """SIGTERM to `vservo sweep` at 20 moments spread over its run and just past its end: every exit
    is 0 (it had finished: the signal changes nothing), 1 (its runs did not converge) or 130 (it
    stopped), never a death by the signal (-15) or a fatal error of the interpreter's teardown."""
    args = [sys.executable, "-m", "vservo_cli", "sweep", "paper-table2-trans", "--vary", "seed=1,2", "--vary",
            "max_iterations=40", "--workers", "1"]  # fmt: skip
    start = time.monotonic()
    whole = subprocess.run([*args, "--out", str(tmp_path / "whole")], capture_output=True, text=True)
    length = time.monotonic() - start
    assert whole.returncode in (0, 1), whole.stderr
    codes = []
    for k in range(20):
        p = subprocess.Popen([*args, "--out", str(tmp_path / f"s{k}")], stderr=subprocess.PIPE, text=True)
        time.sleep(length * (0.3 + 0.85 * k / 19))  # from mid-run to past the end
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
        assert "Fatal Python error" not in err and "Traceback" not in err, err
        codes.append(p.returncode)
    assert set(codes) <= {0, 1, 130}, codes
