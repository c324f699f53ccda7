"""What several test modules share: the real `vservo` command run as a user runs it, Ctrl-C sent to
it as a terminal sends it, and a small filesystem of its own."""

import contextlib
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HANG_GUARD_S = 3600  # a guard against a hang only: no test passes or fails on the machine's speed
# a tracks table of two dots in one frame
TRACKS = b"frame,t,dot,u,v,area,status\n0,0.0,0,100.5,80.25,30,tracked\n0,0.0,1,200,80,30,tracked\n"
# a feature-level report without its Monte Carlo parts: what an interrupted or repeated report must equal
QUICK_REPORT = ["--workers", "2", "--tolerance-samples", "0", "--band-samples", "0", "--pipeline", "features", "--repeats", "2",
                "--law-runs", "2"]


def read_csv(path: Path) -> list[dict]:
    """A CSV table's rows, as dicts of strings."""
    with open(path) as f:
        return list(csv.DictReader(f))


def run_vservo(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the installed command line as a user would, capturing its output."""
    return subprocess.run(
        [sys.executable, "-m", "vservo_cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=HANG_GUARD_S,
    )


def interrupt(args: list, ready, twice: bool, delay: float) -> subprocess.CompletedProcess:
    """Start `vservo ARGS` in its own process group, wait until ``ready()`` and ``delay`` more
    seconds, send SIGINT to the group (twice 50 ms apart if ``twice``); the process must be gone
    within 5 s."""
    cmd = [sys.executable, "-m", "vservo_cli", *map(str, args)]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.time() + HANG_GUARD_S
    while time.time() < deadline and not ready() and proc.poll() is None:
        time.sleep(0.02)
    time.sleep(delay)
    sent = time.time()
    with_group = proc.poll() is None
    if with_group:
        os.killpg(proc.pid, signal.SIGINT)
        if twice:
            time.sleep(0.05)
            os.killpg(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"vservo {args[0]} still running 5 s after Ctrl-C")
    assert time.time() - sent < 5
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def assert_interrupted(r: subprocess.CompletedProcess) -> None:
    """Exit 130 and one line on stderr saying what was kept: no traceback of the parent or a worker."""
    assert r.returncode == 130, r.stderr
    assert r.stderr.startswith("vservo: interrupted") and r.stderr.count("\n") == 1, r.stderr


@contextlib.contextmanager
def tmpfs(folder: Path, options: str):
    """A filesystem of its own at ``folder`` (a tmpfs mounted with ``options``, e.g. ``size=2m`` or
    ``ro,size=1m``), unmounted after; the test is skipped where mounting needs rights it lacks."""
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", folder], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", folder], check=True)
