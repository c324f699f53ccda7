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
        pan, tilt = head(SimpleNamespace(frame=k, stamp_ns=round(t * 1e9)))
        assert pan == pytest.approx(0.5 * (t - 100), abs=1e-9) and tilt == pytest.approx(-0.1)


def test_a_head_reading_too_far_from_the_stamp_is_none(tmp_path):
    """12 ms away, beyond --max-skew's 5 ms: no reading for the frame (the joints' status no-head);
    with --max-skew 0.02 it is interpolated (or held at the first message before them)."""
    path = recording(tmp_path / "r.mcap", 0.012)
    assert all(head_angles(path, None, [])(SimpleNamespace(frame=k, stamp_ns=round((100.0 + 0.04 * k) * 1e9))) is None for k in range(10))
    wide = head_angles(path, None, [], max_skew=0.02)
    assert wide(SimpleNamespace(frame=5, stamp_ns=100_200_000_000))[0] == pytest.approx(0.1, abs=1e-9)


def test_a_frame_without_a_head_reading_is_no_head():
    from vservo_cli.io.rig_file import read_rig
    from vservo_cli.robot.joints import estimate_joints
    from vservo_cli.robot.model import load_robot

    rig = read_rig(Path(__file__).resolve().parents[2] / "calib" / "rig.yaml")
    (result,) = estimate_joints(load_robot("gantry6"), rig, [(np.eye(4), None, None, None)])
    assert result.status == "no-head" and result.q is None


def test_the_skew_is_compared_in_integer_nanoseconds(tmp_path):
    """JointStates every 40 ms at epoch stamps (rosbags' writer), images 5 ms and 5 ms + 1 ns after
    each: the first within --max-skew's 5 ms, the second not, every one of them; with --max-skew
    0.003, images exactly 3 ms after each message are all within it (float epoch seconds got both
    wrong: 1e-7 s is their resolution there)."""
    from tests.io.test_real_recordings import EPOCH_NS, ros2_joint_states

    stamps = [EPOCH_NS + k * 40_000_000 for k in range(90)]
    path = ros2_joint_states(tmp_path / "js", stamps, ["pan", "tilt"], [[0.001 * k, 0.0] for k in range(90)])
    head = head_angles(path, None, [])
    at = [head(SimpleNamespace(frame=k, stamp_ns=t + 5_000_000)) for k, t in enumerate(stamps)]
    beyond = [head(SimpleNamespace(frame=k, stamp_ns=t + 5_000_001)) for k, t in enumerate(stamps)]
    assert all(a is not None for a in at) and all(b is None for b in beyond[:-1])  # the last: past the end
    narrow = head_angles(path, None, [], max_skew=0.003)
    assert all(narrow(SimpleNamespace(frame=k, stamp_ns=t + 3_000_000)) is not None for k, t in enumerate(stamps))
    pan = head(SimpleNamespace(frame=10, stamp_ns=stamps[10] + 5_000_000))[0]
    assert pan == pytest.approx(0.010 + 0.001 * 5 / 40, abs=1e-12)


def test_a_second_publisher_on_the_topic_is_skipped_with_one_warning(tmp_path):
    """A fleet's /joint_states: the head's messages and the arm's (its joints only) interleaved on
    the one topic (rosbags' writer): the head is read from its own, the arm's counted in one warning."""
    from tests.io.test_real_recordings import EPOCH_NS
    from vservo_cli.core.errors import VservoWarning

    stamps = [EPOCH_NS + k * 20_000_000 for k in range(20)]
    names = [["pan", "tilt"] if k % 2 == 0 else ["shoulder", "elbow"] for k in range(20)]
    path = tmp_path / "js"
    ros2_fleet(path, stamps, names)
    with pytest.warns(VservoWarning, match=r"10 of 20 messages of /joint_states lack pan, tilt \(another publisher's\): skipped"):
        head = head_angles(path, None, [])
    assert head(SimpleNamespace(frame=0, stamp_ns=stamps[4]))[0] == pytest.approx(0.4)


def ros2_fleet(path, stamps, names) -> None:
    """One /joint_states, each message its own joints (positions 0.1 k)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for k, (t, joints) in enumerate(zip(stamps, names, strict=True)):
            sec, ns = divmod(t, 10**9)
            msg = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=""),
                name=joints, position=np.full(len(joints), 0.1 * k), velocity=np.zeros(0), effort=np.zeros(0),
            )  # fmt: skip
            w.write(c, t, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
