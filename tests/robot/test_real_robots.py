"""Robots vservo did not make: example-robot-data's URDFs (Kinova, UR5, Unitree Z1, SO-100, Panda) loaded
through Pinocchio, their chains found, their joints estimated from poses and checked."""

import csv
import warnings
from pathlib import Path

import numpy as np
import pytest

from tests.arms import read_q, write_run
from tests.helpers import run_vservo
from vservo_cli.robot.model import load_robot


def erd(relative: str) -> Path:
    """A URDF of example-robot-data (installed by pip as a cmeel package)."""
    import sysconfig

    path = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots" / relative
    if not path.exists():
        pytest.skip("example-robot-data absent: pip install example-robot-data")
    return path


def test_continuous_joints_kinova():
    """Kinova's j2s6s200 has three continuous joints: each becomes revolute over [-π, π]; its forward
    kinematics equal Pinocchio's on the URDF as written (cos/sin coordinates), and the inverse model
    recovers q."""
    import pinocchio as pin

    from vservo_cli.robot.ik import ik
    from vservo_cli.robot.model import fk

    path = erd("kinova_description/robots/kinova.urdf")
    arm = load_robot(path)
    original = pin.buildModelFromUrdf(str(path))
    data = original.createData()
    assert arm.nq == 6 and original.nq == 9
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(arm.lower, arm.upper)
        coords = []
        for i in range(1, original.njoints):
            a = q[i - 1]
            coords += [np.cos(a), np.sin(a)] if original.joints[i].nq == 2 else [a]
        pin.framesForwardKinematics(original, data, np.array(coords))
        expected = data.oMf[original.getFrameId(arm.frame_name)].homogeneous
        np.testing.assert_allclose(fk(arm, q), expected, atol=1e-12)
        solution = ik(arm, expected, q + 0.05)
        np.testing.assert_allclose(solution.solutions[0], q, atol=1e-8)


def test_a_continuous_joint_turns_on_past_pi_kinova(tmp_path):
    """Kinova's joint 1 is continuous: going 3.0 → 3.5 rad it crosses +π, where it used to give a
    branch-jump and then rows with the wrist flipped. Now every row is `ok`, joint 1 unwrapped from
    the previous frame's value (3.0 … 3.5, not −2.8), every joint as the poses were made."""
    path = erd("kinova_description/robots/kinova.urdf")
    arm = load_robot(path)
    assert list(arm.continuous) == [True, False, False, True, False, True]
    qs = [np.array([a, 2.9, 1.2, 1.45, 1.0, 0.3]) for a in np.linspace(3.0, 3.5, 11)]
    write_run(tmp_path, arm, qs, [(0.0, 0.0)] * len(qs))
    r = run_vservo("joints", tmp_path / "poses.csv", "--robot", path, "--rig", tmp_path / "rig.yaml",
                   "--q0", ",".join(map(str, qs[0])), "--out", tmp_path / "j.csv")  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((tmp_path / "j.csv").read_text().splitlines()))
    got = np.array([[float(x[f"q{i}"]) for i in range(6)] for x in rows])
    assert [x["status"] for x in rows] == ["ok"] * len(qs)
    np.testing.assert_allclose(got, np.array(qs), atol=1e-6)


