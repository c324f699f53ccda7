"""Shared fixtures: the public ViSP image set and the kernels' backends (shared helpers: helpers.py)."""

from pathlib import Path

import pytest

VISP_IMAGES = Path("/usr/share/visp-images-data/ViSP-images")


@pytest.fixture(scope="session")
def visp_images() -> Path:
    """ViSP's image set from Debian's visp-images-data; tests skip when it is absent."""
    if not (VISP_IMAGES / "calibration" / "grid36-01.pgm").exists():
        pytest.skip("ViSP image set absent: apt-get install -y visp-images-data")
    return VISP_IMAGES


@pytest.fixture(params=["compiled", "python"])
def backend(request) -> str:
    """Runs a test on each backend of the kernels: the compiled one (skipped where it was not built)
    and its NumPy reference."""
    from vservo_cli import kernels

    if request.param not in kernels.available():
        pytest.skip("the compiled kernels are not built")
    with kernels.using(request.param):
        yield request.param


