"""Poses on ViSP's real mire-2 sequence, and `vservo pose` run as a user runs it."""

import csv
import itertools
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.dots import mire2_dots
from tests.helpers import run_vservo
from vservo_cli.core.geometry import thetau
from vservo_cli.io.camera_file import read_camera
from vservo_cli.io.target_file import load_target
from vservo_cli.vision.pose import estimate_poses

CALIB = Path(__file__).resolve().parents[2] / "calib"


@pytest.fixture(scope="module")
def mire2_tracks(visp_images) -> list[np.ndarray]:
    """The five dots of every mire-2 frame, found by a plain per-frame detector (tests/dots.py)."""
    dots, previous = [], None
    for k in range(1, 502):
        gray = cv2.imread(str(visp_images / f"mire-2/image.{k:04d}.pgm"), cv2.IMREAD_GRAYSCALE)
        previous = mire2_dots(gray, previous)
        assert previous is not None, f"frame {k}"
        dots.append(previous)
    return dots


@pytest.mark.slow
def test_mire2_poses_are_continuous_and_match_opencv(mire2_tracks):
    """From the four corner dots, all 501 poses are found warm-started, with no branch flip (no frame
    turns by more than 0.06 rad), and each equals the nearest of OpenCV's IPPE solutions refined by its
    LM to 1e-6 rad."""
    target, cam = load_target("mire2"), read_camera(CALIB / "mire2.ros.yaml")
    results = list(estimate_poses(((target.xyz[:4], d[:4]) for d in mire2_tracks), cam))
    assert [r.status for r in results] == ["ok"] * 501
    turns = [
        np.linalg.norm(thetau(a.c_M_o[:3, :3].T @ b.c_M_o[:3, :3])) for a, b in itertools.pairwise(results)
    ]
    assert max(turns) < 0.06
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-15)
    for d, r in zip(mire2_tracks, results, strict=True):
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(target.xyz[:4], d[:4], cam.K, None, flags=cv2.SOLVEPNP_IPPE)
        gaps = []
        for rvec, tvec in zip(rvecs, tvecs, strict=True):
            rvec, tvec = cv2.solvePnPRefineLM(target.xyz[:4], d[:4], cam.K, None, rvec, tvec, criteria)
            gaps.append(np.linalg.norm(thetau(r.c_M_o[:3, :3].T @ cv2.Rodrigues(rvec)[0])))
        assert min(gaps) < 1e-6


def write_tracks(path: Path, frames: list[np.ndarray], statuses=None) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "t", "dot", "u", "v", "area", "status"])
        for k, dots in enumerate(frames):
            for dot, (u, v) in enumerate(dots):
                status = statuses(k, dot) if statuses else "tracked"
                w.writerow([k, k / 25, dot, u, v, 100, status])


