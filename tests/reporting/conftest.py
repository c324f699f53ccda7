"""The report the report's tests read, made once per test run whatever the number of workers: the one
in reports/paper/ when it was made of this very code (CI's main job has just made it; a fresh clone
has the committed one), else one made here, with few tolerance and band samples, by the first worker
that needs it while the others wait for it."""

import fcntl
import json
import os
from pathlib import Path

import pytest

from tests.helpers import QUICK_REPORT, run_vservo

COMMITTED = Path(__file__).resolve().parents[2] / "reports" / "paper"


def _of_this_code(folder: Path) -> bool:
    """Whether the report in ``folder`` is whole and was made of this code, its data and its own
    parameters (its runs' content digest)."""
    from vservo_cli.reporting.report import content_digest

    try:
        meta = json.loads((folder / "runs.meta.json").read_text())
    except (OSError, ValueError):
        return False
    return (folder / "report.html").is_file() and meta.get("content") == content_digest(meta.get("parameters", {}))


def _made_once(tmp_path_factory, name: str, args: list[str]) -> Path:
    """`vservo report ARGS` into a folder all of this run's workers share, made by the first to ask."""
    base = tmp_path_factory.getbasetemp()  # an xdist worker's lies in its run's folder; a lone run's is its own
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    out = shared / name / "paper"
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # the others wait here while the first makes it
        if not _of_this_code(out):
            r = run_vservo("report", "--out", out, *args)
            assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="session")
def whole_report(tmp_path_factory) -> Path:
    """The report as the README's main job makes it (the tables through the image pipeline); read only.
    VSERVO_REPORT may name another one made of this code."""
    named = os.environ.get("VSERVO_REPORT")
    if named:
        assert _of_this_code(Path(named)), f"VSERVO_REPORT={named}: no report of this code there"
        return Path(named)
    if _of_this_code(COMMITTED):
        return COMMITTED
    return _made_once(tmp_path_factory, "whole", ["--workers", "2", "--tolerance-samples", "2", "--band-samples", "2",
                                                  "--law-runs", "3"])


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory) -> Path:
    """A feature-level report, straight through: what the interrupted and the repeated ones must equal."""
    return _made_once(tmp_path_factory, "quick", QUICK_REPORT)
