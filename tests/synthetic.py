"""Synthetic views of a planar calibration pattern, rendered from a known camera at known poses."""

import cv2
import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.geometry import from_pose

TEXTURE_PX_PER_M = 8000.0
SUPERSAMPLE = 4


def chessboard_texture(rows: int, cols: int, square: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """A chessboard with rows x cols inner corners, and the texture-pixel → board-metre matrix.

    Inner corner (i, j) is at board point (j·square, i·square, 0).
    """
    s = TEXTURE_PX_PER_M
    w, h = (cols + 1) * square + 2 * margin, (rows + 1) * square + 2 * margin
    W, H = round(w * s), round(h * s)
    y, x = np.mgrid[0:H, 0:W]
    bx, by = (x + 0.5) / s - margin, (y + 0.5) / s - margin
    inside = (bx >= 0) & (by >= 0) & (bx < (cols + 1) * square) & (by < (rows + 1) * square)
    black = ((np.floor(bx / square) + np.floor(by / square)) % 2 == 0) & inside
    texture = np.where(black, 20, 235).astype(np.uint8)
    # board point = A @ texture pixel (pixel centres at integers), the first inner corner at the origin
    o = 0.5 / s - margin - square
    A = np.array([[1 / s, 0, o], [0, 1 / s, o], [0, 0, 1]])
    return texture, A


def render_plane(cam: Camera, c_M_b: np.ndarray, texture: np.ndarray, A: np.ndarray) -> np.ndarray:
    """The pinhole (undistorted) image of a planar texture at pose c_M_b, anti-aliased by supersampling."""
    f = SUPERSAMPLE
    # pixel (u, v) of the final image covers the supersampled pixels around f·u + (f − 1)/2
    S = np.array([[f, 0, (f - 1) / 2], [0, f, (f - 1) / 2], [0, 0, 1]])
    H = S @ cam.K @ c_M_b[:3, [0, 1, 3]] @ A
    big = cv2.warpPerspective(
        texture, H, (cam.width * f, cam.height * f), flags=cv2.INTER_LINEAR, borderValue=128
    )
    return cv2.resize(big, (cam.width, cam.height), interpolation=cv2.INTER_AREA)


def calibration_views(cam: Camera, n: int, seed: int = 0) -> list[np.ndarray]:
    """Poses of a board 0.4–0.6 m away, tilted up to 35° about varied axes, centred in the view."""
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(n):
        tilt = np.deg2rad(rng.uniform(15, 35)) * _unit(np.append(rng.normal(size=2), 0.2 * rng.normal()))
        poses.append(
            from_pose(
                np.array([-0.11, -0.08, 0.0]) + rng.uniform([-0.04, -0.04, 0.4], [0.04, 0.04, 0.6]), tilt
            )
        )
    return poses


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)
