"""Intrinsic calibration: on ViSP's real grid36 images and on views rendered from a known camera."""

import json

import cv2
import numpy as np
import pytest

from tests.helpers import run_vservo
from tests.synthetic import calibration_views, chessboard_texture, render_plane
from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import VservoError
from vservo_cli.io.camera_file import read_camera
from vservo_cli.vision.calibration import Board, calibrate_intrinsics, detect

GRID36 = Board("circles", 6, 6, 0.034)
TRUE_CAM = Camera(800.0, 790.0, 322.0, 236.0, 640, 480)


def grid36(visp_images) -> list[tuple[str, np.ndarray]]:
    paths = sorted((visp_images / "calibration").glob("grid36-0*.pgm"))
    return [(p.name, cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)) for p in paths]


def test_grid36_calibrates_below_half_a_pixel(visp_images):
    """ViSP's four grid36 views give an RMS reprojection error below 0.5 px, every image used."""
    result = calibrate_intrinsics(grid36(visp_images), GRID36)
    assert result.rms_px < 0.5
    assert [r.status for r in result.images] == ["used"] * 4
    assert all(r.rms_px < 0.5 for r in result.images)


def test_grid36_leave_one_out_moves_focal_lengths_under_two_percent(visp_images):
    """Leaving any one of the four images out moves px and py by less than 2 %."""
    images = grid36(visp_images)
    full = calibrate_intrinsics(images, GRID36).camera
    for k in range(len(images)):
        cam = calibrate_intrinsics(images[:k] + images[k + 1 :], GRID36).camera
        assert abs(cam.px / full.px - 1) < 0.02 and abs(cam.py / full.py - 1) < 0.02, images[k][0]


def test_grid36_agrees_with_a_direct_opencv_calibration(visp_images):
    """Our pipeline gives what OpenCV's detector and calibrateCamera give when called by hand."""
    images = grid36(visp_images)
    obj = GRID36.object_points().astype(np.float32)
    pts = [cv2.findCirclesGrid(g, (6, 6), flags=cv2.CALIB_CB_SYMMETRIC_GRID)[1] for _, g in images]
    _, K, _, _, _ = cv2.calibrateCamera([obj] * 4, pts, (640, 480), None, None)
    np.testing.assert_allclose(calibrate_intrinsics(images, GRID36).camera.K, K, rtol=1e-6)


def test_grid36_in_visps_own_distortion_model(visp_images):
    """`--distortion visp`: kud is the k1 of OpenCV's calibrateCamera with k1 alone free, called by
    hand; kdu inverts it within 0.05 px over the image; the views reproject below 0.5 px."""
    from vservo_cli.core.camera import normalized_to_pixel, pixel_to_normalized

    images = grid36(visp_images)
    result = calibrate_intrinsics(images, GRID36, "visp")
    cam = result.camera
    assert cam.model == "visp" and result.rms_px < 0.5
    obj = GRID36.object_points().astype(np.float32)
    pts = [cv2.findCirclesGrid(g, (6, 6), flags=cv2.CALIB_CB_SYMMETRIC_GRID)[1] for _, g in images]
    flags = cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    _, K, dist, _, _ = cv2.calibrateCamera([obj] * 4, pts, (640, 480), None, None, flags=flags)
    np.testing.assert_allclose(cam.K, K, rtol=1e-6)
    assert cam.kud == pytest.approx(float(dist.ravel()[0]), rel=1e-6)
    uu, vv = np.meshgrid(np.linspace(0, 640, 17), np.linspace(0, 480, 13))
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    x = pixel_to_normalized(cam, uv)  # through kdu, ViSP's approximate inverse
    assert np.abs(normalized_to_pixel(cam, x) - uv).max() < 0.05


@pytest.mark.parametrize("pattern", ["chessboard"])
def test_rendered_views_recover_the_true_intrinsics(pattern):
    """Ten rendered chessboard views of a known camera give px, py, u0, v0 within 0.5 %."""
    texture, A = chessboard_texture(7, 9, 0.025, 0.02)
    images = [
        (f"view{k}", render_plane(TRUE_CAM, M, texture, A))
        for k, M in enumerate(calibration_views(TRUE_CAM, 10))
    ]
    result = calibrate_intrinsics(images, Board(pattern, 7, 9, 0.025))
    cam = result.camera
    assert [r.status for r in result.images] == ["used"] * 10
    for got, true in [
        (cam.px, TRUE_CAM.px),
        (cam.py, TRUE_CAM.py),
        (cam.u0, TRUE_CAM.u0),
        (cam.v0, TRUE_CAM.v0),
    ]:
        assert got == pytest.approx(true, rel=0.005)
    assert result.rms_px < 0.1


def test_detected_corners_match_the_projected_truth():
    """Sub-pixel chessboard corners land within 0.08 px RMS of the true projections on a rendered view."""
    texture, A = chessboard_texture(7, 9, 0.025, 0.02)
    c_M_b = calibration_views(TRUE_CAM, 1, seed=5)[0]
    found = detect(render_plane(TRUE_CAM, c_M_b, texture, A), Board("chessboard", 7, 9, 0.025))
    P = Board("chessboard", 7, 9, 0.025).object_points()
    c_P = (c_M_b[:3, :3] @ P.T).T + c_M_b[:3, 3]
    true = (TRUE_CAM.K @ (c_P / c_P[:, 2:]).T).T[:, :2]
    assert np.sqrt(np.mean(np.sum((found - true) ** 2, axis=1))) < 0.08


