"""The compiled kernels (vservo_cli/kernels/native/*.c) against their NumPy references
(vservo_cli/kernels/python.py): the same results to rounding on random and edge-case inputs, each
routine called directly on both, and the library's functions run through `kernels.using`."""

import math
from pathlib import Path

import numpy as np
import pytest

from vservo_cli import kernels
from vservo_cli.core.geometry import from_pose
from vservo_cli.kernels import python
from vservo_cli.robot import ik
from vservo_cli.robot import model as robot_model
from vservo_cli.vision import pose

compiled = pytest.importorskip("vservo_cli.kernels.compiled", reason="the compiled kernels are not built")


def scene(rng, n: int, planar: bool):
    """Model points, their noisy normalised image and the true pose of a target about 1 m away."""
    a = 2 * np.pi * (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / n
    r = rng.uniform(0.03, 0.1, n)
    o_P = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n) if planar else rng.uniform(-0.05, 0.05, n)], 1)
    M = from_pose(rng.uniform([-0.2, -0.2, 0.5], [0.2, 0.2, 2.0]), rng.normal(0, 0.6, 3))
    c_P = o_P @ M[:3, :3].T + M[:3, 3]
    xy = c_P[:, :2] / c_P[:, 2:] + rng.normal(0, 0.5 / 800, (n, 2))
    return o_P, xy, M


@pytest.mark.slow
def test_refine_lm_matches_python():
    """Warm starts near the pose, starts from DeMenthon's candidates, and starts with points behind
    the camera: the same pose within 1e-9, the same cost, iterations and convergence."""
    rng = np.random.default_rng(0)
    cases = 0
    for k in range(300):
        o_P, xy, M = scene(rng, [4, 5, 8, 20][k % 4], planar=k % 3 == 0)
        starts = [M @ from_pose(rng.normal(0, 0.01, 3), rng.normal(0, 0.02, 3)), *pose.dementhon(o_P, xy)]
        starts.append(from_pose(np.array([0.0, 0.0, -1.0]), np.zeros(3)))  # behind the camera
        for start in starts:
            for iterations in (0, 100):
                a = python.refine_lm(o_P, xy, start, 800.0, 780.0, iterations, 1e-6)
                b = compiled.refine_lm(o_P, xy, start, 800.0, 780.0, iterations, 1e-6)
                assert (a.iterations, a.converged) == (b.iterations, b.converged)
                assert a.cost == pytest.approx(b.cost, rel=1e-9, abs=1e-18) or a.cost == b.cost == math.inf
                np.testing.assert_allclose(b.c_M_o, a.c_M_o, rtol=1e-9, atol=1e-9)
                np.testing.assert_allclose(b.JtJ, a.JtJ, rtol=1e-8)  # ∝ 1/Z²: twice the depth's difference
                cases += 1
    assert cases > 2000


def test_pose_std_matches_python():
    rng = np.random.default_rng(1)
    for k in range(200):
        o_P, xy, M = scene(rng, 4 + k % 6, planar=k % 2 == 0)
        r = python.refine_lm(o_P, xy, M, 800.0, 800.0, 100, 1e-6)
        n = len(o_P) if k % 7 else 3  # 3 points: no degree of freedom left, no σ
        a = python.pose_std(r.c_M_o, r.JtJ, r.cost, n)
        b = compiled.pose_std(r.c_M_o, r.JtJ, r.cost, n)
        assert (a is None) == (b is None)
        if b is not None:
            np.testing.assert_allclose(b, a, rtol=1e-8)
    flat = np.zeros((6, 6))  # singular: no σ on either path
    assert python.pose_std(np.eye(4), flat, 1.0, 8) is None
    assert compiled.pose_std(np.eye(4), flat, 1.0, 8) is None


