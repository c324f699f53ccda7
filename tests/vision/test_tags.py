"""Printed tags against ViSP's real test image `AprilTag/AprilTag.pgm` (visp-images-data), which
ships the AprilTag library's corners and vpDetectorAprilTag's poses of its 12 tags beside it."""

import csv
import warnings
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import run_vservo
from vservo_cli.core.errors import VservoWarning
from vservo_cli.core.geometry import from_pose
from vservo_cli.io.camera_file import read_camera
from vservo_cli.io.target_file import load_target
from vservo_cli.vision.pose import estimate_pose
from vservo_cli.vision.tags import detect_tags, track_tags

IDS = list(range(8, 20))
SIZE = 0.053  # the black square's side, m
# ViSP's test camera for this image (tutorial-apriltag-detector's), no distortion
CAMERA = """image_width: 640
image_height: 480
camera_name: visp-apriltag
camera_matrix: {rows: 3, cols: 3, data: [615.1674805, 0, 312.1889954, 0, 615.1675415, 243.4373779, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
"""


def tag_target(path: Path, ids, family: str = "36h11") -> Path:
    path.write_text(f"name: {path.stem}\ntags:\n" + "".join(f"  - {{id: {i}, family: {family}, size: {SIZE}}}\n" for i in ids))
    return path


def tag_target_text(name: str, tags: str) -> Path:
    """A target file of ``tags`` (YAML list items) in a fresh temporary folder."""
    import tempfile

    path = Path(tempfile.mkdtemp()) / f"{name}.yaml"
    path.write_text(f"name: {name}\ntags:\n{tags}")
    return path


def truth(visp_images: Path, name: str) -> dict[int, np.ndarray]:
    """A ground-truth file of the AprilTag folder: {id: its rows of numbers}."""
    out: dict[int, list] = {}
    for line in (visp_images / "AprilTag" / name).read_text().splitlines():
        if line.startswith("36h11_id:"):
            tag = out.setdefault(int(line.rsplit("_", 1)[1]), [])
        elif line.strip():
            tag.append([float(x) for x in line.split()])
    return {k: np.array(v) for k, v in out.items()}


def truth_corners(visp_images: Path) -> dict[int, np.ndarray]:
    """The AprilTag library's corners in vservo's convention and OpenCV's order: the file's rows are
    (v, u) with pixel centres at +0.5 (the library's), in the other sense from OpenCV's and two
    corners on (its first is at ViSP's (−s/2, −s/2), OpenCV's at ViSP's (+s/2, −s/2))."""
    return {k: np.roll((c[:, ::-1] - 0.5)[::-1], 2, axis=0) for k, c in truth(visp_images, "ground_truth_detection.txt").items()}


def angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def visp_pose(row: np.ndarray) -> np.ndarray:
    """vpDetectorAprilTag's pose of a tag (t, θu of c_M_visp) as c_M_t in vservo's tag frame, which
    is ViSP's turned by π about z."""
    return from_pose(row[:3], row[3:]) @ np.diag([-1.0, -1.0, 1.0, 1.0])


def test_the_twelve_tags_of_visps_image(visp_images, tmp_path):
    """All 12 tags found with their ids; every corner within 0.5 px of the AprilTag library's
    (0.25 px here); each tag's pose from its corners (DeMenthon + Lowe's LM, the pipeline's) within
    5 mm and 0.005 rad of vpDetectorAprilTag's (its tag frame turned by π about z: vservo's)."""
    import cv2

    image = cv2.imread(str(visp_images / "AprilTag" / "AprilTag.pgm"), cv2.IMREAD_GRAYSCALE)
    target = load_target(tag_target(tmp_path / "visp-tags.yaml", IDS))
    found = detect_tags(image, target)
    assert sorted(found.corners) == IDS and found.unknown == 0 and found.repeated == ()
    corners = truth_corners(visp_images)
    worst = max(np.abs(found.corners[i] - corners[i]).max() for i in IDS)
    assert worst < 0.5
    (tmp_path / "cam.yaml").write_text(CAMERA)
    cam = read_camera(tmp_path / "cam.yaml")
    poses = truth(visp_images, "ground_truth_pose.txt")
    for k, i in enumerate(IDS):
        r = estimate_pose(target.xyz[4 * k : 4 * k + 4], found.corners[i], cam)
        expected = visp_pose(poses[i][0])
        assert r.status == "ok"
        assert np.linalg.norm(r.c_M_o[:3, 3] - expected[:3, 3]) < 0.005
        assert angle(r.c_M_o[:3, :3].T @ expected[:3, :3]) < 0.005, i


