"""Pose estimation against the truth of synthetic scenes and against OpenCV's solvers."""

import math

import cv2
import numpy as np
import pytest

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.geometry import from_pose, thetau
from vservo_cli.kernels import reprojection_cost
from vservo_cli.vision.pose import cramer_rao, dementhon, estimate_pose, refine_lm

CAM = Camera(800.0, 780.0, 320.0, 240.0, 640, 480)
rng = np.random.default_rng(2002)


def random_pose(depth=(0.6, 1.5), tilt=0.9) -> np.ndarray:
    """The target at a random place in front of the camera, turned by up to ``tilt`` rad."""
    z = rng.uniform(*depth)
    t = np.array([rng.uniform(-0.15, 0.15) * z, rng.uniform(-0.1, 0.1) * z, z])
    axis = rng.normal(size=3)
    return from_pose(t, rng.uniform(0, tilt) * axis / np.linalg.norm(axis))


def random_target(n: int, planar: bool) -> np.ndarray:
    """Dots spread round a plate of about 16 cm as real targets are (no three nearly on a line),
    with up to ±5 cm of relief when not planar."""
    a = 2 * np.pi * (np.arange(n) + rng.uniform(-0.25, 0.25, n)) / n
    r = rng.uniform(0.04, 0.08, n)
    z = np.zeros(n) if planar else rng.uniform(-0.05, 0.05, n)
    return np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)


def image(o_P, c_M_o, cam=CAM, noise=0.0):
    uv = project(cam, o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3])
    return uv + rng.normal(0.0, noise, uv.shape) if noise else uv


def pose_error(A, B) -> tuple[float, float]:
    """Translation error (m) and rotation error (rad) between two poses."""
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), float(np.linalg.norm(thetau(A[:3, :3].T @ B[:3, :3])))


@pytest.mark.parametrize("planar", [False, True], ids=["non-planar", "planar"])
@pytest.mark.parametrize("n", [4, 6, 12])
def test_noise_free_pose_is_exact(backend, planar, n):
    """From scratch (DeMenthon then LM), 100 random noise-free scenes give the pose within 1e-9."""
    worst = 0.0
    for _ in range(100):
        o_P, c_M_o = random_target(n, planar), random_pose()
        r = estimate_pose(o_P, image(o_P, c_M_o), CAM)
        assert r.status == "ok"
        worst = max(worst, np.abs(r.c_M_o - c_M_o).max())
    assert worst < 1e-9


@pytest.mark.parametrize("planar", [False, True], ids=["non-planar", "planar"])
def test_agrees_with_opencv_sqpnp_refined_by_lm(planar):
    """On noisy scenes our pose's reprojection error is never above that of OpenCV's SQPnP +
    solvePnPRefineLM, and where both reach the same minimum the poses agree to 1 % of their σ."""
    same = 0
    for _ in range(50):
        o_P, c_M_o = random_target(8, planar), random_pose()
        uv = image(o_P, c_M_o, noise=0.5)
        result = estimate_pose(o_P, uv, CAM)
        _, rvec, tvec = cv2.solvePnP(o_P, uv, CAM.K, None, flags=cv2.SOLVEPNP_SQPNP)
        criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-15)
        rvec, tvec = cv2.solvePnPRefineLM(o_P, uv, CAM.K, None, rvec, tvec, criteria)
        theirs = from_pose(tvec.ravel(), rvec.ravel())
        xy = (uv - [CAM.u0, CAM.v0]) / [CAM.px, CAM.py]
        ours_cost, their_cost = (
            reprojection_cost(o_P, xy, result.c_M_o, CAM.px, CAM.py),
            reprojection_cost(o_P, xy, theirs, CAM.px, CAM.py),
        )
        assert ours_cost <= their_cost * (1 + 1e-8)  # our LM stops on its gain tolerance
        if their_cost <= ours_cost * (1 + 1e-6):
            same += 1
            dt, dr = pose_error(result.c_M_o, theirs)
            assert dt < 0.01 * np.linalg.norm(result.std[:3]) and dr < 0.01 * np.linalg.norm(result.std[3:])
    assert same >= 45


def test_opencv_methods_give_the_same_pose():
    """--method opencv-sqpnp and opencv-iterative (warm-started) land on the truth of a clean scene."""
    o_P, c_M_o = random_target(6, False), random_pose()
    uv = image(o_P, c_M_o)
    for method, previous in [
        ("opencv-sqpnp", None),
        ("opencv-iterative", c_M_o @ from_pose([0.01, 0, 0], [0.02, 0, 0])),
    ]:
        r = estimate_pose(o_P, uv, CAM, method=method, previous=previous)
        assert r.status == "ok" and max(pose_error(r.c_M_o, c_M_o)) < 1e-6


