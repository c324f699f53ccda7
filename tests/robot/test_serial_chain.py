"""The kernels' serial chain (`kernels.dls_chain`, the numeric inverse model's start) against
Pinocchio, computed apart: the frames and the LOCAL Jacobian on real URDFs and on joints about
unaligned and negative axes, and the whole damped least squares against the same loop written
with Pinocchio's kinematics and log6."""


import numpy as np
import pinocchio as pin
import pytest

from tests.robot.test_real_robots import erd
from vservo_cli import kernels
from vservo_cli.core.geometry import from_pose
from vservo_cli.robot.ik import _dls_pinocchio, ik
from vservo_cli.robot.model import fk, load_robot, perturbed

AXES_URDF = """<robot name="axes">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3" rpy="0.1 0 0"/>
    <axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0.2" rpy="0 0.3 0"/>
    <axis xyz="0.48 0 0.64"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0.2 0" rpy="0 0 0.4"/>
    <axis xyz="0 0 -1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j4" type="continuous"><parent link="l3"/><child link="l4"/><origin xyz="0.25 0 0" rpy="0.2 0.1 0"/>
    <axis xyz="1 0 0"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="tip"/><origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="-0.6 0.8 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""


def robots(tmp_path):
    path = tmp_path / "axes.urdf"
    path.write_text(AXES_URDF)
    gantry = load_robot("gantry6")
    rng = np.random.default_rng(3)
    bent = perturbed(gantry, [from_pose(rng.normal(0, 0.01, 3), rng.normal(0, 0.02, 3)) for _ in range(6)],
                     list(rng.normal(0, 0.01, 6)))  # fmt: skip
    with pytest.warns(UserWarning):  # the Panda's fingers are locked, said
        panda = load_robot(erd("panda_description/urdf/panda.urdf"), lock={"panda_joint3": 0.3})
    return {
        "axes": load_robot(path, "tip"),
        "gantry6 perturbed": bent,
        "rov-arm6": load_robot("rov-arm6"),
        "ur5": load_robot(erd("ur_description/urdf/ur5_robot.urdf"), "tool0"),
        "panda, a joint locked": panda,
    }


def test_the_chain_is_pinocchios_kinematics(tmp_path):
    """Frames and LOCAL Jacobian of the chain equal Pinocchio's on 20 random q a robot, 1e-12."""
    rng = np.random.default_rng(1)
    for name, robot in robots(tmp_path).items():
        assert robot.chain is not None, name
        for _ in range(20):
            q = rng.uniform(robot.lower, robot.upper)
            frames, M = kernels.chain_frames(robot.chain, q)
            pin.framesForwardKinematics(robot.model, robot.data, q)
            np.testing.assert_allclose(M, robot.data.oMf[robot.frame_id].homogeneous, atol=1e-12, err_msg=name)
            J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.frame_id, pin.LOCAL).reshape(6, -1)
            np.testing.assert_allclose(kernels.chain_jacobian(robot.chain, frames, M, robot.nq), J, atol=1e-12)
            pose = pin.SE3(from_pose(rng.normal(0, 0.2, 3), rng.normal(0, 1.0, 3)))
            np.testing.assert_allclose(kernels.log6(pose.homogeneous), pin.log6(pose).vector, atol=1e-12)


@pytest.mark.parametrize("backend", kernels.available())
def test_the_damped_least_squares_is_pinocchios_loop(tmp_path, backend):
    """From 30 starts a robot 0.05 rad (m) from a pose's joints: the same ending and the same q as the
    loop through Pinocchio, 1e-9; and an unreachable pose stalls on both."""
    rng = np.random.default_rng(2)
    with kernels.using(backend):
        for name, robot in robots(tmp_path).items():
            lower, upper = robot.search_limits
            for _ in range(30):
                q = rng.uniform(0.7 * robot.lower + 0.3 * robot.middle, 0.7 * robot.upper + 0.3 * robot.middle)
                start = np.minimum(np.maximum(q + rng.normal(0, 0.05, robot.nq), lower), upper)
                ours = kernels.dls_chain(robot.chain, fk(robot, q), start, lower, upper, 1e-10, 100)
                theirs = _dls_pinocchio(robot, fk(robot, q), start, lower, upper, 1e-10, 100)
                assert (ours.code, theirs[1]) == (kernels.CONVERGED, kernels.CONVERGED), name
                np.testing.assert_allclose(ours.q, theirs[0], rtol=0, atol=1e-9, err_msg=name)
                s = np.linalg.svd(robot_jacobian(robot, ours.q), compute_uv=False)
                assert ours.conditioning == pytest.approx(s[-1] / s[0], rel=1e-6)
            far = fk(robot, robot.middle)
            far[:3, 3] += 10.0  # ten metres beyond any of these arms' reach
            start = robot.middle.copy()
            assert kernels.dls_chain(robot.chain, far, start, lower, upper, 1e-10, 100).code != kernels.CONVERGED
            assert _dls_pinocchio(robot, far, start, lower, upper, 1e-10, 100)[1] != kernels.CONVERGED
            assert ik(robot, far, robot.middle).status in ("unreachable", "not-converged")


def robot_jacobian(robot, q):
    pin.computeJointJacobians(robot.model, robot.data, q)
    return pin.computeFrameJacobian(robot.model, robot.data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)


def test_a_mimic_joint_leaves_the_chain_to_pinocchio(tmp_path):
    """A UR5 whose elbow mimics shoulder_lift: no chain (the kernels model no mimic), and the inverse
    model, through Pinocchio, still finds the pose."""
    text = erd("ur_description/urdf/ur5_robot.urdf").read_text()
    path = tmp_path / "ur5_mimic.urdf"
    path.write_text(text.replace('<joint name="elbow_joint" type="revolute">',
                                 '<joint name="elbow_joint" type="revolute">'
                                 '<mimic joint="shoulder_lift_joint" multiplier="-1" offset="0"/>'))  # fmt: skip
    arm = load_robot(path, "tool0")
    assert arm.chain is None and arm.nq == 5
    q = np.array([0.3, -0.8, 0.5, 1.1, -0.4])
    solution = ik(arm, fk(arm, q), q + 0.05)
    assert solution.status == "ok"
    np.testing.assert_allclose(solution.solutions[0], q, atol=1e-8)