def test_track_and_pose_one_tag_through_the_commands(visp_images, tmp_path):
    """`vservo track --poses` with a target of tag 18 alone (the one seen nearly frontally) on the
    image: its four corners tracked, the 11 other tags counted as ignored in one warning, and
    poses.csv within 5 mm / 0.005 rad of vpDetectorAprilTag's pose."""
    (tmp_path / "cam.yaml").write_text(CAMERA)
    r = run_vservo("track", visp_images / "AprilTag" / "AprilTag.pgm", "--target", tag_target(tmp_path / "t18.yaml", [18]),
                   "--camera", tmp_path / "cam.yaml", "--out", tmp_path / "tracks.csv", "--poses", tmp_path / "poses.csv")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "11 detections of tags not in target 't18' ignored" in r.stderr
    rows = list(csv.DictReader((tmp_path / "tracks.csv").read_text().splitlines()))
    assert [(int(x["dot"]), x["status"]) for x in rows] == [(72 + k, "tracked") for k in range(4)]
    uv = np.array([[float(x["u"]), float(x["v"])] for x in rows])
    assert np.abs(uv - truth_corners(visp_images)[18]).max() < 0.5
    [pose] = list(csv.DictReader((tmp_path / "poses.csv").read_text().splitlines()))
    got = from_pose(np.array([float(pose[c]) for c in ("tx", "ty", "tz")]),
                    np.array([float(pose[c]) for c in ("tux", "tuy", "tuz")]))  # fmt: skip
    expected = visp_pose(truth(visp_images, "ground_truth_pose.txt")[18][0])
    assert np.linalg.norm(got[:3, 3] - expected[:3, 3]) < 0.005 and angle(got[:3, :3].T @ expected[:3, :3]) < 0.005


def test_a_moving_tag_is_followed_and_a_twice_printed_one_left_out(visp_images, tmp_path):
    """Frames of the image shifted by whole pixels (so each corner's truth is the first frame's
    plus the shift): every frame's corners follow the shift within 0.02 px, the later frames found
    in the region the previous one predicts; an image where tag 19 is printed twice leaves tag 19
    out (lost, with a warning) and keeps the others."""
    import cv2

    from vservo_cli.io.recording import Frame

    image = cv2.imread(str(visp_images / "AprilTag" / "AprilTag.pgm"), cv2.IMREAD_GRAYSCALE)
    target = load_target(tag_target(tmp_path / "t.yaml", [9, 12, 19]))
    shifts = [(0, 0), (3, 1), (7, -2), (12, -4)]
    frames = [Frame(k, k * 40_000_000, np.roll(image, (dy, dx), axis=(0, 1)), f"frame {k}") for k, (dx, dy) in enumerate(shifts)]
    twice = image.copy()
    twice[320:430, 420:570] = image[185:295, 105:255]  # tag 19 and its white margin, printed again below
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always", VservoWarning)
        tracks = list(track_tags(frames, target))
        assert not [w for w in said if "twice" in str(w.message)]
        said.clear()
        [alone] = track_tags([Frame(0, 0, twice, "twice")], target)  # a first frame: the whole image searched
    first = tracks[0].uv
    for r, (dx, dy) in zip(tracks, shifts, strict=True):
        assert r.status == ("tracked",) * 12
        assert np.abs(r.uv - (first + np.array([dx, dy]))).max() < 0.02
    assert alone.status == ("tracked",) * 8 + ("lost",) * 4
    assert [str(w.message) for w in said] == [
        "9 detections of tags not in target 't' ignored",
        "tag 19 of target 't' seen twice in a frame: left out there (two prints of one id cannot be told apart)",
    ]


