"""Recordings and robots vservo did not make: files written by rosbags, mcap's writers and
example-robot-data's URDFs, read back with the numbers checked."""

import csv
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tests.conftest import run_vservo
from tests.test_joints_cli import read_q, trajectory, write_run
from vservo_cli.kinematics import load_robot

EPOCH = 1723456789.1234567  # a real stamp: 16 significant digits


def ros2_joint_states(path: Path, stamps, names: list[str], positions) -> Path:
    """A ROS 2 bag (rosbags' writer) with one sensor_msgs/JointState per stamp."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for t, p in zip(stamps, positions, strict=True):
            sec, ns = int(t), round((t - int(t)) * 1e9)
            msg = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=""
                ),
                name=names,
                position=np.asarray(p, dtype=float),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            w.write(c, sec * 10**9 + ns, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    return path


def shift_times(poses: Path, t0: float, fps: float) -> list[float]:
    """Re-stamp poses.csv at ``t0 + k / fps`` (written exactly); returns the stamps."""
    with open(poses) as f:
        rows = list(csv.DictReader(f))
    stamps = [t0 + k / fps for k in range(len(rows))]
    for row, t in zip(rows, stamps, strict=True):
        row["t"] = repr(t)
    with open(poses, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return stamps


def joints_cmd(tmp: Path, q0, *extra) -> list:
    return [
        "joints", tmp / "poses.csv", "--robot", "rov-arm6", "--rig", tmp / "rig.yaml", "--pantilt", tmp / "js",
        "--q0", ",".join(map(str, q0)), "--out", tmp / "joints.csv", *extra,
    ]  # fmt: skip


def test_head_joints_by_name_at_epoch_stamps(tmp_path):
    """A 30 fps JointState of a whole robot (arm and head joints, epoch stamps): without names it is
    refused naming the joints it has; with --pan-joint/--tilt-joint every frame gets its own head
    angles (no frame paired with the previous one), and joints.csv keeps the stamps exactly."""
    robot = load_robot("rov-arm6")
    qs, heads = trajectory(robot, n=30, centre=np.array([0.3, -0.3, 1.2, 0.4, 0.8, 0.0]))
    write_run(tmp_path, robot, qs, heads)
    stamps = shift_times(tmp_path / "poses.csv", EPOCH, 30.0)
    names = ["shoulder_pan", "shoulder_lift", "ptu_pan", "ptu_tilt"]
    ros2_joint_states(tmp_path / "js", stamps, names, [[0.5, -0.5, pan, tilt] for pan, tilt in heads])

    refused = run_vservo(*joints_cmd(tmp_path, qs[0]))
    assert refused.returncode == 2
    assert "no joint 'pan' (it has shoulder_pan, shoulder_lift, ptu_pan, ptu_tilt)" in refused.stderr

    r = run_vservo(*joints_cmd(tmp_path, qs[0], "--pan-joint", "ptu_pan", "--tilt-joint", "ptu_tilt"))
    assert r.returncode == 0, r.stderr
    rows, q = read_q(tmp_path / "joints.csv", 6)
    np.testing.assert_allclose(q, np.array(qs), atol=1e-6)
    assert [float(r["t"]) for r in rows] == stamps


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
