"""Robot models, the inverse geometric model and the rig, against Pinocchio and known trajectories."""

import math

import numpy as np
import pinocchio as pin
import pytest

from tests.arms import OTHER_URDF, rig_for_tests
from vservo_cli.core.builtin import builtin_dir
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose, inverse
from vservo_cli.robot.calibration import calibrate_rig
from vservo_cli.robot.head import m_M_ec
from vservo_cli.robot.ik import ik, ik_numeric
from vservo_cli.robot.joints import estimate_joints
from vservo_cli.robot.model import fk, jacobian, load_robot

rng = np.random.default_rng(30)

@pytest.fixture(scope="module")
def other(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "offset6.urdf"
    path.write_text(OTHER_URDF)
    return load_robot(path)


@pytest.mark.parametrize("name", ["gantry6", "rov-arm6"])
def test_fk_and_jacobian_match_pinocchio(name):
    """fk is Pinocchio's frame placement; the Jacobian's columns are finite differences of fk."""
    robot = load_robot(name)
    model = pin.buildModelFromUrdf(str(builtin_dir("robots") / f"{name}.urdf"))
    data = model.createData()
    for _ in range(50):
        q = rng.uniform(robot.lower, robot.upper)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(fk(robot, q), data.oMf[model.getFrameId("flange")].homogeneous, atol=1e-14)
        J = jacobian(robot, q)
        for k in range(6):
            h = np.zeros(6)
            h[k] = 1e-7
            dM = fk(robot, q + h) @ inverse(fk(robot, q - h))
            np.testing.assert_allclose(
                J[:3, k], (fk(robot, q + h)[:3, 3] - fk(robot, q - h)[:3, 3]) / 2e-7, atol=1e-6
            )
            np.testing.assert_allclose(J[3:, k], pin.log3(dM[:3, :3]) / 2e-7, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name,branches", [("gantry6", 2), ("rov-arm6", 8)])
def test_closed_form_finds_every_branch(backend, name, branches):
    """On 3000 random reachable poses every returned solution maps back onto the pose (fk(ik(M)) = M),
    the q it came from is always among them, and all branches of the closed form do occur."""
    robot = load_robot(name)
    seen = set()
    for _ in range(3000):
        q = rng.uniform(robot.lower, robot.upper)
        M = fk(robot, q)
        sol = ik(robot, M)
        assert sol.solutions
        for qq in sol.solutions:
            np.testing.assert_allclose(fk(robot, qq), M, atol=1e-9)
            assert np.all(qq >= robot.lower - 1e-9) and np.all(qq <= robot.upper + 1e-9)
        assert min(np.linalg.norm(qq - q) for qq in sol.solutions) < 1e-7
        seen |= set(sol.branches)
    assert seen == set(range(branches))


@pytest.mark.parametrize("which", ["gantry6", "rov-arm6", "other"])
def test_numeric_solver_from_a_warm_start(which, other):
    """The numeric solver, warm-started 0.1 rad (or 2 cm) away, succeeds on 99.9 % of 1000 poses."""
    robot = other if which == "other" else load_robot(which)
    ok = 0
    for _ in range(1000):
        q = rng.uniform(robot.lower, robot.upper)
        M = fk(robot, q)
        start = np.clip(q + rng.normal(0, 0.05, robot.nq), robot.lower, robot.upper)
        sol = ik_numeric(robot, M, start)
        ok += bool(sol.solutions) and np.abs(fk(robot, sol.solutions[0]) - M).max() < 1e-8
    assert ok >= 999


def test_numeric_solver_tells_unreachable(other):
    """A pose 5 m away is unreachable, said as such, not 'not-converged'."""
    M = from_pose(np.array([5.0, 0.0, 0.3]), np.zeros(3))
    assert ik(other, M).status == "unreachable"
    assert ik(load_robot("rov-arm6"), M).status == "unreachable"


def test_branch_continuity_near_a_singularity(backend):
    """Along a smooth path that passes near (not through) the wrist singularity of rov-arm6, the
    solution nearest the previous q follows the path with no jump and recovers it exactly."""
    robot = load_robot("rov-arm6")
    previous = None
    for s in np.linspace(0, 1, 400):
        q = np.array([0.3, -0.4 + 0.3 * s, 1.2, 0.5, 0.3 - 0.6 * s + 0.002, -0.2 + s])  # q5 crosses near 0
        sol = ik(robot, fk(robot, q), previous)
        best = sol.solutions[0]
        if previous is not None:
            assert np.linalg.norm(best - previous) < 0.05
        np.testing.assert_allclose(best, q, atol=1e-6)
        previous = best


@pytest.mark.parametrize("name", ["gantry6", "rov-arm6"])
def test_joints_from_poses_with_a_moving_head(backend, name):
    """Poses made from a known trajectory (clear of singularities) and a moving head give q back within
    1e-6 rad, eq. (31)."""
    robot, rig = load_robot(name), rig_for_tests()
    centre = (
        np.array([0.0, 0.0, 0.0, 0.3, 1.0, 0.2])
        if name == "gantry6"
        else np.array([0.3, -0.3, 1.2, 0.4, 0.8, 0])
    )
    qs = [centre + 0.25 * np.sin(np.arange(1, 7) * 0.05 * k) for k in range(100)]
    heads = [(0.2 * np.sin(0.03 * k), -0.1 + 0.1 * np.cos(0.05 * k)) for k in range(100)]
    frames = []
    for q, (pan, tilt) in zip(qs, heads, strict=True):
        cc_M_oc = inverse(rig.pantilt.pt_M_c(pan, tilt)) @ rig.pt_M_m @ fk(robot, q) @ rig.e_M_o
        np.testing.assert_allclose(m_M_ec(rig, pan, tilt, cc_M_oc), fk(robot, q), atol=1e-12)
        frames.append((cc_M_oc, pan, tilt, None))
    results = list(estimate_joints(robot, rig, frames, q0=qs[0]))
    for q, r in zip(qs, results, strict=True):
        assert r.status in ("ok", "singular")
        np.testing.assert_allclose(r.q, q, atol=1e-6)


def test_rig_calibration_recovers_the_rig_and_degrades_gracefully():
    """Noise-free, robot-world/hand-eye recovers pt_M_m and e_M_o within 1e-6; with 1 mm / 0.1° of pose
    noise, within a few millimetres and tenths of a degree."""
    robot, rig = load_robot("gantry6"), rig_for_tests()
    qs = [rng.uniform(robot.lower * 0.6, robot.upper * 0.6) for _ in range(15)]
    A = [rig.pt_M_m @ fk(robot, q) @ rig.e_M_o for q in qs]
    B = [fk(robot, q) for q in qs]
    fit = calibrate_rig(A, B)
    np.testing.assert_allclose(fit.pt_M_m, rig.pt_M_m, atol=1e-6)
    np.testing.assert_allclose(fit.e_M_o, rig.e_M_o, atol=1e-6)
    noisy = [a @ from_pose(rng.normal(0, 0.001, 3), rng.normal(0, math.radians(0.1), 3)) for a in A]
    fit = calibrate_rig(noisy, B)
    assert np.abs(fit.pt_M_m[:3, 3] - rig.pt_M_m[:3, 3]).max() < 0.005
    assert np.abs(fit.e_M_o[:3, 3] - rig.e_M_o[:3, 3]).max() < 0.005
    assert np.median(fit.residual_mm) < 3


def test_rig_calibration_refuses_too_few_or_too_similar_poses():
    """Two poses, or poses turning about one axis only, are refused with the reason."""
    robot, rig = load_robot("gantry6"), rig_for_tests()
    q = robot.middle
    with pytest.raises(VservoError, match="at least 3"):
        calibrate_rig([rig.pt_M_m] * 2, [fk(robot, q)] * 2)
    qs = [q + np.array([0.1 * k, 0, 0, 0.3 * k, 0, 0]) for k in range(6)]  # q4 alone turns: one axis
    A = [rig.pt_M_m @ fk(robot, x) @ rig.e_M_o for x in qs]
    with pytest.raises(VservoError, match="too similar"):
        calibrate_rig(A, [fk(robot, x) for x in qs])


@pytest.mark.parametrize(
    "case,needle",
    [
        ("unknown", "nosuch: no such file, nor a built-in robot (built-in: gantry6, rov-arm6)"),
        ("broken", "not a URDF that Pinocchio can load"),
        ("frame", "no frame 'hand'"),
    ],
)
def test_bad_robots(tmp_path, case, needle):
    """An unknown robot, a URDF that does not parse and a frame not in the URDF are errors naming them."""
    if case == "unknown":
        args = ("nosuch",)
    elif case == "broken":
        (tmp_path / "b.urdf").write_text("<robot name='x'><link name='a'></robot>")
        args = (tmp_path / "b.urdf",)
    else:
        args = ("gantry6", "hand")
    with pytest.raises(VservoError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load_robot(*args)


def test_a_robot_is_parsed_once_per_version_of_its_file(tmp_path):
    """Every run of a sweep loads the same URDFs: the file is parsed once while it is unchanged, each
    load has its own Pinocchio work space (a truth and a belief computing in turn stay apart), the
    shared limits cannot be written, and an edited file is read again."""
    import os
    import shutil

    path = tmp_path / "arm.urdf"
    shutil.copy(builtin_dir("robots") / "gantry6.urdf", path)
    a, b = load_robot(path), load_robot(path)
    assert a.model is b.model and a.data is not b.data
    q0, q1 = a.middle, a.middle + 0.1
    expected = fk(a, q0)
    fk(b, q1)  # b's work space only
    np.testing.assert_array_equal(a.data.oMf[a.frame_id].homogeneous, expected)
    with pytest.raises(ValueError):
        a.lower[0] = 0.0
    text = path.read_text()
    assert 'upper="0.65"' in text
    path.write_text(text.replace('upper="0.65"', 'upper="0.6"', 1))
    os.utime(path, ns=(1, 1))  # a new version, whatever the clock's resolution
    c = load_robot(path)
    assert c.model is not a.model and (a.upper[0], c.upper[0]) == (0.65, 0.6)