@pytest.mark.parametrize(
    ("tags", "message"),
    [
        ("  - {id: 1, family: 36h12, size: 0.05}\n", "unknown tag family '36h12' (one of APRILTAG_16H5"),
        ("  - {id: 1, family: 36h11, size: 0.05}\n  - {id: 1, family: 4x4_50, size: 0.05}\n", "tag id 1 appears twice"),
        ("  - {id: 1, family: 36h11, size: 0}\n", "size"),
    ],
)
def test_a_wrong_tag_is_named(tmp_path, tags, message):
    (tmp_path / "t.yaml").write_text("name: t\ntags:\n" + tags)
    r = run_vservo("track", tmp_path / "x.png", "--target", tmp_path / "t.yaml", "--out", tmp_path / "o.csv")
    assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_a_dot_on_a_tags_corner_id_is_refused(tmp_path):
    """Tag t's corners are features 4t … 4t+3 of the tables: a dot with one of those ids is refused."""
    (tmp_path / "t.yaml").write_text(
        "name: t\ndots:\n  - {id: 9, xyz: [0, 0, 0]}\ntags:\n  - {id: 2, family: 36h11, size: 0.05}\n"
    )
    r = run_vservo("pose", tmp_path / "tracks.csv", "--target", tmp_path / "t.yaml", "--camera", "x", "--out", tmp_path / "p.csv")
    assert r.returncode == 2 and "dot id 9 is a corner of tag 2" in r.stderr, r.stderr


def test_a_tag_placed_in_the_target():
    """A tag's corners in the target frame are its pose applied to ±size/2 in its own frame."""
    from vservo_cli.core.target import TAG_CORNERS, Tag

    o_M_t = from_pose(np.array([0.1, -0.02, 0.3]), np.array([0.2, -0.4, 1.1]))
    tag = Tag(3, "APRILTAG_36H11", 0.04, o_M_t)
    expected = (o_M_t @ np.c_[0.04 * TAG_CORNERS, np.ones(4)].T).T[:, :3]
    np.testing.assert_allclose(tag.corners(), expected, atol=1e-15)
    assert np.allclose(np.linalg.norm(tag.corners() - tag.corners()[[1, 2, 3, 0]], axis=1), 0.04)


def rendered_plate(poses, noise: float = 0.0):
    """The tag plate rendered at each of ``poses`` (c_M_o), with its corners' truth."""
    from vservo_cli.core.camera import Camera
    from vservo_cli.sim.render import RenderOptions, render

    cam = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
    target = load_target("tag-plate")
    return cam, target, [render(target, cam, c_M_o, RenderOptions(noise=noise, seed=k)) for k, c_M_o in enumerate(poses)]


def facing(t, thetau) -> np.ndarray:
    return from_pose(np.asarray(t, dtype=float), np.asarray(thetau, dtype=float)) @ np.diag([1.0, -1.0, -1.0, 1.0])


def test_rendered_tags_are_found_where_they_were_drawn_and_posed_at_the_bound():
    """Rendered tag plates (20 poses): every corner found within 0.05 px RMS of its projection; with
    0.3 px Gaussian noise added to those corners, the pose's RMS errors are within 1.1 × the
    Cramér–Rao bound of 0.3 px corner noise (the detector adds 0.03 px of its own)."""
    from vservo_cli.vision.pose import cramer_rao

    rng = np.random.default_rng(1)
    poses = [facing([*rng.uniform(-0.05, 0.05, 2), rng.uniform(0.4, 0.7)], rng.uniform(-0.3, 0.3, 3)) for _ in range(20)]
    cam, target, frames = rendered_plate(poses)
    errors, ratios = [], []
    for c_M_o, r in zip(poses, frames, strict=True):
        found = detect_tags(r.image, target)
        assert sorted(found.corners) == [0, 1, 2, 3]
        uv = np.vstack([found.corners[k] for k in range(4)])
        errors.append(uv - r.centres)
        bound = cramer_rao(target.xyz, c_M_o, cam, 0.3)
        err_t, err_r = [], []
        for _ in range(40):
            p = estimate_pose(target.xyz, uv + rng.normal(0, 0.3, uv.shape), cam).c_M_o
            err_t.append(np.sum((p[:3, 3] - c_M_o[:3, 3]) ** 2))
            err_r.append(angle(p[:3, :3] @ c_M_o[:3, :3].T) ** 2)
        ratios.append([np.mean(err_t) / np.trace(bound[:3, :3]), np.mean(err_r) / np.trace(bound[3:, 3:])])
    assert np.sqrt(np.mean(np.square(errors))) < 0.05
    assert np.all(np.sqrt(np.mean(ratios, axis=0)) < 1.1), np.sqrt(np.mean(ratios, axis=0))