def test_the_end_effector_by_rule_kinova_and_ur5(tmp_path):
    """Without --ee-frame the end effector is the link that ends the arm's chain: Kinova's
    j2s6s200_end_effector (its last frame is a finger tip, 248 mm and 180° away, whose rows all read
    `ok` before), found with the joints the poses were made with and named in the summary; a UR5 has
    two such links (ee_link, tool0): exit 2 listing them; built-ins keep their flange."""
    from vservo_cli.robot.model import end_effectors, fk

    kinova = erd("kinova_description/robots/kinova.urdf")
    assert end_effectors(kinova.read_text()) == ["j2s6s200_end_effector"]
    assert [load_robot(name).frame_name for name in ("gantry6", "rov-arm6")] == ["flange", "flange"]
    arm = load_robot(kinova)
    assert arm.frame_name == "j2s6s200_end_effector"
    tip = load_robot(kinova, "j2s6s200_link_finger_tip_2")
    q = np.array([0.4, 2.9, 1.2, 1.45, 1.0, 0.3])
    assert np.linalg.norm(fk(arm, q)[:3, 3] - fk(tip, q)[:3, 3]) > 0.05  # the tip is not the end effector
    qs = [q + 0.02 * k for k in range(5)]
    write_run(tmp_path, arm, qs, [(0.0, 0.0)] * len(qs))
    r = run_vservo("joints", tmp_path / "poses.csv", "--robot", kinova, "--rig", tmp_path / "rig.yaml",
                   "--q0", ",".join(map(str, q)), "--out", tmp_path / "j.csv")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "the end effector j2s6s200_end_effector" in r.stderr
    rows, got = read_q(tmp_path / "j.csv", 6)
    assert [x["status"] for x in rows] == ["ok"] * 5 and np.abs(got - np.array(qs)).max() < 1e-6
    ur5 = run_vservo("joints", tmp_path / "poses.csv", "--robot", erd("ur_description/urdf/ur5_robot.urdf"),
                     "--rig", tmp_path / "rig.yaml", "--out", tmp_path / "u.csv")  # fmt: skip
    assert ur5.returncode == 2 and ur5.stderr.count("\n") == 1, ur5.stderr
    assert "which link is the end effector? ee_link, tool0 each end the arm" in ur5.stderr
    assert not (tmp_path / "u.csv").exists()


def test_fingers_locked_and_a_shared_name_asked_z1():
    """Unitree's Z1: by rule the end effector is the gripper's fixed part `gripperStator` (its moving
    jaw, hung from `jointGripper`, is the gripper's, not the arm's: it was picked, then refused for
    7 joints); named, `gripperStator` names a joint and a link (asked which); as a link, the gripper
    joint is locked, saying so, and the remaining 6-joint arm moves as Pinocchio's full model with
    the gripper at 0."""
    import pinocchio as pin

    from vservo_cli.core.errors import VservoError, VservoWarning
    from vservo_cli.robot.model import end_effectors, fk

    path = erd("z1_description/urdf/z1.urdf")
    assert end_effectors(path.read_text()) == ["gripperStator"]
    with pytest.warns(VservoWarning, match="locked jointGripper"):
        assert load_robot(path).frame_name == "gripperStator:link"
    with pytest.raises(VservoError, match="names both a joint and a link; give gripperStator:joint"):
        load_robot(path, "gripperStator")
    with pytest.warns(VservoWarning, match="locked jointGripper"):
        arm = load_robot(path, "gripperStator:link")
    full = pin.buildModelFromUrdf(str(path))
    data = full.createData()
    q = np.array([0.3, 1.0, -1.2, 0.4, 0.2, -0.5])
    pin.framesForwardKinematics(full, data, np.append(q, 0.0))
    frame = next(
        i for i, f in enumerate(full.frames) if f.name == "gripperStator" and str(f.type).endswith("BODY")
    )
    np.testing.assert_allclose(fk(arm, q), data.oMf[frame].homogeneous, atol=1e-12)


def test_the_end_effector_is_the_gripper_s_base_talos():
    """Talos's left arm: its gripper's links hang from the gripper's joint or from fixed joints that
    carry a mimic tag (they move with the gripper): none is the arm's, and the end effector by rule is
    `gripper_left_base_link` (not `gripper_left_motor_single_link`, 36 mm away on a finger's mimic),
    the gripper locked saying so; it moves as Pinocchio's full model has it, the gripper at 0."""
    import pinocchio as pin

    from vservo_cli.core.errors import VservoWarning
    from vservo_cli.robot.model import end_effectors

    path = erd("talos_data/robots/talos_left_arm.urdf")
    assert end_effectors(path.read_text()) == ["gripper_left_base_link"]
    with pytest.warns(VservoWarning, match="locked gripper_left_joint"):
        arm = load_robot(path)
    assert arm.frame_name == "gripper_left_base_link" and arm.nq == 6
    full = pin.buildModelFromUrdf(str(path))
    moves_as_the_full_model(arm, full, full.getFrameId("gripper_left_base_link"), 4)


