"""Shared fixtures: the public ViSP image set, and a way to run the real `vservo` command."""

import contextlib
import subprocess
import sys
from pathlib import Path

import pytest

VISP_IMAGES = Path("/usr/share/visp-images-data/ViSP-images")


@pytest.fixture(scope="session")
def visp_images() -> Path:
    """ViSP's image set from Debian's visp-images-data; tests skip when it is absent."""
    if not (VISP_IMAGES / "calibration" / "grid36-01.pgm").exists():
        pytest.skip("ViSP image set absent: apt-get install -y visp-images-data")
    return VISP_IMAGES


def run_vservo(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the installed command line as a user would, capturing its output."""
    return subprocess.run(
        [sys.executable, "-m", "vservo_cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


@pytest.fixture(params=["compiled", "python"])
def backend(request) -> str:
    """Runs a test on each backend of the kernels: the compiled one (skipped where it was not built)
    and its NumPy reference."""
    from vservo_cli import kernels

    if request.param not in kernels.available():
        pytest.skip("the compiled kernels are not built")
    with kernels.using(request.param):
        yield request.param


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