@pytest.mark.slow
def test_cli_pose_writes_every_frame(mire2_tracks, tmp_path):
    """`vservo pose` on a tracks.csv of the five mire-2 dots writes one ok row per frame, using only
    tracked or reacquired dots, with standard deviations and a sidecar."""

    def lost(k, dot):
        return "lost" if (k % 50 == 7 and dot == 1) else ("reacquired" if k % 50 == 8 else "tracked")

    write_tracks(tmp_path / "tracks.csv", mire2_tracks, lost)
    r = run_vservo(
        "pose",
        tmp_path / "tracks.csv",
        "--target",
        "mire2",
        "--camera",
        CALIB / "mire2.ros.yaml",
        "--out",
        tmp_path / "poses.csv",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["statuses"] == {"ok": 501}
    with open(tmp_path / "poses.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 501 and list(rows[0])[:12] == [
        "frame",
        "t",
        "stamp_ns",
        "tx",
        "ty",
        "tz",
        "tux",
        "tuy",
        "tuz",
        "n_points",
        "rms_px",
        "status",
    ]
    assert {row["n_points"] for k, row in enumerate(rows) if k % 50 == 7} == {"4"}
    assert all(0 < float(row["std_tz"]) < 0.01 and float(row["rms_px"]) < 2 for row in rows)
    assert json.loads((tmp_path / "poses.meta.json").read_text())["parameters"]["method"] == "dementhon-lm"


@pytest.mark.slow
def test_cli_pose_reports_frames_without_pose_and_fails_when_none(tmp_path):
    """Frames with three usable dots are too-few-points rows; when no frame has a pose, exit 1."""
    square = np.array([[100.0, 100], [200, 100], [200, 200], [100, 200], [150, 150]])
    write_tracks(tmp_path / "t.csv", [square, square], lambda k, dot: "lost" if dot < 2 else "tracked")
    r = run_vservo(
        "pose",
        tmp_path / "t.csv",
        "--target",
        "mire2",
        "--camera",
        CALIB / "mire2.ros.yaml",
        "--out",
        tmp_path / "p.csv",
    )
    assert r.returncode == 1 and "no frame gave a pose (too-few-points)" in r.stderr
    with open(tmp_path / "p.csv") as f:
        assert [row["status"] for row in csv.DictReader(f)] == ["too-few-points"] * 2


@pytest.mark.slow
@pytest.mark.parametrize(
    "case,needle",
    [
        ("missing tracks", "missing.csv: no such file"),
        ("no status column", "missing column 'status'"),
        ("unknown dot", "dot 9 is not in target 'mire2'"),
        ("bad number", "column 'u' holds 'abc', not a number"),
        ("unknown target", "nosuch: no such file, nor a built-in target"),
        ("broken camera", "cam.yaml: not a camera file"),
    ],
)
def test_cli_pose_bad_input(tmp_path, case, needle):
    """Bad input as a user makes it: exit 2, one line naming the file, key or dot."""
    tracks, target, camera = tmp_path / "t.csv", "mire2", CALIB / "mire2.ros.yaml"
    write_tracks(tracks, [np.array([[100.0, 100], [200, 100], [200, 200], [100, 200], [150, 150]])])
    if case == "missing tracks":
        tracks = tmp_path / "missing.csv"
    elif case == "no status column":
        tracks.write_text("frame,t,dot,u,v,area\n0,0,0,1,2,3\n")
    elif case == "unknown dot":
        tracks.write_text(tracks.read_text() + "0,0,9,10,10,5,tracked\n")
    elif case == "bad number":
        tracks.write_text(tracks.read_text() + "0,0,1,abc,10,5,tracked\n")
    elif case == "unknown target":
        target = "nosuch"
    elif case == "broken camera":
        camera = tmp_path / "cam.yaml"
        camera.write_text("camera_matrix: {rows: 3}\n")
    r = run_vservo("pose", tracks, "--target", target, "--camera", camera, "--out", tmp_path / "p.csv")
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.slow
def test_track_with_poses_writes_what_pose_writes_from_its_tracks(tmp_path):
    """`vservo track … --poses` on mire-2 (model-based, frames 0–80): the poses.csv that `vservo pose`
    makes from the tracks.csv of the same run, byte for byte, in one process."""
    source = "/usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm"
    common = ["--target", "mire2", "--camera", CALIB / "mire2.ros.yaml"]
    r = run_vservo("track", source, *common, "--init", CALIB / "mire2-init.csv", "--last", "80",
                   "--out", tmp_path / "tracks.csv", "--poses", tmp_path / "poses.csv", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["poses"]["statuses"] == {"ok": 81}
    r = run_vservo("pose", tmp_path / "tracks.csv", *common, "--out", tmp_path / "again.csv")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "poses.csv").read_bytes() == (tmp_path / "again.csv").read_bytes()
    r = run_vservo("track", source, "--target", "mire2", "--init", CALIB / "mire2-init.csv", "--last", "3",
                   "--out", tmp_path / "t2.csv", "--poses", tmp_path / "p2.csv")  # fmt: skip
    assert r.returncode == 2 and "--poses needs the camera" in r.stderr and not (tmp_path / "t2.csv").exists()