@pytest.mark.slow
@pytest.mark.parametrize("model", ["pinhole", "opencv", "visp"])
def test_warm_pose_matches_python(model):
    """A frame warm-started in one call of the compiled kernel (checks, undistortion, refinement,
    σ) against estimate_pose on the pure-Python path: warm starts near the pose, far from it (tried
    again from scratch), with too few, collinear or non-finite points, with and without σ and the
    robust mode. The same status and pose within 1e-9, σ within 1e-8, and the same iterations
    where the warm start holds."""
    from vservo_cli.core.camera import Camera, normalized_to_pixel

    dist = {
        "pinhole": {},
        "opencv": {"dist": (-0.2, 0.05, 1e-3, -2e-3, 0.01)},
        "visp": {"kud": -0.2, "kdu": 0.21},
    }
    cam = Camera(800.0, 780.0, 320.0, 240.0, 640, 480, **dist[model])
    rng = np.random.default_rng(7)
    statuses = set()
    for k in range(240):
        o_P, xy, M = scene(rng, [4, 5, 8, 20][k % 4], planar=k % 3 == 0)
        uv = normalized_to_pixel(cam, xy)
        if k % 11 == 0:
            uv[0] += 40.0  # an outlier: the robust mode drops it
        if k % 13 == 0:
            o_P, uv = o_P[:3], uv[:3]
        if k % 17 == 0:
            uv[:, 1] = 240.0 + 0.5 * uv[:, 0]  # on a line
        if k % 19 == 0:
            uv[1, 0] = np.nan
        far = k % 5 == 0  # a warm start from a pose far off: from scratch
        previous = M @ from_pose(
            rng.normal(0, 0.3 if far else 0.005, 3), rng.normal(0, 1.0 if far else 0.01, 3)
        )
        for covariance, robust in ((True, False), (False, False), (True, True)):
            args = (o_P, uv, cam, "dementhon-lm", previous, robust, 2.0, covariance)
            b = pose.estimate_pose(*args)
            with kernels.using("python"):
                a = pose.estimate_pose(*args)
            assert (a.status, a.n_points, a.dropped) == (b.status, b.n_points, b.dropped)
            # from scratch or without a point, refinements may stop an iteration apart (rounding)
            assert a.iterations == b.iterations or far or a.dropped is not None
            statuses.add(a.status)
            if a.c_M_o is None:
                assert b.c_M_o is None
                continue
            # an iteration apart, the two stop within the refinement's tolerance of one another
            tol = 1e-9 if a.iterations == b.iterations else 1e-6
            np.testing.assert_allclose(b.c_M_o, a.c_M_o, rtol=tol, atol=tol)
            assert b.rms_px == pytest.approx(a.rms_px, rel=tol, abs=1e-12)
            assert (a.std is None) == (b.std is None)
            if a.std is not None:
                np.testing.assert_allclose(b.std, a.std, rtol=100 * tol)
    assert statuses == {"ok", "too-few-points", "degenerate", "diverged"}


@pytest.mark.parametrize("dim", [2, 3])
def test_degenerate_matches_python(dim):
    rng = np.random.default_rng(dim)
    for k in range(300):
        P = rng.normal(size=(4 + k % 5, dim))
        if k % 3 == 0:  # on a line, up to a little noise
            P = np.outer(rng.normal(size=len(P)), rng.normal(size=dim)) + rng.normal(
                0, 10.0 ** -(k % 12), P.shape
            )
        if k % 10 == 1:
            P[k % len(P), 0] = [np.nan, np.inf, -np.inf][k % 3]
        assert compiled.degenerate(P) == python.degenerate(P)


@pytest.mark.parametrize(("name", "kernel"), [("gantry6", "ik_gantry6"), ("rov-arm6", "ik_rov_arm6")])
def test_closed_forms_match_python(name, kernel):
    """Random poses within reach, wrist-singular ones, with and without a joint guess: the same
    branches in the same order, bit for bit, and the same singular flag."""
    robot = robot_model.load_robot(name)
    reference, twin = getattr(python, kernel), getattr(compiled, kernel)
    rng = np.random.default_rng(7)
    for k in range(500):
        q = rng.uniform(robot.lower, robot.upper)
        if k % 5 == 0:
            q[4] = 0.0  # the wrist lined up
        m_M_e = robot_model.fk(robot, q)
        near = None if k % 2 else q + rng.normal(0, 0.1, robot.nq)
        a, sa = reference(m_M_e, near)
        b, sb = twin(m_M_e, near)
        assert sa == sb and len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 0.0]  # out of reach of rov-arm6: no branch at all
    assert len(reference(far).Q) == len(twin(far).Q)


