"""`vservo synth calibration` and `vservo calibrate intrinsics --housing` run as a user runs them: a
calibration set rendered behind a port, then the port calibrated from its images and written into a
camera file with its covariance."""

import json

import numpy as np
import pytest

from tests.helpers import run_vservo
from vservo_cli.io.camera_file import read_camera
from vservo_cli.io.tables import read_poses
from vservo_cli.vision.calibration import CALIBRATION_BOARD, board_views

BOARD = ["--pattern", "chessboard", "--rows", "24", "--cols", "32", "--spacing", "0.0025"]


@pytest.fixture(scope="module")
def tank(tmp_path_factory):
    """12 views behind the underwater scenarios' flat port (its normal tilted here by a --camera file)."""
    folder = tmp_path_factory.mktemp("tank")
    (folder / "tilted.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1000, 0, 320, 0, 1000, 240, 0, 0, 1]}\n"
        "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.05, 0.01, 0, 0, 0]}\n"
        "housing: {kind: flat, medium_index: 1.34, distance: 0.025, thickness: 0.008, normal: [0.03, 0.01, 1]}\n"
    )
    r = run_vservo("synth", "calibration", "--camera", folder / "tilted.yaml", "--views", "12", "--seed", "2",
                   "--out", folder / "set")  # fmt: skip
    assert r.returncode == 0, r.stderr
    return folder


@pytest.mark.slow
def test_the_set_s_truth_is_the_camera_and_the_board_s_views(tank):
    """camera.yaml is the --camera file's camera, housing included; camera_in_air.yaml the same without
    it; truth_poses.csv the 12 poses `board_views` gives for the seed; board.yaml the pattern; the hint
    names the command that calibrates it, the housing's known parts included."""
    truth, air, given = (read_camera(tank / "set" / n) for n in ("camera.yaml", "camera_in_air.yaml", "../tilted.yaml"))
    assert truth == given and air.housing is None and air.K.tolist() == truth.K.tolist() and air.dist == truth.dist
    rows = read_poses(tank / "set" / "truth_poses.csv")
    expected = board_views(truth, CALIBRATION_BOARD, 12, 2)
    assert [r.frame for r in rows] == list(range(12))
    for r, M in zip(rows, expected, strict=True):
        assert np.abs(r.c_M_o - M).max() < 1e-12
    assert sorted(p.name for p in (tank / "set" / "images").iterdir()) == [f"view-{k:02d}.png" for k in range(12)]
    assert (tank / "set" / "board.yaml").read_text().splitlines()[1:] == [
        "pattern: chessboard", "rows: 24", "cols: 32", "spacing: 0.0025"]  # fmt: skip