def test_one_tag_seen_nearly_frontally_never_flips():
    """A single 80 mm tag nearly facing the camera at 0.6 m (tilted by up to 7°), where a flat
    square's pose has two solutions twice the tilt apart: through 60 noisy rendered frames each
    pose, warm-started from the previous one, stays within 2° of the truth (never on the other)."""
    from vservo_cli.core.camera import Camera
    from vservo_cli.io.recording import Frame
    from vservo_cli.sim.render import RenderOptions, render
    from vservo_cli.vision.pose import estimate_poses

    cam = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
    one = load_target(tag_target_text("one", "  - {id: 2, family: 36h11, size: 0.08}\n"))
    poses = [facing([0.0, 0.0, 0.6], [0.1 * np.sin(0.3 * k), 0.08 * np.cos(0.2 * k), 0.05 * k]) for k in range(60)]
    frames = [Frame(k, k * 40_000_000, render(one, cam, c_M_o, RenderOptions(noise=3.0, seed=k)).image, f"frame {k}")
              for k, c_M_o in enumerate(poses)]  # fmt: skip
    tracks = list(track_tags(frames, one))
    assert all(r.status == ("tracked",) * 4 for r in tracks)
    results = list(estimate_poses(((one.xyz, r.uv) for r in tracks), cam))
    off = [np.degrees(angle(p.c_M_o[:3, :3].T @ c_M_o[:3, :3])) for p, c_M_o in zip(results, poses, strict=True)]
    assert max(off) < 2, off


def test_a_single_tags_two_poses_are_flagged_where_nothing_chose(tmp_path):
    """A 30 mm tag at 1.3 m turned 6° from square-on fits its mirror pose within 0.1 px: the first
    frame of `vservo pose` is named in a warning (no earlier pose chose), the later ones are not
    (each warm-started from the one before); an 80 mm tag at 0.6 m turned 23° is not flagged."""
    import cv2

    from vservo_cli.core.camera import Camera
    from vservo_cli.io.camera_file import write_camera
    from vservo_cli.sim.render import RenderOptions, render

    cam = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
    write_camera(cam, tmp_path / "cam.yaml")
    for size, z, tilt, flagged in ((0.03, 1.3, 0.1, True), (0.08, 0.6, 0.4, False)):
        target = tag_target(tmp_path / f"t{size}.yaml", [2]).read_text().replace(f"size: {SIZE}", f"size: {size}")
        (tmp_path / f"t{size}.yaml").write_text(target)
        one = load_target(tmp_path / f"t{size}.yaml")
        folder = tmp_path / f"frames{size}"
        folder.mkdir()
        for k in range(3):
            c_M_o = facing([0.0, 0.0, z], [tilt, 0.02 * k, 0.3])
            cv2.imwrite(str(folder / f"f{k}.png"), render(one, cam, c_M_o, RenderOptions(noise=2.0, seed=k)).image)
        r = run_vservo("track", folder, "--target", tmp_path / f"t{size}.yaml", "--camera", tmp_path / "cam.yaml",
                       "--out", tmp_path / "tracks.csv", "--poses", tmp_path / "poses.csv")  # fmt: skip
        assert r.returncode == 0, r.stderr
        said = "frame 0: one tag's two poses fit alike and no earlier frame chose between them" in r.stderr
        assert said == flagged, r.stderr


def test_a_tag_is_its_family_and_its_id(tmp_path):
    """A rendered ArUco 4x4_50 tag 3, looked for by a target whose tag 3 is an AprilTag 36h11 (and
    whose 4x4_50 tag is 7): not taken for it, but counted as a tag not in the target; the target
    that has it finds it."""
    from vservo_cli.core.camera import Camera
    from vservo_cli.sim.render import RenderOptions, render

    cam = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
    printed = load_target(tag_target_text("aruco", "  - {id: 3, family: 4x4_50, size: 0.06}\n"))
    image = render(printed, cam, facing([0.0, 0.0, 0.5], [0.2, 0.1, 0.3]), RenderOptions(noise=2.0)).image
    other = load_target(tag_target_text("mixed", "  - {id: 3, family: 36h11, size: 0.06}\n"
                                                 "  - {id: 7, family: 4x4_50, size: 0.06}\n"))  # fmt: skip
    found = detect_tags(image, other)
    assert found.corners == {} and found.unknown == 1
    assert list(detect_tags(image, printed).corners) == [3]
