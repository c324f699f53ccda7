"""Rendered sequences with known truth, as Frames or as files on disk."""

from pathlib import Path

import cv2
import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.geometry import from_pose
from vservo_cli.core.target import Target
from vservo_cli.io.recording import Frame
from vservo_cli.sim.render import RenderOptions, render

CAM = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)


def plate_poses(n: int) -> list[np.ndarray]:
    """A plate drifting and turning in front of the camera, about 0.5 m away."""
    return [
        from_pose(
            np.array([0.03 * np.sin(k / 9), 0.02 * np.cos(k / 7), 0.5 + 0.002 * k]),
            np.array([0.35 + 0.004 * k, -0.2, 0.1 + 0.01 * k]),
        )
        for k in range(n)
    ]


def cylinder_poses(n: int, turn: float = 0.06) -> list[np.ndarray]:
    """The cylinder seen from the side, turning about its own axis by ``turn`` rad a frame."""
    side = from_pose(np.array([0.01, -0.01, 0.55]), np.array([0.0, np.pi / 2, 0.0]))
    return [side @ from_pose(np.zeros(3), np.array([0.0, 0.0, 0.2 + turn * k])) for k in range(n)]


def rendered(
    target: Target, poses: list[np.ndarray], options: RenderOptions = RenderOptions(), cam: Camera = CAM
):
    """Frames and their truth (one `Rendered` a frame); the noise differs frame to frame."""
    frames, truth = [], []
    for k, M in enumerate(poses):
        r = render(target, cam, M, RenderOptions(**{**options.__dict__, "seed": options.seed + k}))
        frames.append(Frame(k, k * 40_000_000, r.image, f"frame {k}"))
        truth.append(r)
    return frames, truth


def write_images(folder: Path, frames: list[Frame]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for f in frames:
        cv2.imwrite(str(folder / f"image.{f.index:04d}.png"), f.image)
    return folder