def test_planar_posit_keeps_both_branches_and_the_residual_chooses():
    """A tilted plate far away has two POSIT poses mirrored about the line of sight, both in front of
    the camera; DeMenthon returns both and the pose is the one with the smaller residual: the truth."""
    o_P = np.array([[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0], [-0.05, 0.05, 0], [0.0, 0.02, 0]])
    c_M_o = from_pose(np.array([0.02, -0.01, 1.2]), np.array([0.5, 0.3, 0.1]))
    uv = image(o_P, c_M_o)
    xy = (uv - [CAM.u0, CAM.v0]) / [CAM.px, CAM.py]
    refined = [refine_lm(o_P, xy, M, CAM.px, CAM.py) for M in dementhon(o_P, xy)]
    # the candidates (each branch's scaled orthographic start and POSIT result) settle in two minima
    minima = {round(r.cost, 20): r for r in refined}
    refined = sorted(minima.values(), key=lambda r: r.cost)
    assert len(refined) == 2
    normals = [r.c_M_o[:3, 2] for r in refined]
    assert all((o_P @ r.c_M_o[:3, :3].T + r.c_M_o[:3, 3])[:, 2].min() > 0 for r in refined)
    assert math.degrees(math.acos(np.clip(normals[0] @ normals[1], -1, 1))) > 20  # two distinct tilts
    assert refined[0].cost < 1e-15 < refined[1].cost
    assert max(pose_error(refined[0].c_M_o, c_M_o)) < 1e-9
    assert max(pose_error(estimate_pose(o_P, uv, CAM).c_M_o, c_M_o)) < 1e-9


def test_positive_depth_on_nearly_planar_sets():
    """Nearly planar targets (1 mm of relief) always give a pose in front of the camera."""
    for _ in range(200):
        o_P = random_target(5, True)
        o_P[:, 2] = rng.uniform(-0.001, 0.001, 5)
        c_M_o = random_pose(depth=(1.0, 2.0), tilt=1.2)
        uv = image(o_P, c_M_o, noise=0.3)
        r = estimate_pose(o_P, uv, CAM)
        assert r.status == "ok"
        assert (o_P @ r.c_M_o[:3, :3].T + r.c_M_o[:3, 3])[:, 2].min() > 0


@pytest.mark.parametrize(
    "case,status",
    [
        ("three points", "too-few-points"),
        ("collinear model", "degenerate"),
        ("coincident model", "degenerate"),
        ("edge-on plane", "degenerate"),
        ("nan pixel", "degenerate"),
        ("inf model", "degenerate"),
        ("behind the camera", "diverged"),
    ],
)
def test_degenerate_inputs_are_a_status_not_a_crash(backend, case, status):
    """Every degenerate input gives its status and no pose."""
    o_P, c_M_o = random_target(6, False), random_pose()
    uv = image(o_P, c_M_o)
    if case == "three points":
        o_P, uv = o_P[:3], uv[:3]
    elif case == "collinear model":
        o_P = np.outer(np.linspace(-0.1, 0.1, 6), [1.0, 0.5, 0.2])
    elif case == "coincident model":
        o_P = np.tile([0.01, 0.02, 0.03], (6, 1))
    elif case == "edge-on plane":
        o_P = random_target(6, True)
        uv = image(o_P, from_pose(np.array([0, 0, 1.0]), np.array([np.pi / 2, 0, 0])))
    elif case == "nan pixel":
        uv[2, 0] = np.nan
    elif case == "inf model":
        o_P[1, 1] = np.inf
    elif case == "behind the camera":
        o_P = 3 * o_P  # a large target close by: its mirror image in front fits nowhere near
        behind = from_pose(np.array([0.0, 0.0, -0.5]), np.zeros(3))
        c_P = o_P @ behind[:3, :3].T + behind[:3, 3]
        uv = np.stack(
            [CAM.u0 + CAM.px * c_P[:, 0] / c_P[:, 2], CAM.v0 + CAM.py * c_P[:, 1] / c_P[:, 2]], axis=1
        )
    r = estimate_pose(o_P, uv, CAM)
    assert (r.status, r.c_M_o) == (status, None)


def test_standard_deviations_match_the_spread_of_noisy_poses(backend):
    """The reported σ of every parameter is within 20 % of the spread over 400 noisy frames."""
    o_P, c_M_o = random_target(8, False), random_pose()
    params, stds = [], []
    for _ in range(400):
        r = estimate_pose(o_P, image(o_P, c_M_o, noise=0.5), CAM, previous=c_M_o)
        params.append(np.concatenate([r.c_M_o[:3, 3], thetau(r.c_M_o[:3, :3])]))
        stds.append(r.std)
    np.testing.assert_allclose(np.mean(stds, axis=0), np.std(params, axis=0), rtol=0.2)