@pytest.mark.slow
def test_the_port_is_calibrated_from_the_set_s_images(tank):
    """From the 12 images and the in-air file, started at the maker's figures (d0 20 mm, square to the
    lens): d0 within 1 mm of the truth and the normal within 0.2°, the fit's σ of d0 under 1 mm, RMS
    under 0.35 px; the camera file holds the in-air intrinsics and the housing, its .meta.json the
    housing's 3 x 3 covariance, which `--json` prints the same."""
    out = tank / "calibrated.yaml"
    r = run_vservo("calibrate", "intrinsics", tank / "set" / "images", *BOARD, "--housing", "flat", "--in-air",
                   tank / "set" / "camera_in_air.yaml", "--medium-index", "1.34", "--thickness", "0.008",
                   "--out", out, "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    cam, truth = read_camera(out), read_camera(tank / "tilted.yaml")
    h = cam.housing
    assert h.kind == "flat" and h.medium_index == 1.34 and h.thickness == 0.008
    assert abs(h.distance - truth.housing.distance) <= 1e-3
    tilt = np.degrees(np.arccos(np.clip(np.dot(h.normal, truth.housing.normal), -1, 1)))
    assert tilt <= 0.2
    assert cam.K.tolist() == truth.K.tolist() and cam.dist == truth.dist
    assert summary["rms_px"] < 0.35 and summary["std"]["housing.distance"] < 1e-3
    assert summary["housing"]["distance"] == h.distance
    meta = json.loads((tank / "calibrated.meta.json").read_text())
    assert meta["covariance"]["parameters"] == ["housing.distance", "housing.normal.x", "housing.normal.y"]
    assert np.sqrt(meta["covariance"]["matrix"][0][0]) == pytest.approx(summary["std"]["housing.distance"], rel=1e-12)
    assert len(meta["inputs"]) == 13  # the images and the in-air file
    assert meta["calibration"]["on_bound"] == [] and "does not fit" not in r.stderr
    assert all(abs(v["sigmas"]) < 4 for v in summary["intrinsics_shift"].values())


@pytest.mark.slow
def test_a_wrong_in_air_focal_length_is_said_then_refined(tank, tmp_path):
    """The in-air file's focal lengths 5 % long: the port's fit is warned of on stderr (px and py
    put ~50 px away, hundreds of σ; --refine-intrinsics named) and the .meta.json says the same;
    with --refine-intrinsics, d0 within 1 mm and the written px, py within 2 px of the truth, their
    covariance beside the housing's."""
    (tmp_path / "long.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1050, 0, 320, 0, 1050, 240, 0, 0, 1]}\n"
        "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.05, 0.01, 0, 0, 0]}\n"
    )
    common = ["calibrate", "intrinsics", tank / "set" / "images", *BOARD, "--housing", "flat", "--in-air",
              tmp_path / "long.yaml", "--medium-index", "1.34", "--thickness", "0.008"]  # fmt: skip
    r = run_vservo(*common, "--out", tmp_path / "held.yaml")
    assert r.returncode == 0, r.stderr
    assert "the underwater views put px -" in r.stderr and "--refine-intrinsics" in r.stderr
    shift = json.loads((tmp_path / "held.meta.json").read_text())["calibration"]["intrinsics_shift"]
    assert shift["px"]["shift"] == pytest.approx(-50, abs=2) and shift["px"]["sigmas"] < -50
    r = run_vservo(*common, "--refine-intrinsics", "--out", tmp_path / "refined.yaml", "--json")
    assert r.returncode == 0, r.stderr
    cam, truth = read_camera(tmp_path / "refined.yaml"), read_camera(tank / "tilted.yaml")
    assert abs(cam.housing.distance - truth.housing.distance) <= 1e-3
    assert abs(cam.px - truth.px) < 2 and abs(cam.py - truth.py) < 2
    meta = json.loads((tmp_path / "refined.meta.json").read_text())
    assert meta["covariance"]["parameters"][3:] == ["px", "py", "u0", "v0"] and meta["calibration"]["refined_intrinsics"]


@pytest.mark.slow
def test_images_of_another_size_than_the_in_air_camera_s_are_refused(tank, tmp_path):
    """An in-air file of another camera (320 x 240): exit 2, the two sizes named, no file written."""
    (tmp_path / "small.yaml").write_text(
        "image_width: 320\nimage_height: 240\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 160, 0, 500, 120, 0, 0, 1]}\n"
    )
    r = run_vservo("calibrate", "intrinsics", tank / "set" / "images", *BOARD, "--housing", "flat", "--in-air",
                   tmp_path / "small.yaml", "--out", tmp_path / "c.yaml")  # fmt: skip
    assert r.returncode == 2 and "the images are 640x480, the in-air camera's 320x240" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "c.yaml").exists()


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--housing", "flat"], "--housing and --in-air go together"),
        (["--in-air", "air.yaml"], "--housing and --in-air go together"),
        (["--housing", "dome", "--in-air", "air.yaml", "--format", "visp"], "ViSP's camera XML has no place for a housing"),
        (["--refine-intrinsics"], "--refine-intrinsics refines the in-air intrinsics with a port"),
        (["--housing", "dome", "--in-air", "air.yaml", "--layers", "0.01:1.49"], "--layers: a dome port has none"),
        (["--housing", "flat", "--in-air", "air.yaml", "--layers", "0.01:1.49,0.003"], "--layers 0.003: give THICKNESS:INDEX"),
        (["--housing", "flat", "--in-air", "air.yaml", "--layers", "0.01:1.49", "--thickness", "0.01"],
         "--layers and --thickness or --glass-index both given"),
    ],
)
def test_a_housing_calibration_s_bad_usage_is_one_line_and_exit_2(visp_images, tmp_path, extra, needle):
    """Before any image is read: --housing without --in-air (or the reverse), a ViSP file for a housing."""
    (tmp_path / "air.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1000, 0, 320, 0, 1000, 240, 0, 0, 1]}\n"
    )
    images = sorted((visp_images / "calibration").glob("grid36-0*.pgm"))
    r = run_vservo("calibrate", "intrinsics", *images, "--pattern", "circles", "--rows", "6", "--cols", "6",
                   "--spacing", "0.034", *extra, "--out", "c.xml", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "c.xml").exists()


