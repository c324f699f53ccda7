"""A full disk (a 2 MB tmpfs filled to its last 150 kB): each command that writes there fails with one
line naming the file and the cause, and leaves nothing it made — no folder, no frame, no camera file."""

from pathlib import Path

import pytest

from tests.helpers import run_vservo, tmpfs

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def disk(tmp_path) -> Path:
    """A folder on a nearly full filesystem of its own (needs the right to mount: root)."""
    with tmpfs(tmp_path / "disk", "size=2m") as mount:
        (mount / "filler").write_bytes(bytes(2 * 1024 * 1024 - 150 * 1024))
        yield mount


def made_nothing(disk: Path, *elsewhere: Path) -> None:
    assert [p.name for p in disk.iterdir()] == ["filler"]
    assert not any(p.exists() for p in elsewhere)


def one_line_no_space(r, name: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "No space left on device" in lines[0], r.stderr


@pytest.mark.slow
def test_replay_on_a_full_disk_leaves_no_folder(disk):
    r = run_vservo("replay", "paper-table2-trans", "--out", disk / "run")
    one_line_no_space(r, str(disk / "run"))
    made_nothing(disk)


def test_track_overlay_on_a_full_disk_leaves_no_frame(disk, tmp_path, visp_images):
    r = run_vservo("track", visp_images / "mire-2" / "image.%04d.pgm", "--last", "20", "--target", "mire2",
                   "--init", ROOT / "calib" / "mire2-init.csv", "--out", tmp_path / "t.csv", "--overlay", disk / "ov")  # fmt: skip
    one_line_no_space(r, str(disk / "ov" / "frame_"))
    made_nothing(disk, tmp_path / "t.csv")


def test_calibration_whose_overlay_fails_writes_no_camera_file(disk, tmp_path, visp_images):
    images = sorted((visp_images / "calibration").glob("grid36-0*.pgm"))[:3]
    r = run_vservo("calibrate", "intrinsics", *images, "--pattern", "circles", "--rows", "6", "--cols", "6",
                   "--spacing", "0.034", "--out", tmp_path / "c.yaml", "--overlay", disk / "ov")  # fmt: skip
    one_line_no_space(r, str(disk / "ov"))
    made_nothing(disk, tmp_path / "c.yaml", tmp_path / "c.meta.json")


def test_synth_on_a_full_disk_leaves_no_staging(disk):
    r = run_vservo("synth", "paper-table2-trans", "--set", "max_iterations=40", "--format", "images",
                   "--out", disk / "data")  # fmt: skip
    one_line_no_space(r, str(disk / "data"))
    made_nothing(disk)


def test_a_pose_mcap_on_a_full_disk_leaves_neither_table(disk, tmp_path, visp_images):
    tracks = tmp_path / "tracks.csv"
    assert run_vservo("track", visp_images / "mire-2" / "image.%04d.pgm", "--target", "mire2",
                      "--init", ROOT / "calib" / "mire2-init.csv", "--out", tracks).returncode == 0  # fmt: skip
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", ROOT / "calib" / "mire2.ros.yaml",
                   "--out", disk / "poses.csv", "--mcap", disk / "poses.mcap")  # fmt: skip
    one_line_no_space(r, str(disk / "poses"))
    made_nothing(disk)