@pytest.mark.parametrize("name", ["gantry6", "rov-arm6"])
def test_branch_selection_matches_python(name):
    """Branches beyond the limits by a turn or more, ties in distance: the same rows kept, moved into
    the limits alike, in the same order."""
    robot = robot_model.load_robot(name)
    rng = np.random.default_rng(3)
    for k in range(300):
        Q = rng.uniform(robot.lower - 4.0, robot.upper + 4.0, (1 + k % 8, robot.nq))
        if k % 4 == 0:
            Q[-1] = Q[0]  # a tie: the stable order keeps the first
        ref = rng.uniform(robot.lower, robot.upper)
        Qa, keep_a = python.ik_select(Q.copy(), robot.lower, robot.upper, robot.turn, ref)
        Qb, keep_b = compiled.ik_select(Q.copy(), robot.lower, robot.upper, robot.turn, ref)
        assert keep_a == keep_b
        np.testing.assert_array_equal(Qa[keep_a], Qb[keep_b])


def test_undistortion_matches_python_bit_for_bit():
    """OpenCV's model inverted for 4, 5, 8 and 12 coefficients (tangential, rational, thin-prism
    terms on and off), over the whole image and beyond it: the same normalised points exactly."""
    from vservo_cli.core.camera import Camera, pixel_to_normalized

    rng = np.random.default_rng(5)
    for k in range(200):
        n = [4, 5, 8, 12][k % 4]
        dist = rng.normal(0, 0.05, n) * (rng.uniform(size=n) < 0.7)
        if not dist.any():
            dist[0] = 0.1
        cam = Camera(800.0, 790.0, 320.0, 240.0, 640, 480, tuple(dist))
        uv = rng.uniform(-100, 740, (1 + k % 30, 2))
        xd = (uv - (cam.u0, cam.v0)) / (cam.px, cam.py)
        with np.errstate(all="ignore"):  # far outside the image the iteration may diverge: alike
            expected = python.undistort(cam, xd, 20)
        np.testing.assert_array_equal(pixel_to_normalized(cam, uv), expected)