def test_a_calibration_set_never_overwrites_one(tmp_path):
    """synth calibration into a folder that has images/ already: exit 2 naming it, nothing touched."""
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "mine.png").write_bytes(b"mine")
    r = run_vservo("synth", "calibration", "--views", "3", "--out", tmp_path)
    assert r.returncode == 2 and f"{tmp_path / 'images'}: already exists" in r.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["images", "mine.png"]


@pytest.mark.slow
def test_an_in_air_file_without_the_image_size_takes_the_images(tank, tmp_path):
    """An OpenCV in-air file with the camera matrix alone: the calibrated camera is 640 x 480, as the
    images are, its matrix the file's."""
    import cv2

    fs = cv2.FileStorage(str(tmp_path / "air.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array([[1000.0, 0, 320], [0, 1000, 240], [0, 0, 1]]))
    fs.release()
    r = run_vservo("calibrate", "intrinsics", *sorted((tank / "set" / "images").iterdir())[:4], *BOARD, "--housing",
                   "flat", "--in-air", tmp_path / "air.yaml", "--out", tmp_path / "c.yaml")  # fmt: skip
    assert r.returncode == 0, r.stderr
    cam = read_camera(tmp_path / "c.yaml")
    assert (cam.width, cam.height) == (640, 480) and cam.px == 1000.0 and cam.housing.kind == "flat"


@pytest.mark.slow
def test_a_fit_no_port_explains_is_exit_1_and_a_dome_for_a_flat_port_is_warned(tank, tmp_path):
    """The flat port's images with an in-air focal length of 700 px for 1000: no flat port explains
    them (4 px RMS, over 2): exit 1 saying what to check, no file. Calibrated as a dome they fit
    (0.1 px) with the camera centre 48 mm from the centre of a 50 mm dome: written, with a warning
    that asks whether the port is flat."""
    (tmp_path / "air700.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [700, 0, 320, 0, 700, 240, 0, 0, 1]}\n"
    )
    images = sorted((tank / "set" / "images").iterdir())[:6]
    r = run_vservo("calibrate", "intrinsics", *images, *BOARD, "--housing", "flat", "--in-air", tmp_path / "air700.yaml",
                   "--medium-index", "1.34", "--out", tmp_path / "c.yaml")  # fmt: skip
    assert r.returncode == 1 and "px RMS, over 2: no port of this kind explains these views" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "c.yaml").exists()
    r = run_vservo("calibrate", "intrinsics", *images, *BOARD, "--housing", "dome", "--in-air",
                   tank / "set" / "camera_in_air.yaml", "--medium-index", "1.34", "--out", tmp_path / "d.yaml")  # fmt: skip
    assert r.returncode == 0 and "mm dome: is the port flat?" in r.stderr
    assert np.linalg.norm(read_camera(tmp_path / "d.yaml").housing.offset) > 0.0125
