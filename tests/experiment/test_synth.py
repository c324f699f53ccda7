"""`vservo synth` writes a dataset that track → pose → joints turns back into its truth."""

import csv
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import run_vservo


def table(path: Path, columns: list[str]) -> np.ndarray:
    with open(path) as f:
        return np.array([[float(r[c]) for c in columns] for r in csv.DictReader(f)])


@pytest.mark.slow
@pytest.mark.parametrize(
    "fmt,source", [("mcap", "recording.mcap"), ("ros1", "recording.bag"), ("images", "images")]
)
def test_synth_then_track_pose_joints_recovers_the_truth(tmp_path, fmt, source):
    """The recorded run, tracked with auto init, gives poses within 3 mm / 0.5° and joints within
    2 mm / 0.5° of the truth written beside it; head angles come from the recording's JointState
    topic (or pantilt.csv for images)."""
    r = run_vservo(
        "synth", "paper-table2-rot", "--set", "max_iterations=40", "--out", tmp_path, "--format", fmt
    )
    assert r.returncode == 0, r.stderr
    topic = [] if fmt == "images" else ["--topic", "/camera/image_raw"]
    steps = [
        [
            "track",
            tmp_path / source,
            *topic,
            "--target",
            tmp_path / "target.yaml",
            "--camera",
            tmp_path / "camera.yaml",
            "--out",
            tmp_path / "tracks.csv",
        ],
        [
            "pose",
            tmp_path / "tracks.csv",
            "--target",
            tmp_path / "target.yaml",
            "--camera",
            tmp_path / "camera.yaml",
            "--out",
            tmp_path / "poses.csv",
        ],
        [
            "joints",
            tmp_path / "poses.csv",
            "--robot",
            "gantry6",
            "--rig",
            tmp_path / "rig.yaml",
            "--q0",
            "0,0,0,0,0.5,0",
            "--out",
            tmp_path / "joints.csv",
            *(
                ["--pantilt", tmp_path / "pantilt.csv"]
                if fmt == "images"
                else ["--pantilt", tmp_path / source, "--topic", "/pantilt/joint_states"]
            ),
        ],
    ]
    for args in steps:
        r = run_vservo(*args)
        assert r.returncode == 0, r.stderr
    pose_cols = ["tx", "ty", "tz", "tux", "tuy", "tuz"]
    poses, truth = table(tmp_path / "poses.csv", pose_cols), table(tmp_path / "truth_poses.csv", pose_cols)
    assert len(poses) == len(truth) == 40
    assert np.abs(poses[:, :3] - truth[:, :3]).max() < 0.003
    assert np.degrees(np.abs(poses[:, 3:] - truth[:, 3:]).max()) < 0.5
    q_cols = [f"q{i}" for i in range(6)]
    q, q_true = table(tmp_path / "joints.csv", q_cols), table(tmp_path / "truth_joints.csv", q_cols)
    assert np.abs(q[:, :3] - q_true[:, :3]).max() < 0.002
    assert np.degrees(np.abs(q[:, 3:] - q_true[:, 3:]).max()) < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("fmt,source", [("mcap", "recording.mcap"), ("ros2", "recording")])
def test_a_tagged_target_recorded_then_tracked_and_posed(tmp_path, fmt, source):
    """`paper-table2-rot-tags` recorded (rendered tags) as an MCAP and a ROS 2 bag: `vservo track`
    finds the tags in every frame with no --init, and `vservo pose` gives the truth written beside
    the recording within 3 mm / 0.5°."""
    r = run_vservo("synth", "paper-table2-rot-tags", "--set", "max_iterations=30", "--out", tmp_path, "--format", fmt)
    assert r.returncode == 0, r.stderr
    for args in (
        ["track", tmp_path / source, "--topic", "/camera/image_raw", "--target", tmp_path / "target.yaml",
         "--camera", tmp_path / "camera.yaml", "--out", tmp_path / "tracks.csv"],
        ["pose", tmp_path / "tracks.csv", "--target", tmp_path / "target.yaml", "--camera", tmp_path / "camera.yaml",
         "--out", tmp_path / "poses.csv"],
    ):  # fmt: skip
        r = run_vservo(*args)
        assert r.returncode == 0, r.stderr
    with open(tmp_path / "poses.csv") as f:
        assert {row["status"] for row in csv.DictReader(f)} == {"ok"}
    pose_cols = ["tx", "ty", "tz", "tux", "tuy", "tuz"]
    poses, truth = table(tmp_path / "poses.csv", pose_cols), table(tmp_path / "truth_poses.csv", pose_cols)
    assert len(poses) == len(truth) == 30
    assert np.abs(poses[:, :3] - truth[:, :3]).max() < 0.003
    assert np.degrees(np.abs(poses[:, 3:] - truth[:, 3:]).max()) < 0.5


@pytest.mark.slow
def test_synth_refuses_to_overwrite(tmp_path):
    """A second synth into the same folder is exit 2: a recording is never overwritten."""
    assert (
        run_vservo("synth", "paper-table2-rot", "--set", "max_iterations=3", "--out", tmp_path).returncode
        == 0
    )
    r = run_vservo("synth", "paper-table2-rot", "--set", "max_iterations=3", "--out", tmp_path)
    assert r.returncode == 2 and "already exists" in r.stderr
