"""The renderer's sensor noise: Gaussian of the σ asked, independent per pixel, seeded."""

import numpy as np

from tests.sequences import CAM
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions, render


def noise_of(sigma: float, seed: int, scene: float = 128.0) -> np.ndarray:
    """A frame with nothing in view but the scene's grey level, less that level."""
    behind = np.eye(4)
    behind[2, 3] = -1.0  # the target behind the camera: no dot drawn
    frame = render(load_target("mire2"), CAM, behind, RenderOptions(scene=scene, noise=sigma, seed=seed))
    assert not frame.visible.any()
    return frame.image.astype(float) - scene


def test_noise_has_the_sigma_asked_and_no_correlation():
    """σ 20 on grey 128 (no saturation): the image's noise has mean 0 and standard deviation
    √(σ² + 1/12) (the rounding to grey levels adds a uniform ±0.5) within 0.5 %, a normal's
    kurtosis (3 within 0.05), and no correlation between neighbours (|r| < 0.01, the sampling
    scatter being 0.002)."""
    e = noise_of(20.0, seed=7)
    assert abs(e.mean()) < 0.1
    assert abs(e.std() / np.sqrt(400 + 1 / 12) - 1) < 0.005
    assert abs(np.mean(e**4) / e.var() ** 2 - 3) < 0.05
    for a, b in ((e[:, 1:], e[:, :-1]), (e[1:], e[:-1])):
        assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.01


def test_noise_is_seeded():
    """The same seed gives the same frame; another seed, or a seed beyond a C int, another one."""
    a, b = noise_of(3.0, seed=1), noise_of(3.0, seed=1)
    assert np.array_equal(a, b)
    for other in (2, 2**40):
        c = noise_of(3.0, seed=other)
        assert np.mean(a != c) > 0.5 and abs(c.std() / np.sqrt(9 + 1 / 12) - 1) < 0.02


def plate_facing(t: np.ndarray, thetau: np.ndarray) -> np.ndarray:
    """c_M_o of the tag plate at ``t``, turned by ``thetau`` from facing the camera squarely."""
    from vservo_cli.core.geometry import from_pose

    return from_pose(t, thetau) @ np.diag([1.0, -1.0, -1.0, 1.0])


def test_a_tag_is_its_print_through_the_camera():
    """The tag plate rendered under a pinhole (a homography warp) and under a camera whose distortion
    is negligible (each sub-pixel's ray undistorted and traced to the plane): the two images agree
    to a grey level; in a ray trace written here, each pixel centre's ray meets the plane in the
    cell whose level the image has, wherever the pixel lies inside a cell."""
    import cv2

    from vservo_cli.core.camera import Camera

    target = load_target("tag-plate")
    pinhole = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
    distorted = Camera(800.0, 800.0, 320.0, 240.0, 640, 480, dist=(1e-12, 0.0, 0.0, 0.0, 0.0))
    c_M_o = plate_facing(np.array([0.01, -0.02, 0.5]), np.array([0.2, 0.3, 0.05]))
    a = render(target, pinhole, c_M_o, RenderOptions()).image.astype(int)
    b = render(target, distorted, c_M_o, RenderOptions()).image.astype(int)
    assert np.mean(np.abs(a - b) <= 1) > 0.999
    tag = target.tags[2]
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36H11)
    square = cv2.aruco.generateImageMarker(d, tag.id, 8, borderBits=1)  # 8 cells, black border included
    c_M_t = c_M_o @ tag.o_M_t
    R, t = c_M_t[:3, :3], c_M_t[:3, 3]
    vs, us = np.mgrid[0:480, 0:640]
    rays = np.stack([(us - 320.0) / 800.0, (vs - 240.0) / 800.0, np.ones_like(us, dtype=float)], axis=-1)
    depth = (R[:, 2] @ t) / (rays @ R[:, 2])
    q = (rays * depth[..., None] - t) @ R  # pixel centres on the tag's plane
    cell = tag.size / 8
    col, row = (q[..., 0] + tag.size / 2) / cell, (tag.size / 2 - q[..., 1]) / cell
    well_inside = (np.abs(col - np.round(col)) > 0.3) & (np.abs(row - np.round(row)) > 0.3)  # not near a cell edge
    inside = well_inside & (col >= 0) & (col < 8) & (row >= 0) & (row < 8)
    expected = np.where(square[row[inside].astype(int), col[inside].astype(int)] > 0, 235, 20)
    assert inside.sum() > 400 and np.mean(np.abs(a[inside] - expected) <= 1) > 0.99