def moves_as_the_full_model(arm, full, frame: int, seed: int) -> None:
    """``arm``'s forward model at 5 random q is Pinocchio's ``full`` model's ``frame``, the joints
    ``arm`` leaves out at 0 (within 1e-12)."""
    import pinocchio as pin

    from vservo_cli.robot.model import fk

    data = full.createData()
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q = rng.uniform(arm.lower, arm.upper)
        whole = np.zeros(full.nq)
        whole[[full.joints[full.getJointId(j)].idx_q for j in arm.joint_names]] = q
        pin.framesForwardKinematics(full, data, whole)
        np.testing.assert_allclose(fk(arm, q), data.oMf[frame].homogeneous, atol=1e-12)


def test_a_joint_and_a_link_of_one_name_so100():
    """SO-ARM100's `gripper` names a joint and a link, which made Pinocchio's model reduction fail
    ("Several frames match the filter") for `wrist` and for the documented `gripper:link`. Now each
    loads; the link moves as Pinocchio's full model has it (the gripper joint at 0), `gripper:joint`
    is the joint's frame, and `gripper` alone is asked about."""
    import pinocchio as pin

    from vservo_cli.core.errors import VservoError, VservoWarning

    path = erd("so_arm_description/urdf/so100.urdf")
    full = pin.buildModelFromUrdf(str(path))
    with pytest.raises(VservoError, match="names both a joint and a link; give gripper:joint or gripper:link"):
        load_robot(path, "gripper")
    for ee, kind, nq in (("gripper:link", "BODY", 5), ("gripper:joint", "JOINT", 6), ("wrist", "BODY", 4)):
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always", VservoWarning)
            arm = load_robot(path, ee)
        assert arm.nq == nq and (nq == 6) == (not said), [str(w.message) for w in said]  # the rest locked, said
        name = ee.split(":")[0]
        frame = next(i for i, f in enumerate(full.frames) if f.name == name and str(f.type).endswith(kind))
        moves_as_the_full_model(arm, full, frame, 2)


def test_mimic_joints_follow_their_leader_ur5(tmp_path):
    """A UR5 whose elbow mimics shoulder_lift (×−1): Pinocchio's mimic support gives 5 coordinates,
    the elbow none; the forward model equals the 6-joint one with the elbow at −shoulder_lift, and
    the inverse model recovers the 5 values — no solution breaks the constraint."""
    import re

    import pinocchio as pin

    from vservo_cli.robot.ik import ik
    from vservo_cli.robot.model import fk

    text = erd("ur_description/urdf/ur5_robot.urdf").read_text()
    mimic = re.sub(r'(<joint name="elbow_joint" type="revolute">)',
                   r'\1<mimic joint="shoulder_lift_joint" multiplier="-1" offset="0"/>', text)  # fmt: skip
    assert mimic != text
    path = tmp_path / "ur5_mimic.urdf"
    path.write_text(mimic)
    arm = load_robot(path, "tool0")
    assert arm.nq == 5 and "elbow_joint" not in arm.joint_names
    full = pin.buildModelFromXML(text)
    data = full.createData()
    frame = full.getFrameId(arm.frame_name)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(0.5 * arm.lower, 0.5 * arm.upper)
        whole = np.array([q[0], q[1], -q[1], q[2], q[3], q[4]])
        pin.framesForwardKinematics(full, data, whole)
        np.testing.assert_allclose(fk(arm, q), data.oMf[frame].homogeneous, atol=1e-12)
        solution = ik(arm, data.oMf[frame].homogeneous, q + 0.05)
        assert solution.status == "ok"
        np.testing.assert_allclose(fk(arm, solution.solutions[0]), data.oMf[frame].homogeneous, atol=1e-8)


def test_a_redundant_arm_is_refused_panda(tmp_path):
    """Franka's Panda: its fingers are locked, and the 7 joints left are refused by name (a pose
    cannot fix them), exit 2 from `vservo joints`."""
    (tmp_path / "p.csv").write_text("frame,t,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n")
    r = run_vservo(
        "joints",
        tmp_path / "p.csv",
        "--robot",
        erd("panda_description/urdf/panda.urdf"),
        "--rig",
        Path(__file__).resolve().parents[2] / "calib" / "rig.yaml",
        "--out",
        tmp_path / "j.csv",
    )
    assert r.returncode == 2
    assert "locked panda_finger_joint1, panda_finger_joint2" in r.stderr
    assert "7 joints move panda_hand_tcp (panda_joint1" in r.stderr