def test_dot_measurement_matches_python_bit_for_bit(visp_images):
    """Windows on rendered cylinder and plate images (noise, blur, texture) and on ViSP's real mire-2,
    centred near dots, between them, cut by the image border, with and without a previous area: the
    compiled labelling gives the same blob, grey levels and centroid as the OpenCV-based measurement,
    exactly; following the border of the blob under the centre gives them too wherever that blob is
    the one the labelling chooses (a window centred off every dot may choose another)."""
    import cv2

    from tests.sequences import cylinder_poses, plate_poses, rendered
    from vservo_cli.io.target_file import load_target
    from vservo_cli.kernels import compiled
    from vservo_cli.sim.render import RenderOptions
    from vservo_cli.vision import dots as tracking

    images = []
    for name, poses in (("cylinder", cylinder_poses(6)), ("mire2", plate_poses(6))):
        options = RenderOptions(noise=3.0, blur=0.7, texture=20.0)
        frames, truth = rendered(load_target(name), poses, options)
        images += [(f.image, t.centroids) for f, t in zip(frames, truth, strict=True)]
    for k in (1, 200, 400):
        gray = cv2.imread(str(visp_images / f"mire-2/image.{k:04d}.pgm"), cv2.IMREAD_GRAYSCALE)
        images.append((gray, np.array([b.uv for b in tracking.detect_blobs(gray)])))
    rng = np.random.default_rng(9)
    options, compared, found, same, other = tracking.TrackerOptions(), 0, 0, 0, []
    for gray, centres in images:
        H, W = gray.shape
        points = [c for c in centres if np.all(np.isfinite(c))]
        points += [rng.uniform([0, 0], [W, H]) for _ in range(10)] + [
            np.array([2.0, 3.0]),
            np.array([W - 2.0, H - 1.0]),
        ]
        for c in points:
            centre = c + rng.normal(0, 2.0, 2)
            for half in (6.0, 12.0, 40.0):
                for area in (None, 60.0, 400.0):
                    fg, bg = rng.uniform(150, 250), rng.uniform(0, 120)
                    x0, y0 = max(int(centre[0] - half), 0), max(int(centre[1] - half), 0)
                    x1, y1 = min(int(centre[0] + half) + 2, W), min(int(centre[1] + half) + 2, H)
                    if x1 - x0 < 3 or y1 - y0 < 3:
                        continue
                    at_border = x0 == 0 or y0 == 0 or x1 == W or y1 == H
                    win = gray[y0:y1, x0:x1]
                    a = python.measure(
                        win, x0, y0, centre, fg, bg, area, options.area_ratio, options.min_fill, at_border
                    )
                    args = (win, x0, y0, centre, fg, bg, area, options.area_ratio, options.min_fill, at_border)
                    b = compiled.measure(*args, trace=False)
                    compared += 1
                    assert (a is None) == (b is None)
                    if a is not None:
                        found += 1
                        np.testing.assert_array_equal(a.uv, b.uv)
                        assert (a.area, a.fg, a.bg, a.fill) == (b.area, b.fg, b.bg, b.fill)
                    traced = tracking.measure(gray, centre, half, fg, bg, area, options)
                    if a is not None and traced is not None and np.array_equal(a.uv, traced.uv):
                        assert (a.area, a.fg, a.bg, a.fill) == (traced.area, traced.fg, traced.bg, traced.fill)
                        same += 1
                    elif (a is None) != (traced is None) or a is not None:
                        other.append((a, traced))
    assert compared > 1000 and found > 300, (compared, found)
    assert same >= 0.97 * found and len(other) <= 0.01 * compared, (same, found, len(other), compared)


@pytest.mark.parametrize("sequence,target,frames", [("mire-2", "mire2", 501), ("cube", "visp-cube", 80)])
def test_tracks_by_border_following_are_the_labelling_s(visp_images, monkeypatch, sequence, target, frames):
    """ViSP's mire-2 and cube through the model-based tracker: every dot's status and pixel the
    same whether each dot is found by following its border or by labelling its window (within
    0.01 px: they agree exactly here)."""
    from functools import partial

    from vservo_cli import kernels
    from vservo_cli.io.camera_file import read_camera
    from vservo_cli.io.recording import open_source
    from vservo_cli.io.tables import read_init
    from vservo_cli.io.target_file import load_target
    from vservo_cli.kernels import compiled
    from vservo_cli.vision.tracking import track_sequence

    calib = Path(__file__).resolve().parents[2] / "calib"
    images = list(open_source(str(visp_images / sequence / "image.%04d.pgm")).frames)
    args = (load_target(target), read_camera(calib / f"{target}.ros.yaml"), read_init(calib / f"{target}-init.csv"))
    traced = list(track_sequence(images, *args))
    monkeypatch.setattr(kernels, "measure", partial(compiled.measure, trace=False))
    labelled = list(track_sequence(images, *args))
    assert len(traced) == len(labelled) == frames
    for a, b in zip(traced, labelled, strict=True):
        assert a.status == b.status
        np.testing.assert_allclose(a.uv, b.uv, rtol=0, atol=0.01)
    assert sum(s == "tracked" for a in traced for s in a.status) > 4 * frames


CAMERAS = {
    "pinhole": {},
    "opencv": {"dist": (-0.25, 0.08, 1e-3, -2e-3, 0.02, 0.01, 0.0, 0.0)},
    "visp": {"kud": -0.2, "kdu": 0.21},
}