@pytest.mark.parametrize("planar", [False, True], ids=["non-planar", "planar"])
def test_efficiency_at_the_cramer_rao_bound(planar):
    """With 0.5 px Gaussian noise the RMS errors of dementhon-lm are within 10 % of the Cramér–Rao
    bound (fixed seed, 300 frames; the benchmark checks 5 % with more frames)."""
    local = np.random.default_rng(7 + planar)
    o_P = local.uniform(-0.08, 0.08, (8, 3))
    if planar:
        o_P[:, 2] = 0
    c_M_o = from_pose(np.array([0.03, -0.02, 0.9]), np.array([0.3, -0.4, 0.2]))
    clean = image(o_P, c_M_o)
    errs = []
    for _ in range(300):
        r = estimate_pose(o_P, clean + local.normal(0, 0.5, clean.shape), CAM)
        errs.append(pose_error(r.c_M_o, c_M_o))
    crb = cramer_rao(o_P, c_M_o, CAM, 0.5)
    bound_t, bound_r = math.sqrt(np.trace(crb[:3, :3])), math.sqrt(np.trace(crb[3:, 3:]))
    rms_t, rms_r = np.sqrt(np.mean(np.square(errs), axis=0))
    assert rms_t / bound_t == pytest.approx(1.0, abs=0.1)
    assert rms_r / bound_r == pytest.approx(1.0, abs=0.1)


def test_robust_mode_drops_the_one_mis_tracked_dot(backend):
    """A dot 15 px off drags the plain pose; --robust finds it, says which, and keeps the truth."""
    o_P, c_M_o = random_target(7, False), random_pose()
    uv = image(o_P, c_M_o, noise=0.2)
    uv[4] += [12.0, -9.0]
    plain = estimate_pose(o_P, uv, CAM)
    robust = estimate_pose(o_P, uv, CAM, robust=True)
    assert robust.dropped == 4 and robust.n_points == 6 and robust.rms_px < 0.5
    assert pose_error(robust.c_M_o, c_M_o)[0] < pose_error(plain.c_M_o, c_M_o)[0] / 3
    clean = estimate_pose(o_P, image(o_P, c_M_o, noise=0.2), CAM, robust=True)
    assert clean.dropped is None and clean.n_points == 7


def test_warm_start_follows_a_moving_plate_without_flipping(backend):
    """Frame after frame, warm-started poses of a moving plate stay on the true branch of the planar
    ambiguity (its mirror pose lies about a radian away): within 0.1 rad of the truth in every frame."""
    o_P = random_target(5, True)
    c_M_o = from_pose(np.array([0.02, -0.01, 0.8]), np.array([0.6, 0.3, 0.0]))
    previous = estimate_pose(o_P, image(o_P, c_M_o), CAM).c_M_o
    for k in range(100):
        c_M_o = from_pose(np.array([0.002, -0.001, 0.004]), np.array([0.002, 0.004, -0.015])) @ c_M_o
        r = estimate_pose(o_P, image(o_P, c_M_o, noise=0.3), CAM, previous=previous)
        assert r.status == "ok"
        dt, dr = pose_error(r.c_M_o, c_M_o)
        assert dr < 0.1 and dt < 0.02, k
        previous = r.c_M_o


def test_a_sequence_in_runs_is_the_frame_by_frame_sequence(backend):
    """`estimate_pose_run` (the warm-started frames in runs of one kernel call) gives
    `estimate_poses`' results exactly, through frames with too few dots, degenerate ones, a jump
    that defeats the warm start and a start without a pose."""
    from vservo_cli.vision.pose import estimate_pose_run, estimate_poses

    o_P, c_M_o, frames = random_target(6, False), from_pose(np.array([0.01, 0.0, 0.9]), np.array([0.2, 0.1, 0.0])), []
    for k in range(120):
        c_M_o = from_pose(np.array([0.001, 0.0, 0.002]), np.array([0.003, -0.002, 0.01])) @ c_M_o
        uv = image(o_P, c_M_o, noise=0.2)
        keep = np.arange(6) if k % 17 else np.arange(3)  # too few dots
        if k == 40:
            uv = uv + np.array([60.0, -45.0])  # the warm start ends far: from scratch
        if k == 70:
            uv[:] = uv[0]  # every dot on one pixel: degenerate
        frames.append((o_P[keep], uv[keep]))
    frames.insert(0, (o_P[:2], image(o_P, c_M_o)[:2]))  # no first pose
    ends = np.cumsum([len(p) for p, _ in frames])
    run = list(estimate_pose_run(np.concatenate([p for p, _ in frames]), np.concatenate([u for _, u in frames]), ends, CAM))
    one = list(estimate_poses(frames, CAM))
    assert [r.status for r in run] == [r.status for r in one]
    assert {r.status for r in run} == {"ok", "too-few-points", "degenerate"}
    for a, b in zip(run, one, strict=True):
        assert (a.n_points, a.iterations, a.rms_px == b.rms_px or math.isnan(b.rms_px)) == (b.n_points, b.iterations, True)
        for x, y in ((a.c_M_o, b.c_M_o), (a.std, b.std)):
            assert (x is None) == (y is None)
            if x is not None:
                np.testing.assert_array_equal(x, y)