def test_a_locked_joint_makes_the_panda_a_six_joint_arm(tmp_path):
    """`vservo joints --lock panda_joint3=0.3`: the Panda solved as a 6-joint arm; its joints.csv has
    six q and gives back the values the poses were made with (the arm's forward model with joint 3
    held there), the end effector and the locks named in the summary and the sidecar."""
    import json

    path = erd("panda_description/urdf/panda.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = load_robot(path, lock={"panda_joint3": 0.3})
    assert arm.nq == 6 and "panda_joint3" not in arm.joint_names
    rng = np.random.default_rng(3)
    qs = [np.clip(np.array([0.1, -0.4, -1.8, 0.2, 1.6, 0.4]) + 0.05 * rng.standard_normal(6), arm.lower, arm.upper)
          for _ in range(8)]  # fmt: skip
    write_run(tmp_path, arm, qs, [(0.0, 0.0)] * len(qs))
    r = run_vservo("joints", tmp_path / "poses.csv", "--robot", path, "--lock", "panda_joint3=0.3", "--rig",
                   tmp_path / "rig.yaml", "--q0", ",".join(map(str, qs[0])), "--out", tmp_path / "j.csv")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "the end effector panda_hand_tcp; joints panda_joint1, panda_joint2, panda_joint4" in r.stderr
    rows = list(csv.DictReader((tmp_path / "j.csv").read_text().splitlines()))
    got = np.array([[float(x[f"q{i}"]) for i in range(6)] for x in rows])
    assert all(x["status"] == "ok" for x in rows) and np.abs(got - np.array(qs)).max() < 1e-6
    meta = json.loads((tmp_path / "j.meta.json").read_text())
    assert meta["parameters"]["lock"] == {"panda_joint3": 0.3} and meta["parameters"]["ee_frame"] == "panda_hand_tcp"
    bad = run_vservo("joints", tmp_path / "poses.csv", "--robot", path, "--lock", "panda_joint9=0", "--rig",
                     tmp_path / "rig.yaml", "--out", tmp_path / "k.csv")  # fmt: skip
    assert bad.returncode == 2 and "--lock panda_joint9: no such joint" in bad.stderr


def test_the_locked_joints_are_published_so_the_whole_urdf_is_posed(tmp_path):
    """`vservo joints --lock panda_joint3=0.3 --mcap`: /vservo/joint_states (read back with
    mcap-ros2-support's decoder) names the six solved joints, then the locked ones at their values
    (joint 3 at 0.3, the finger at its neutral 0; its mimic follows it, as robot_state_publisher
    computes it), so that the full URDF posed from the message alone (Pinocchio) puts the hand where
    joints.csv's q does; the sidecar names both."""
    import json

    import pinocchio as pin
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from vservo_cli.robot.model import fk

    path = erd("panda_description/urdf/panda.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = load_robot(path, lock={"panda_joint3": 0.3})
    qs = [np.array([0.1, -0.4, -1.8, 0.2, 1.6, 0.4]) + 0.02 * k for k in range(4)]
    write_run(tmp_path, arm, qs, [(0.0, 0.0)] * len(qs))
    r = run_vservo("joints", tmp_path / "poses.csv", "--robot", path, "--lock", "panda_joint3=0.3", "--rig",
                   tmp_path / "rig.yaml", "--q0", ",".join(map(str, qs[0])), "--out", tmp_path / "j.csv",
                   "--mcap", tmp_path / "j.mcap")  # fmt: skip
    assert r.returncode == 0, r.stderr
    meta = json.loads((tmp_path / "j.meta.json").read_text())["parameters"]
    assert meta["joints"] == arm.joint_names
    assert meta["locked"] == {"panda_joint3": 0.3, "panda_finger_joint1": 0.0}
    full = pin.buildModelFromUrdf(str(path))
    data = full.createData()
    hand = full.getFrameId("panda_hand_tcp")
    with open(tmp_path / "j.mcap", "rb") as f:
        states = [msg for _, c, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
                  if c.topic == "/vservo/joint_states"]  # fmt: skip
    assert len(states) == len(qs)
    for msg, q in zip(states, qs, strict=True):
        assert list(msg.name) == [*arm.joint_names, "panda_joint3", "panda_finger_joint1"]
        q_full = pin.neutral(full)
        for name, value in zip(msg.name, msg.position, strict=True):
            q_full[full.joints[full.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(full, data, q_full)
        np.testing.assert_allclose(data.oMf[hand].homogeneous, fk(arm, np.array(msg.position[:6])), atol=1e-9)
        np.testing.assert_allclose(msg.position[:6], q, atol=1e-6)


@pytest.mark.slow
def test_a_branch_jump_is_a_status_ur5(tmp_path):
    """UR5: a frame whose nearest solution is another posture (the wrist turned over) is not `ok`
    but `branch-jump`; the smooth frames around it are ok."""
    arm = load_robot(erd("ur_description/urdf/ur5_robot.urdf"), "tool0")
    q_a = np.array([0.2, -1.2, 1.4, -0.6, 1.2, 0.3])
    q_b = q_a + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.5])
    qs = [q_a, q_a + 0.01, q_b, q_b + 0.01]
    write_run(tmp_path, arm, qs, [(0.0, 0.0)] * 4)
    r = run_vservo(
        "joints",
        tmp_path / "poses.csv",
        "--robot",
        erd("ur_description/urdf/ur5_robot.urdf"),
        "--ee-frame",
        "tool0",
        "--rig",
        tmp_path / "rig.yaml",
        "--q0",
        ",".join(map(str, q_a)),
        "--out",
        tmp_path / "j.csv",
    )
    assert r.returncode == 0, r.stderr
    rows, q = read_q(tmp_path / "j.csv", 6)
    assert [row["status"] for row in rows] == ["ok", "ok", "branch-jump", "ok"]
    np.testing.assert_allclose(q, np.array(qs), atol=1e-6)


def test_xacro_is_refused_with_the_command(tmp_path):
    (tmp_path / "arm.urdf.xacro").write_text("<robot name='a' xmlns:xacro='http://ros.org/wiki/xacro'/>")
    r = run_vservo(
        "joints",
        tmp_path / "p.csv",
        "--robot",
        tmp_path / "arm.urdf.xacro",
        "--rig",
        tmp_path / "rig.yaml",
        "--out",
        tmp_path / "j.csv",
    )
    assert r.returncode == 2 and "expand it first: xacro" in r.stderr, r.stderr


def test_the_solution_nearest_the_previous_is_kept_near_a_singularity_panda():
    """The Panda with joint 3 held at 0.3 rad: ten random walks of 28 frames (0.04 rad a joint a
    frame) solved frame after frame from the previous solution. Near its singularities the descent
    from the previous q used to end on another exact solution (23 of the 280 frames, up to 0.35 rad
    off, one walk staying on the other posture from frame 8 on). Now every frame gives the q it was
    made with, but where a second solution lies within 0.05 rad and is flagged `singular`; and no
    solution found by 48 descents from random starts in the joint ranges, none of vservo's, is
    nearer the previous q than the one kept."""
    from vservo_cli.core.names import OK, SINGULAR
    from vservo_cli.kernels import CONVERGED, dls_chain
    from vservo_cli.robot.ik import ik
    from vservo_cli.robot.model import fk

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = load_robot(erd("panda_description/urdf/panda.urdf"), lock={"panda_joint3": 0.3})
    rng = np.random.default_rng(0)
    checks = np.random.default_rng(99)
    wrong, flagged = [], 0
    for walk in range(10):
        q = rng.uniform(0.8 * arm.lower, 0.8 * arm.upper)
        previous = q.copy()
        for k in range(28):
            q = np.clip(q + 0.04 * rng.standard_normal(6), arm.lower, arm.upper)
            m_M_e = fk(arm, q)
            solution = ik(arm, m_M_e, previous)
            got = solution.solutions[0]
            assert solution.status in (OK, SINGULAR)
            flagged += solution.status == SINGULAR
            if np.abs(got - q).max() > 1e-6:
                wrong.append((walk, k, solution.status))
            for _ in range(48):
                other, code, _ = dls_chain(arm.chain, m_M_e, checks.uniform(arm.lower, arm.upper), arm.lower, arm.upper, 1e-10, 100)
                if code == CONVERGED:
                    assert np.linalg.norm(other - previous) > np.linalg.norm(got - previous) - 1e-6, (walk, k)
            previous = got
    assert all(status == SINGULAR for *_, status in wrong) and len(wrong) <= 1, wrong
    assert flagged <= 10, flagged  # measured: 6 of the 280, all in the walk that passes nearest a singularity (condition 900–27 000)