@pytest.mark.parametrize("model", sorted(CAMERAS))
def test_projection_and_normalisation_match_python_bit_for_bit(model):
    """camera.project and camera.pixel_to_normalized, compiled and in NumPy, for each model: the same
    pixels and normalised points exactly, over the image and beyond it."""
    from vservo_cli.core.camera import Camera, pixel_to_normalized, project

    cam = Camera(800.0, 790.0, 320.0, 240.0, 640, 480, **CAMERAS[model])
    rng = np.random.default_rng(11)
    for k in range(100):
        c_P = rng.uniform([-0.4, -0.3, 0.5], [0.4, 0.3, 2.0], (1 + k % 12, 3))
        uv = rng.uniform(-50, 690, (1 + k % 12, 2))
        a, b = project(cam, c_P), pixel_to_normalized(cam, uv)
        with kernels.using("python"), np.errstate(all="ignore"):
            np.testing.assert_array_equal(a, project(cam, c_P))
            np.testing.assert_array_equal(b, pixel_to_normalized(cam, uv))


def test_small_transforms_match_python():
    """rotation (bit for bit: the same lines), θu (at 0, near π and between), the rigid inverse and
    the head's pt_M_c, compiled and in NumPy: within 1e-12."""
    from vservo_cli.core.geometry import inverse, rotation, thetau
    from vservo_cli.robot.head import PanTilt

    rng = np.random.default_rng(12)
    head = PanTilt(
        np.array([0.0, 0.0, 1.0]),
        np.array([0.02, 1.0, 0.0]) / np.hypot(0.02, 1.0),
        from_pose(np.array([0.01, 0.0, 0.05]), np.array([0.01, -0.02, 0.0])),
        from_pose(np.array([0.0, 0.03, 0.02]), np.array([-1.5, 0.02, 0.01])),
        (0.01, -0.02),
        (1.01, 0.99),
    )
    vectors = [np.zeros(3), np.array([1e-9, 0.0, 0.0]), np.array([0.0, math.pi - 1e-7, 0.0])]
    vectors += [rng.normal(0, 1.0, 3) for _ in range(200)]
    for w in vectors:
        M = from_pose(rng.normal(0, 1.0, 3), w)
        pan, tilt = rng.uniform(-2.0, 2.0, 2)
        a = rotation(w), thetau(M[:3, :3]), inverse(M), head.pt_M_c(pan, tilt)
        with kernels.using("python"):
            object.__setattr__(head, "_last", None)  # its cache holds the compiled answer
            b = rotation(w), thetau(M[:3, :3]), inverse(M), head.pt_M_c(pan, tilt)
        object.__setattr__(head, "_last", None)
        np.testing.assert_array_equal(a[0], b[0])
        for x, y in zip(a[1:], b[1:], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    stack = np.stack([from_pose(np.zeros(3), w)[:3, :3] for w in vectors])  # θu of each, at once
    many = thetau(stack)
    assert many.shape == (len(vectors), 3)
    np.testing.assert_array_equal(many, [thetau(R) for R in stack])
    with kernels.using("python"):
        np.testing.assert_allclose(thetau(stack), many, rtol=0, atol=1e-12)


@pytest.mark.parametrize("model", sorted(CAMERAS))
def test_seen_dots_match_python(model):
    """world.seen: the dots facing the camera and inside the image's margin, compiled and in NumPy,
    on the cylinder (dots facing away, seen edge-on, off the image): the same rows, pixels within 1e-9."""
    from vservo_cli.core.camera import Camera
    from vservo_cli.io.target_file import load_target
    from vservo_cli.sim import world

    cam = Camera(800.0, 790.0, 320.0, 240.0, 640, 480, **CAMERAS[model])
    target = load_target("cylinder")
    rng = np.random.default_rng(13)
    counts = set()
    for _ in range(300):
        M = from_pose(rng.uniform([-0.25, -0.2, 0.4], [0.25, 0.2, 1.2]), rng.normal(0, 1.5, 3))
        rows_a, uv_a = world.seen(cam, target, M)
        with kernels.using("python"):
            rows_b, uv_b = world.seen(cam, target, M)
        np.testing.assert_array_equal(rows_a, rows_b)
        np.testing.assert_allclose(uv_a, uv_b, rtol=0, atol=1e-9)
        counts.add(len(rows_a))
    assert 0 in counts and len(counts) > 5  # none seen, and many partial views


def test_joint_velocities_match_python():
    """Eq. (9)'s damped q̇ for 6, 7 and 4 joints, well conditioned and singular: within 1e-9 (the
    LU's order of operations is not LAPACK's)."""
    from vservo_cli.control import laws as control

    rng = np.random.default_rng(14)
    for k in range(300):
        J = rng.normal(0, 1.0, (6, [6, 7, 4][k % 3]))
        if k % 5 == 0:
            J[:, 1] = J[:, 0]  # two joints alike: singular, the damping keeps q̇ finite
        V = rng.normal(0, 0.1, 6)
        a = control.joint_velocities(J, V)
        with kernels.using("python"):  # geometry.damped_least_squares
            b = control.joint_velocities(J, V)
        # singular (fewer than six joints: J Jᵀ always is), q̇ is as sensitive as the damping makes
        # it (a condition number up to 1e6 times rounding): 1e-7 of its size
        singular = k % 5 == 0 or J.shape[1] < 6
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-7 * np.abs(b).max() if singular else 1e-12)
    with pytest.raises(np.linalg.LinAlgError):  # no joint moves anything: singular on both paths
        control.joint_velocities(np.zeros((6, 6)), np.ones(6))


