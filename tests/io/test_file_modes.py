"""What vservo writes takes the user's umask."""

from pathlib import Path


def test_outputs_take_the_umask(tmp_path):
    """Written files get the umask's mode (0640 under umask 027), not mkstemp's 0600."""
    import os
    import subprocess
    import sys

    from tests.helpers import TRACKS

    (tmp_path / "tracks.csv").write_bytes(TRACKS)
    cmd = [
        sys.executable,
        "-m",
        "vservo_cli",
        "pose",
        str(tmp_path / "tracks.csv"),
        "--target",
        "mire2",
        "--camera",
        str(Path(__file__).resolve().parents[2] / "calib" / "mire2.ros.yaml"),
        "--out",
        str(tmp_path / "p.csv"),
    ]
    subprocess.run(cmd, capture_output=True, check=False, preexec_fn=lambda: os.umask(0o027))
    assert (tmp_path / "p.csv").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "p.meta.json").stat().st_mode & 0o777 == 0o640
