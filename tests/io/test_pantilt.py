"""The head's angles at each image's stamp, from a recording's JointState (mcap's writer)."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from vservo_cli.io.pantilt import head_angles
from vservo_cli.io.recording import RecordingWriter


def recording(path, lag: float):
    """Images every 40 ms; the head's JointState ``lag`` s after each, the head panning at 0.5 rad/s."""
    with RecordingWriter(path, "mcap") as w:
        for k in range(10):
            t = 100.0 + 0.04 * k
            w.add_image("/camera/image_raw", round(t * 1e9), np.zeros((8, 8), np.uint8))
            w.add_joint_state("/pantilt/joint_states", round((t + lag) * 1e9), ["pan", "tilt"],
                              [0.5 * (t + lag - 100), -0.1])  # fmt: skip
    return path


def test_the_head_is_read_at_the_images_stamp_by_interpolation(tmp_path):
    """A JointState 3 ms after each image: the angles at the image's stamp are interpolated between
    the messages around it (the last message before it was 37 ms old: 0.0185 rad behind)."""
    head = head_angles(recording(tmp_path / "r.mcap", 0.003), None, [])
    for k in range(1, 10):
        t = 100.0 + 0.04 * k
        pan, tilt = head(SimpleNamespace(frame=k, t=t))
        assert pan == pytest.approx(0.5 * (t - 100), abs=1e-9) and tilt == pytest.approx(-0.1)


def test_a_head_reading_too_far_from_the_stamp_is_none(tmp_path):
    """12 ms away, beyond --max-skew's 5 ms: no reading for the frame (the joints' status no-head);
    with --max-skew 0.02 it is interpolated (or held at the first message before them)."""
    path = recording(tmp_path / "r.mcap", 0.012)
    assert all(head_angles(path, None, [])(SimpleNamespace(frame=k, t=100.0 + 0.04 * k)) is None for k in range(10))
    wide = head_angles(path, None, [], max_skew=0.02)
    assert wide(SimpleNamespace(frame=5, t=100.2))[0] == pytest.approx(0.1, abs=1e-9)


def test_a_frame_without_a_head_reading_is_no_head():
    from vservo_cli.io.rig_file import read_rig
    from vservo_cli.robot.joints import estimate_joints
    from vservo_cli.robot.model import load_robot

    rig = read_rig(Path(__file__).resolve().parents[2] / "calib" / "rig.yaml")
    (result,) = estimate_joints(load_robot("gantry6"), rig, [(np.eye(4), None, None, None)])
    assert result.status == "no-head" and result.q is None