def test_head_rates_match_python():
    """The head's rates of eqs. (32)-(34) through paper-table2-full's believed head (its offsets and
    encoder scales), for dots anywhere in the image and the head anywhere in its range, compiled
    and in NumPy: within 1e-12 rad/s."""
    from vservo_cli.control import laws as control
    from vservo_cli.control.messages import Measurement
    from vservo_cli.experiment.loop import build
    from vservo_cli.experiment.scenario import load_scenario, servo_of

    sc = load_scenario("paper-table2-full")
    s = servo_of(sc, build(sc).believed)
    rng = np.random.default_rng(15)
    for _ in range(300):
        uv = rng.uniform([0, 0], [640, 480], (rng.integers(1, 12), 2))
        m = Measurement(0.0, np.arange(len(uv)), uv, *rng.uniform(-2.0, 2.0, 2))
        pt_M_cc = s.belief.rig.pantilt.pt_M_c(m.pan, m.tilt)
        a = s.head_rates(m, pt_M_cc, control.CentringLaw(0.7, 0.05))
        with kernels.using("python"):
            b = s.head_rates(m, pt_M_cc, control.CentringLaw(0.7, 0.05))
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "model",
    [
        {},
        {"gain_error": 0.05, "dead_band": 1e-3, "saturation": 0.3, "lag": 0.04, "noise": 1e-3},
        {"dead_band": 5e-3, "delay_steps": 2, "saturation": 0.1},
    ],
)
def test_arm_plant_matches_python(model):
    """The arm's plant over 200 periods of random commands that drive joints into their stops:
    every actuator imperfection on and off, compiled and in NumPy (the same noise drawn): the same q
    within 1e-12 and the same joints at their limits."""
    from vservo_cli.sim.plant import ActuatorModel, ArmPlant

    lower, upper = np.array([-1.0, -0.5, -2.0, 0.0]), np.array([1.0, 0.5, 2.0, 0.3])

    def trajectory():
        arm = ArmPlant(np.zeros(4), lower, upper, ActuatorModel(**model), seed=3)
        rng = np.random.default_rng(4)
        out = []
        for _ in range(200):
            arm.step(rng.normal(0.2, 0.4, 4), 0.04)  # drifting to the upper stops
            out.append((arm.q.copy(), arm.at_limit.copy()))
        return out

    a = trajectory()
    with kernels.using("python"):
        b = trajectory()
    hits = 0
    for (qa, la), (qb, lb) in zip(a, b, strict=True):
        np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(la, lb)
        hits += la.sum()
    assert hits > 10  # the stops were reached


