"""camera.py against OpenCV's projectPoints and undistortPoints, and ViSP's one-term model by hand."""

import cv2
import numpy as np
import pytest

from vservo_cli.core.camera import (
    Camera,
    fit_visp_distortion,
    normalized_to_pixel,
    pixel_to_normalized,
    project,
    with_error,
)
from vservo_cli.core.errors import VservoError

rng = np.random.default_rng(11)
DISTORTIONS = {
    "plumb_bob": (-0.28, 0.09, 0.0012, -0.0008, -0.01),
    "four": (0.05, -0.02, 0.001, 0.002),
    "rational": (0.3, -0.1, 0.001, -0.002, 0.02, 0.35, -0.08, 0.03),
    "thin_prism": (0.1, -0.05, 0.001, 0.0005, 0.0, 0.0, 0.0, 0.0, 0.002, -0.001, 0.0015, 0.0007),
}


def points(n: int = 200) -> np.ndarray:
    return rng.uniform([-0.4, -0.3, 1.0], [0.4, 0.3, 2.0], (n, 3))


@pytest.mark.parametrize("name", DISTORTIONS)
def test_projection_matches_opencv(name):
    """project() equals cv2.projectPoints for every supported OpenCV coefficient count."""
    cam = Camera(612.3, 608.9, 318.2, 243.7, 640, 480, dist=DISTORTIONS[name])
    P = points()
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), cam.K, np.array(cam.dist))
    np.testing.assert_allclose(project(cam, P), ref.reshape(-1, 2), atol=1e-9)


@pytest.mark.parametrize("name", DISTORTIONS)
def test_unprojection_inverts_projection_and_matches_opencv(name):
    """pixel_to_normalized undoes the distortion to 1e-9, and agrees with cv2.undistortPoints."""
    cam = Camera(612.3, 608.9, 318.2, 243.7, 640, 480, dist=DISTORTIONS[name])
    P = points()
    xy = P[:, :2] / P[:, 2:]
    uv = normalized_to_pixel(cam, xy)
    np.testing.assert_allclose(pixel_to_normalized(cam, uv), xy, atol=1e-9)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, np.array(cam.dist), criteria=criteria)
    np.testing.assert_allclose(pixel_to_normalized(cam, uv), ref.reshape(-1, 2), atol=1e-7)


def test_visp_model_by_hand():
    """ViSP: u = u0 + px·x(1 + kud r²) on projection, x = (u − u0)/px·(1 + kdu r_d²) on unprojection."""
    cam = Camera(600.0, 590.0, 320.0, 240.0, kud=-0.2, kdu=0.21)
    x, y = 0.3, -0.2
    r2 = x * x + y * y
    np.testing.assert_allclose(
        normalized_to_pixel(cam, [[x, y]]),
        [[320 + 600 * x * (1 - 0.2 * r2), 240 + 590 * y * (1 - 0.2 * r2)]],
        atol=1e-12,
    )
    u, v = 400.0, 100.0
    xd, yd = (u - 320) / 600, (v - 240) / 590
    rd2 = xd * xd + yd * yd
    np.testing.assert_allclose(
        pixel_to_normalized(cam, [[u, v]]), [[xd * (1 + 0.21 * rd2), yd * (1 + 0.21 * rd2)]], atol=1e-15
    )


def test_visp_kud_is_opencv_k1():
    """A ViSP camera projects exactly as the OpenCV camera whose only coefficient is k1 = kud."""
    cam = Camera(600.0, 590.0, 320.0, 240.0, kud=-0.17, kdu=0.18)
    P = points()
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), cam.K, cam.opencv_dist())
    np.testing.assert_allclose(project(cam, P), ref.reshape(-1, 2), atol=1e-9)


def test_visp_fit_is_exact_for_k1_only():
    """Fitting ViSP's model to a k1-only OpenCV camera gives kud = k1 exactly; kdu, a one-term inverse,
    stays within 2 px of the exact inverse over the whole image (ViSP's model can do no better)."""
    cam = Camera(600.0, 590.0, 320.0, 240.0, 640, 480, dist=(-0.15, 0.0, 0.0, 0.0, 0.0))
    visp, err = fit_visp_distortion(cam)
    assert visp.kud == pytest.approx(-0.15, abs=1e-12)
    assert err < 1e-9
    uv = rng.uniform([0, 0], [640, 480], (100, 2))
    assert np.abs(pixel_to_normalized(visp, uv) - pixel_to_normalized(cam, uv)).max() * 600 < 2.0


def test_camera_error_scales_the_four_intrinsics():
    """camera_error=E multiplies px, py, u0, v0 by 1 + E (the paper's "calibration +20 %")."""
    cam = Camera(600.0, 590.0, 320.0, 240.0, 640, 480, dist=(0.1, 0, 0, 0, 0))
    e = with_error(cam, 0.2)
    assert (e.px, e.py, e.u0, e.v0) == pytest.approx((720.0, 708.0, 384.0, 288.0))
    assert e.dist == cam.dist and e.width == 640
    with pytest.raises(VservoError, match="non-positive"):
        with_error(cam, -1.0)


def test_invalid_cameras_are_refused():
    """Non-positive focal lengths, odd coefficient counts and two models at once are errors."""
    with pytest.raises(VservoError, match="invalid intrinsics"):
        Camera(0.0, 500.0, 320.0, 240.0)
    with pytest.raises(VservoError, match="3 distortion coefficients"):
        Camera(500.0, 500.0, 320.0, 240.0, dist=(0.1, 0.2, 0.3))
    with pytest.raises(VservoError, match="not both"):
        Camera(500.0, 500.0, 320.0, 240.0, dist=(0.1, 0, 0, 0, 0), kud=0.1)
