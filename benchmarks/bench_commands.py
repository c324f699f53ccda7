"""Where a user waits on a command: `vservo pose` on a long tracks table, whole process, and its parts
in process — reading tracks.csv, the poses, writing poses.csv.

Run: python benchmarks/bench_commands.py [--frames N]
Target (issue 29): `vservo pose` on 40 000 frames ≤ 25 µs a frame through the command (134 µs when the
issue was written: the hand-written CSV reader 3.8 s and writer 1.7 s of its 7.8 s, the pose 1.1 s).
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.geometry import from_pose
from vservo_cli.experiment.pipeline import write_poses
from vservo_cli.io.camera_file import write_camera
from vservo_cli.io.tables import TRACK_COLUMNS, read_track_table, write_csv
from vservo_cli.io.target_file import load_target

CAM = Camera(820.0, 820.0, 192.0, 144.0, 384, 288)


def tracks_table(path: Path, frames: int) -> None:
    """mire2's five dots along a smooth path, 0.2 px of noise, every dot tracked."""
    target = load_target("mire2")
    rng = np.random.default_rng(0)
    rows = []
    for k in range(frames):
        c_M_o = from_pose(np.array([0.01 * np.sin(k / 200), -0.01, 0.8 + 0.05 * np.cos(k / 300)]),
                          np.array([0.1 * np.sin(k / 500), 0.05, 0.02]))  # fmt: skip
        uv = project(CAM, target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3]) + rng.normal(0, 0.2, (5, 2))
        rows += [[k, k / 25, k * 40_000_000, d, u, v, 320.0, "tracked"] for d, (u, v) in zip(target.ids, uv, strict=True)]
    write_csv(path, TRACK_COLUMNS, rows, [], {})


def seconds(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=40_000)
    n = ap.parse_args().frames
    folder = Path(tempfile.mkdtemp())
    tracks, camera, poses = folder / "tracks.csv", folder / "cam.yaml", folder / "poses.csv"
    tracks_table(tracks, n)
    write_camera(CAM, camera)
    command = [sys.executable, "-m", "vservo_cli", "--quiet", "pose", str(tracks), "--target", "mire2",
               "--camera", str(camera), "--out", str(poses)]  # fmt: skip
    whole = min(seconds(lambda: subprocess.run(command, check=True)) for _ in range(2))
    tables = []
    read = seconds(lambda: tables.append(read_track_table(tracks)))
    target = load_target("mire2")
    posing = seconds(lambda: write_poses(poses, tables[0], target, CAM, "dementhon-lm", False, [], {}))
    rows = [
        ["vservo pose, whole process", n, 1e6 * whole / n, "≤ 25"],
        ["read_track_table (in process)", n, 1e6 * read / n, "—"],
        ["poses and poses.csv (in process)", n, 1e6 * posing / n, "—"],
    ]
    report("commands", ["figure", "frames", "us_per_frame", "target_us"], rows)


if __name__ == "__main__":
    main()