@pytest.mark.parametrize("name", ["gantry6", "rov-arm6"])
def test_numeric_ik_matches_python(name):
    """The numeric inverse model (the one a perturbed arm needs) warm-started near the answer and from
    the middle of the ranges, with its damped steps compiled and in NumPy: the same status, each
    one's forward model at the pose asked, and from a warm start the same joints within 1e-9."""
    robot = robot_model.load_robot(name)
    rng = np.random.default_rng(16)
    for k in range(40):
        q = rng.uniform(robot.lower, robot.upper)
        m_M_e = robot_model.fk(robot, q)
        start = (
            robot.middle
            if k % 4 == 0
            else np.clip(q + rng.normal(0, 0.05, robot.nq), robot.lower, robot.upper)
        )
        a = ik.ik_numeric(robot, m_M_e, start)
        with kernels.using("python"):  # its step: geometry.damped_least_squares
            b = ik.ik_numeric(robot, m_M_e, start)
        assert a.status == b.status and len(a.solutions) == len(b.solutions)
        for x, y in zip(a.solutions, b.solutions, strict=True):
            for solution in (x, y):
                np.testing.assert_allclose(robot_model.fk(robot, solution), m_M_e, atol=1e-9)
            if k % 4:  # from the middle, rounding may lead the two to different branches, both right
                np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_posit_matches_python():
    """DeMenthon's POSIT from scratch (planar targets: both branches followed; 3D ones), compiled and
    in NumPy: the same candidate poses within 1e-9, and the pose refined from them the same within
    1e-7: the refinement stops at a relative gain of 1e-6, so starts 1e-16 apart may stop an
    iteration apart."""
    from vservo_cli.core.camera import Camera

    cam = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
    rng = np.random.default_rng(17)
    for k in range(240):
        o_P, xy, _ = scene(rng, [4, 5, 6, 8, 12, 20][k % 6], planar=k % 3 == 0)
        uv = xy * 800.0 + [320.0, 240.0]
        a, ra = pose.dementhon(o_P, xy), pose.estimate_pose(o_P, uv, cam)
        with kernels.using("python"):
            b, rb = pose.dementhon(o_P, xy), pose.estimate_pose(o_P, uv, cam)
        assert len(a) == len(b) and ra.status == rb.status
        for x, y in zip(
            sorted(a, key=lambda M: tuple(M.ravel())), sorted(b, key=lambda M: tuple(M.ravel())), strict=True
        ):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)
        if ra.c_M_o is not None:
            np.testing.assert_allclose(ra.c_M_o, rb.c_M_o, rtol=0, atol=1e-7)


def test_tag_corner_fits_match_python(visp_images):
    """The edge fits of the 12 tags of ViSP's AprilTag.pgm from OpenCV's corners, at several
    reaches and with corners jittered by up to 2 px (some samples then beyond the image's border,
    replicated): the same corners within 1e-9 px."""
    import cv2

    image = cv2.imread(str(visp_images / "AprilTag" / "AprilTag.pgm"), cv2.IMREAD_GRAYSCALE)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36H11)
    corners, _, _ = cv2.aruco.ArucoDetector(dictionary).detectMarkers(image)
    quads = np.array([np.asarray(c, dtype=float).reshape(4, 2) for c in corners])
    rng = np.random.default_rng(3)
    for reach in (1.0, 1.7, 2.5):
        for jitter in (0.0, 2.0):
            q = quads + rng.uniform(-jitter, jitter, quads.shape)
            r = np.full(len(q), reach)
            np.testing.assert_allclose(compiled.refine_quads(image, q, r), python.refine_quads(image, q, r), atol=1e-9)
    corner = np.array([[[-3.0, -2.0], [20.0, -1.0], [21.0, 18.0], [-2.0, 19.0]]])  # over the image's corner
    np.testing.assert_allclose(compiled.refine_quads(image, corner, np.array([2.5])),
                               python.refine_quads(image, corner, np.array([2.5])), atol=1e-9)  # fmt: skip