def test_images_without_the_pattern_are_rejected_with_the_reason(visp_images):
    """A mire-2 frame among grid36 views is rejected (size, then pattern) and the rest calibrate."""
    images = [
        *grid36(visp_images),
        ("blank", np.full((480, 640), 200, np.uint8)),
        ("mire", cv2.imread(str(visp_images / "mire-2/image.0001.pgm"), 0)),
        ("corrupt", None),
    ]
    result = calibrate_intrinsics(images, GRID36)
    status = {r.name: r.status for r in result.images}
    assert status["blank"] == "circles 6x6 not found"
    assert status["mire"] == "size 384x288 differs from the first image's 640x480"
    assert status["corrupt"] == "unreadable image"
    assert result.rms_px < 0.5


def test_fewer_than_three_usable_images_fail_with_exit_1(visp_images):
    """Two usable views is exit 1, naming why the others were refused."""
    images = [*grid36(visp_images)[:2], ("blank", np.full((480, 640), 200, np.uint8))]
    with pytest.raises(VservoError, match=r"2 usable image\(s\).*blank: circles 6x6 not found") as e:
        calibrate_intrinsics(images, GRID36)
    assert e.value.exit_code == 1


def test_cli_writes_a_camera_file_and_a_json_summary(visp_images, tmp_path):
    """`vservo calibrate intrinsics --json` writes the file, its sidecar and a summary that agree."""
    out = tmp_path / "cam.xml"
    r = run_vservo(
        "calibrate",
        "intrinsics",
        *sorted((visp_images / "calibration").glob("grid36-0*.pgm")),
        "--pattern",
        "circles",
        "--rows",
        "6",
        "--cols",
        "6",
        "--spacing",
        "0.034",
        "--out",
        out,
        "--format",
        "opencv",
        "--json",
        "--overlay",
        tmp_path / "ov",
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    cam = read_camera(out)
    assert summary["camera"]["px"] == pytest.approx(cam.px, rel=1e-12) and summary["rms_px"] < 0.5
    meta = json.loads((tmp_path / "cam.meta.json").read_text())
    assert len(meta["inputs"]) == 4 and meta["calibration"]["rms_px"] == summary["rms_px"]
    assert sorted(p.name for p in (tmp_path / "ov").iterdir()) == [f"grid36-0{k}.png" for k in range(1, 5)]


@pytest.mark.parametrize(
    "args,code,needle",
    [
        (["missing.pgm"], 2, "missing.pgm: no such file or folder"),
        (["--pattern", "hexagons"], 2, "hexagons"),
        (["--rows", "1"], 2, "1x6 pattern is too small"),
        (["--spacing", "0"], 2, "--spacing must be a positive, finite length"),
        (["blank.png"], 1, "blank.png: circles 6x6 not found"),
    ],
)
def test_cli_bad_input_gets_one_line_and_the_exit_code(visp_images, tmp_path, args, code, needle):
    """Bad input as a new user types it: the documented exit code, the cause named, no traceback."""
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640), 200, np.uint8))
    base = {"--pattern": "circles", "--rows": "6", "--cols": "6", "--spacing": "0.034", "--out": "c.yaml"}
    images = [a for a in args if not a.startswith("-") and a not in base.values()]
    opts = dict(zip(args[::2], args[1::2], strict=False)) if args[0].startswith("-") else {}
    base.update(opts)
    if not images:
        images = [str(p) for p in sorted((visp_images / "calibration").glob("grid36-0*.pgm"))[:2]]
    r = run_vservo("calibrate", "intrinsics", *images, *[x for kv in base.items() for x in kv], cwd=tmp_path)
    assert r.returncode == code
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "c.yaml").exists()


def test_a_visp_file_holds_both_of_visps_models(visp_images, tmp_path):
    """`--format visp --distortion visp --camera-name left`: the file names the camera, holds the
    model with distortion (read back by default) and one without, each its own fit."""
    import xml.etree.ElementTree as ET

    paths = sorted((visp_images / "calibration").glob("grid36-0*.pgm"))
    r = run_vservo(
        "calibrate",
        "intrinsics",
        *paths,
        "--pattern",
        "circles",
        "--rows",
        "6",
        "--cols",
        "6",
        "--spacing",
        "0.034",
        "--distortion",
        "visp",
        "--format",
        "visp",
        "--camera-name",
        "left",
        "--out",
        tmp_path / "cam.xml",
    )
    assert r.returncode == 0, r.stderr
    root = ET.parse(tmp_path / "cam.xml").getroot()
    assert root.findtext("camera/name") == "left"
    models = {m.findtext("type"): m for m in root.findall("camera/model")}
    assert set(models) == {"perspectiveProjWithoutDistortion", "perspectiveProjWithDistortion"}
    without = calibrate_intrinsics(grid36(visp_images), GRID36, "none").camera
    assert float(models["perspectiveProjWithoutDistortion"].findtext("px")) == pytest.approx(
        without.px, rel=1e-9
    )
    cam = read_camera(tmp_path / "cam.xml", "left")
    visp = calibrate_intrinsics(grid36(visp_images), GRID36, "visp").camera
    assert cam.model == "visp" and cam.kud == pytest.approx(visp.kud, rel=1e-9)
    assert cam.px == pytest.approx(visp.px, rel=1e-9) and cam.px != pytest.approx(without.px, rel=1e-6)
