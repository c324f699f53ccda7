"""The package's public API, as DESIGN's Python API promises it."""


def test_the_public_api_is_exported_and_costs_nothing_to_import():
    """Every name of vservo_cli.__all__ resolves; importing vservo_cli loads none of numpy, cv2, pinocchio."""
    import subprocess
    import sys

    import vservo_cli

    assert all(callable(getattr(vservo_cli, n)) for n in vservo_cli.__all__ if n != "__version__")
    probe = (
        "import sys, vservo_cli; print(sorted(m for m in ('numpy', 'cv2', 'pinocchio') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