@pytest.mark.parametrize(
    "port",
    [
        {"kind": "flat", "distance": 0.02, "thickness": 0.01, "normal": (0.02, -0.01, 1.0)},
        {"kind": "flat", "distance": 0.0, "thickness": 0.003},
        {"kind": "dome", "radius": 0.05, "offset": (0.002, 0.0, 0.003)},
        {"kind": "dome", "radius": 0.05},
    ],
    ids=["flat-tilted", "flat-thin", "dome", "dome-centred"],
)
def test_refraction_through_a_port_matches_python(port):
    """housing.normalized, compiled and in NumPy, over points seen across a wide image and behind
    and at the port: the same rays to 1e-13 of their size (rays 40 wide at the most oblique), NaN alike;
    and housing.rays, the rays of pixels out to 56° off the axis, the same to 1e-13."""
    from vservo_cli.core.housing import Housing, normalized

    housing = Housing(medium_index=1.34, **port)
    rng = np.random.default_rng(21)
    c_P = np.c_[rng.uniform(-0.8, 0.8, (300, 2)), rng.uniform(0.3, 3.0, 300)]
    c_P[:5, 2] = [0.0, 0.01, 0.02, 0.025, 0.031]  # at and inside a flat port
    with kernels.using("compiled"):
        a = normalized(housing, c_P)
    with kernels.using("python"):
        b = normalized(housing, c_P)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a[np.isfinite(b)], b[np.isfinite(b)], rtol=1e-13, atol=1e-14)
    from vservo_cli.core.housing import rays

    xy = np.c_[rng.uniform(-1.5, 1.5, (300, 2))]
    with kernels.using("compiled"):
        a = np.hstack(rays(housing, xy))
    with kernels.using("python"):
        b = np.hstack(rays(housing, xy))
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a[np.isfinite(b)], b[np.isfinite(b)], rtol=1e-13, atol=1e-15)


def test_dot_noise_matches_python():
    """What the tracker adds to projected dots, frame after frame (the cylinder turning and moving,
    its ellipses computed again or held, dots coming into view and leaving it), compiled and in
    NumPy from the same draws: the errors and the whole carried state within 1e-12, and the ellipses
    recomputed on the same frames."""
    from tests.sequences import CAM, cylinder_poses
    from vservo_cli.io.target_file import load_target
    from vservo_cli.sim import centroid_noise
    from vservo_cli.sim.world import SHAPE_PX, SHAPE_RAD

    target = load_target("cylinder")
    noise = centroid_noise.load().kernel_parameters
    rng = np.random.default_rng(17)
    states = {b: (np.zeros((len(target.ids), kernels.STATE_COLUMNS)), np.zeros(kernels.SHAPE_SIZE)) for b in ("c", "p")}
    for st, _ in states.values():
        st[:, :2] = np.nan
    rebuilt, views = 0, set()
    for k, c_M_o in enumerate(cylinder_poses(60, turn=0.004)):
        c_M_o[:3, 3] += rng.normal(0, 1e-4 if k % 7 else 0.03, 3)  # creeping, now and then a jump
        rows, uv = python.seen(CAM, target.xyz, target.normal, c_M_o, 3.0, 0.25)
        draws = rng.standard_normal((4, len(rows)))
        views.add(tuple(rows))
        before = states["p"][1][1:].copy()
        args = (noise, CAM.px, CAM.py, 0.3, target.discs, c_M_o, rows.astype(float), np.ascontiguousarray(uv), draws)
        a = compiled.dot_noise(*args, *states["c"], SHAPE_PX, SHAPE_RAD)
        b = python.dot_noise(*args, *states["p"], SHAPE_PX, SHAPE_RAD)
        rebuilt += not np.array_equal(before, states["p"][1][1:])
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        for x, y in zip(states["c"], states["p"], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, equal_nan=True)
    assert 10 < rebuilt < 50 and len(views) >= 3  # both branches taken, dots in and out of view
    with pytest.raises(ValueError, match="rows"):
        compiled.dot_noise(*args[:6], np.array([1e6]), args[7][:1], args[8][:, :1], *states["c"], SHAPE_PX, SHAPE_RAD)
