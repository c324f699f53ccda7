"""`vservo joints` and `vservo calibrate rig` run as a user runs them, on files written here."""

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.arms import OTHER_URDF, read_q, trajectory, write_run
from tests.helpers import run_vservo
from vservo_cli.io.recording import RecordingWriter
from vservo_cli.io.rig_file import read_rig
from vservo_cli.robot.model import load_robot


def test_joints_recover_an_unseen_robot_with_a_moving_head(tmp_path):
    """On a URDF it has no closed form for, through the CLI, with the head moving, q comes back
    within 1e-6 rad, each row with a propagated σ."""
    (tmp_path / "arm.urdf").write_text(OTHER_URDF)
    robot = load_robot(tmp_path / "arm.urdf")
    qs, heads = trajectory(robot)
    write_run(tmp_path, robot, qs, heads)
    r = run_vservo(
        "joints",
        tmp_path / "poses.csv",
        "--robot",
        tmp_path / "arm.urdf",
        "--rig",
        tmp_path / "rig.yaml",
        "--pantilt",
        tmp_path / "pantilt.csv",
        "--q0",
        ",".join(map(str, qs[0])),
        "--out",
        tmp_path / "joints.csv",
    )
    assert r.returncode == 0, r.stderr
    rows, q = read_q(tmp_path / "joints.csv", robot.nq)
    np.testing.assert_allclose(q, np.array(qs), atol=1e-6)
    assert {row["status"] for row in rows} <= {"ok", "singular"}
    assert all(0 < float(row["std_q0"]) < 0.1 for row in rows)


def test_joints_from_a_recorded_joint_state_topic(tmp_path):
    """Head angles from a sensor_msgs/JointState topic of an MCAP recording, matched by time."""
    robot = load_robot("rov-arm6")
    qs, heads = trajectory(robot, centre=np.array([0.3, -0.3, 1.2, 0.4, 0.8, 0.0]))
    write_run(tmp_path, robot, qs, heads)
    with RecordingWriter(tmp_path / "rec.mcap", "mcap") as w:
        for k, (pan, tilt) in enumerate(heads):
            w.add_joint_state("/pantilt/joint_states", k * 40_000_000, ["tilt", "pan"], [tilt, pan])
    r = run_vservo(
        "joints",
        tmp_path / "poses.csv",
        "--robot",
        "rov-arm6",
        "--rig",
        tmp_path / "rig.yaml",
        "--pantilt",
        tmp_path / "rec.mcap",
        "--topic",
        "/pantilt/joint_states",
        "--q0",
        ",".join(map(str, qs[0])),
        "--out",
        tmp_path / "joints.csv",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    _, q = read_q(tmp_path / "joints.csv", 6)
    np.testing.assert_allclose(q, np.array(qs), atol=1e-6)
    assert json.loads(r.stdout)["frames"] == 60


@pytest.mark.slow
def test_calibrate_rig_through_the_cli(tmp_path):
    """From poses, commanded joints and head angles, `vservo calibrate rig` writes the rig it was made
    with (1e-6), keeping the head's model."""
    robot = load_robot("gantry6")
    rng = np.random.default_rng(4)
    qs = [rng.uniform(robot.lower * 0.6, robot.upper * 0.6) for _ in range(12)]
    heads = [(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)) for _ in range(12)]
    truth = write_run(tmp_path, robot, qs, heads)
    r = run_vservo(
        "calibrate",
        "rig",
        tmp_path / "poses.csv",
        "--joints",
        tmp_path / "commanded.csv",
        "--robot",
        "gantry6",
        "--rig",
        tmp_path / "rig.yaml",
        "--pantilt",
        tmp_path / "pantilt.csv",
        "--out",
        tmp_path / "fitted.yaml",
    )
    assert r.returncode == 0, r.stderr
    fitted = read_rig(tmp_path / "fitted.yaml")
    np.testing.assert_allclose(fitted.pt_M_m, truth.pt_M_m, atol=1e-6)
    np.testing.assert_allclose(fitted.e_M_o, truth.e_M_o, atol=1e-6)
    lines = r.stdout.splitlines()  # a summary, not a line a pose (those with --verbose)
    assert lines[0].startswith("12 poses; residual median ") and "worst frame" in lines[0]
    assert len(lines) <= 3 and "frame 11:" not in r.stdout
    verbose = run_vservo("calibrate", "rig", tmp_path / "poses.csv", "--joints", tmp_path / "commanded.csv",
                         "--robot", "gantry6", "--rig", tmp_path / "rig.yaml", "--pantilt", tmp_path / "pantilt.csv",
                         "--out", tmp_path / "again.yaml", "--verbose")  # fmt: skip
    assert sum(line.startswith("  frame ") for line in verbose.stdout.splitlines()) == 12
    # a reader that stops early (| head) is not the calibration failing: its files are kept
    piped = subprocess.run(f"{sys.executable} -m vservo_cli calibrate rig {tmp_path / 'poses.csv'} --joints "
                           f"{tmp_path / 'commanded.csv'} --robot gantry6 --rig {tmp_path / 'rig.yaml'} --pantilt "
                           f"{tmp_path / 'pantilt.csv'} --out {tmp_path / 'piped.yaml'} --verbose | head -c 1",
                           shell=True, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert piped.stdout and (tmp_path / "piped.yaml").exists() and (tmp_path / "piped.meta.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    "case,needle",
    [
        ("unknown robot", "nosuch: no such file, nor a built-in robot"),
        ("bad urdf", "not a URDF that Pinocchio can load"),
        ("bad frame", "no frame 'hand'"),
        ("rig missing key", "rig.yaml: e_M_o: missing key"),
        ("q0 length", "--q0 has 3 values; the robot has 6 joints"),
        ("missing head frame", "no head angles for frame 59"),
    ],
)
def test_joints_bad_input(tmp_path, case, needle):
    """Bad input: exit 2 and one line naming the file, key or frame."""
    robot = load_robot("gantry6")
    qs, heads = trajectory(robot)
    write_run(tmp_path, robot, qs, heads)
    args = {
        "--robot": "gantry6",
        "--rig": str(tmp_path / "rig.yaml"),
        "--pantilt": str(tmp_path / "pantilt.csv"),
    }
    extra = []
    if case == "unknown robot":
        args["--robot"] = "nosuch"
    elif case == "bad urdf":
        (tmp_path / "b.urdf").write_text("<robot name='b'><joint name='j' type='revolute'></robot>")
        args["--robot"] = str(tmp_path / "b.urdf")
    elif case == "bad frame":
        extra = ["--ee-frame", "hand"]
    elif case == "rig missing key":
        (tmp_path / "rig.yaml").write_text(
            "\n".join(
                line
                for line in (tmp_path / "rig.yaml").read_text().splitlines()
                if not line.startswith(("e_M_o", "  t: [0.01", "  thetau: [0.1"))
            )
            + "\n"
        )
    elif case == "q0 length":
        extra = ["--q0", "0,0,0"]
    elif case == "missing head frame":
        lines = (tmp_path / "pantilt.csv").read_text().splitlines()
        (tmp_path / "pantilt.csv").write_text("\n".join(lines[:-1]) + "\n")
    r = run_vservo(
        "joints",
        tmp_path / "poses.csv",
        *[x for kv in args.items() for x in kv],
        *extra,
        "--out",
        tmp_path / "j.csv",
    )
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
