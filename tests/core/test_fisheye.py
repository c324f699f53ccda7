"""The fisheye (equidistant, Kannala-Brandt) camera: projected and undistorted as cv2.fisheye does, on
both kernel backends; read from the files ROS, OpenCV and ViSP write for such a lens and written back;
posed and tracked through; calibrated from rendered views."""

import json
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from tests.helpers import run_vservo
from vservo_cli import kernels
from vservo_cli.core.camera import Camera, pixel_to_normalized, project
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose, thetau
from vservo_cli.core.target import visible
from vservo_cli.io.camera_file import read_camera, write_camera
from vservo_cli.io.target_file import load_target
from vservo_cli.kernels import python
from vservo_cli.sim.render import RenderOptions, render, render_board
from vservo_cli.sim.world import EDGE_ON_COS
from vservo_cli.vision.calibration import Board, board_views
from vservo_cli.vision.pose import estimate_pose
from vservo_cli.vision.tracking import MEASURED, DotTracker

# a wide lens on an 800 x 600 sensor: 0.23 px of distortion per degree at the image's corner
FISHEYE = Camera(290.0, 291.5, 401.3, 298.7, 800, 600, dist=(-0.012, 0.018, -0.011, 0.0024), fisheye=True)


def wide_points(n: int, seed: int = 0, max_deg: float = 75.0) -> np.ndarray:
    """Points 0.2-3 m away in every direction up to ``max_deg`` from the optical axis."""
    rng = np.random.default_rng(seed)
    angle, azimuth, depth = np.radians(rng.uniform(0, max_deg, n)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0.2, 3, n)
    ray = np.c_[np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth), np.cos(angle)]
    return ray * depth[:, None]


def opencv(points: np.ndarray, cam: Camera = FISHEYE) -> np.ndarray:
    D = np.array(cam.dist)
    return cv2.fisheye.projectPoints(points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, D)[0].reshape(-1, 2)


def test_projection_is_opencvs_to_a_nanopixel(backend):
    """cv2.fisheye.projectPoints on 2 000 points up to 75° off axis, and one on the axis."""
    P = np.vstack([wide_points(2000), [[0.0, 0.0, 1.0]]])
    np.testing.assert_allclose(kernels.project(FISHEYE, P), opencv(P), rtol=0, atol=1e-9)


def test_undistortion_is_opencvs_and_inverts_the_projection(backend):
    """cv2.fisheye.undistortPoints (run to 1e-15) to 1e-12, the rays back to 1e-12; a pixel beyond the
    lens's 90° (θ_d past its largest value) has no ray: NaN, as it has none in OpenCV (its -1e6)."""
    P = wide_points(2000, seed=1)
    uv = opencv(P)
    x = kernels.normalize(FISHEYE, uv, 20)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    theirs = cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), FISHEYE.K, np.array(FISHEYE.dist), criteria=criteria)
    np.testing.assert_allclose(x, theirs.reshape(-1, 2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(x, P[:, :2] / P[:, 2:], rtol=0, atol=1e-12)
    beyond = kernels.normalize(FISHEYE, np.array([[401.3 + 290.0 * 1.9, 298.7]]), 20)
    assert np.isnan(beyond).all()


def test_the_backends_agree_to_the_bit():
    if "compiled" not in kernels.available():
        pytest.skip("the compiled kernels are not built")
    from vservo_cli.kernels import compiled

    P = wide_points(500, seed=2)
    uv = python.project(FISHEYE, P)
    assert np.array_equal(compiled.project(FISHEYE, P), uv)
    assert np.array_equal(compiled.normalize(FISHEYE, uv, 20), python.normalize(FISHEYE, uv, 20))


def test_a_fisheye_has_four_coefficients():
    with pytest.raises(VservoError, match="4 distortion coefficients"):
        Camera(290.0, 290.0, 400.0, 300.0, dist=(0.1, 0.0, 0.0, 0.0, 0.0), fisheye=True)
    assert Camera(290.0, 290.0, 400.0, 300.0, fisheye=True).dist == (0.0,) * 4  # equidistant, no polynomial


def _ros_yaml(model: str, d: list[float]) -> str:
    """A camera_info YAML laid out as camera_calibration_parsers writes it."""
    K = FISHEYE.K.ravel().tolist()
    P = [K[0], 0.0, K[2], 0.0, 0.0, K[4], K[5], 0.0, 0.0, 0.0, 1.0, 0.0]
    return (
        "image_width: 800\nimage_height: 600\ncamera_name: fisheye\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        f"  data: {K}\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {len(d)}\n"
        f"  data: {d}\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
        f"projection_matrix:\n  rows: 3\n  cols: 4\n  data: {P}\n"
    )


def _visp_xml(k5: float = 0.0) -> str:
    """A camera as ViSP's vpXmlParserCamera saves a ProjWithKannalaBrandtDistortion one (k1-k5)."""
    k = [*FISHEYE.dist, k5]
    terms = "".join(f"<k{i + 1}>{v!r}</k{i + 1}>" for i, v in enumerate(k))
    return (
        '<?xml version="1.0"?>\n<root><camera><name>Camera</name><image_width>800</image_width>'
        "<image_height>600</image_height><model><type>ProjWithKannalaBrandtDistortion</type>"
        f"<px>{FISHEYE.px!r}</px><py>{FISHEYE.py!r}</py><u0>{FISHEYE.u0!r}</u0><v0>{FISHEYE.v0!r}</v0>{terms}"
        "</model></camera></root>\n"
    )


def test_the_files_a_fisheye_comes_in_are_read_as_one(tmp_path):
    """ROS's equidistant (and the "fisheye" some drivers write), OpenCV's FileStorage with
    fisheye_model 1 as its calibration sample writes it (by cv2.FileStorage here), ViSP's
    Kannala-Brandt XML: each the same camera; a ViSP k5 (which cv2.fisheye has not) and a ROS
    equidistant without its four coefficients are refused, naming what is wrong."""
    files = {"ros.yaml": _ros_yaml("equidistant", list(FISHEYE.dist)), "fisheye.yaml": _ros_yaml("fisheye", list(FISHEYE.dist)),
             "visp.xml": _visp_xml()}  # fmt: skip
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    fs = cv2.FileStorage(str(tmp_path / "opencv.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 800)
    fs.write("image_height", 600)
    fs.write("camera_matrix", FISHEYE.K)
    fs.write("distortion_coefficients", np.array(FISHEYE.dist).reshape(4, 1))
    fs.write("fisheye_model", 1)
    fs.release()
    for name in [*files, "opencv.yaml"]:
        assert read_camera(tmp_path / name) == FISHEYE, name
    (tmp_path / "k5.xml").write_text(_visp_xml(k5=0.001))
    with pytest.raises(VservoError, match=r"k5 = 0\.001"):
        read_camera(tmp_path / "k5.xml")
    (tmp_path / "short.yaml").write_text(_ros_yaml("equidistant", [0.1, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(VservoError, match="equidistant has 4 coefficients"):
        read_camera(tmp_path / "short.yaml")


@pytest.mark.parametrize(("fmt", "name"), [("ros", "cam.yaml"), ("opencv", "cam.xml"), ("opencv", "cam.yml"), ("visp", "cam.xml")])
def test_a_fisheye_written_reads_back_and_as_its_format_says(tmp_path, fmt, name):
    """Written by vservo, the camera reads back the same, and the file says fisheye as the format's
    own readers look for it: ROS's distortion_model, OpenCV's fisheye_model node, ViSP's model type."""
    path = tmp_path / name
    write_camera(FISHEYE, path, fmt)
    assert read_camera(path) == FISHEYE
    text = path.read_text()
    if fmt == "ros":
        assert "distortion_model: equidistant" in text
    elif fmt == "opencv":
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        assert fs.getNode("fisheye_model").real() == 1 and fs.getNode("distortion_coefficients").mat().size == 4
    else:
        model = ET.fromstring(text).find("camera/model")
        assert model.findtext("type") == "ProjWithKannalaBrandtDistortion" and float(model.findtext("k5")) == 0


def test_a_target_is_posed_through_a_fisheye():
    """Eight points of a target 1 m off, 50° off axis (where the lens bends most): the pose by each of
    vservo's methods is the truth within 1e-9 m, the projection noise-free."""
    o_P = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.08, 0.08) for z in (0.0, 0.03)])
    c_M_o = from_pose([0.9, 0.55, 0.9], [0.3, -0.5, 0.2])
    uv = project(FISHEYE, o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3])
    for method in ("dementhon-lm", "opencv-iterative", "opencv-sqpnp"):
        r = estimate_pose(o_P, uv, FISHEYE, method)
        assert r.status == "ok" and np.abs(r.c_M_o - c_M_o).max() < 1e-9, method
    np.testing.assert_allclose(pixel_to_normalized(FISHEYE, uv), (o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3])[:, :2]
                               / (o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3])[:, 2:], atol=1e-12)  # fmt: skip


@pytest.mark.slow
def test_calibrate_intrinsics_model_fisheye_recovers_the_lens(tmp_path):
    """`calibrate intrinsics --model fisheye` on 16 ray-traced views of a chessboard through the lens
    (render_board traces each sub-pixel's ray back through the fisheye): each of px, py, u0, v0 and
    k1-k4 within 4σ of the truth by the fit's own σ (measured 0.26-1.16σ: px 0.06 px off, σ 0.05), the
    views reprojecting below 0.3 px (0.065); the ROS file says equidistant."""
    board = Board("chessboard", 6, 9, 0.03)
    folder = tmp_path / "views"
    folder.mkdir()
    for k, c_M_b in enumerate(board_views(FISHEYE, board, views=16, seed=3, fill=(0.5, 0.8))):
        cv2.imwrite(str(folder / f"view{k:02d}.png"), render_board(board, FISHEYE, c_M_b, RenderOptions(noise=1.0, seed=k)))
    out = tmp_path / "fisheye.yaml"
    r = run_vservo("calibrate", "intrinsics", folder, "--pattern", "chessboard", "--rows", "6", "--cols", "9",
                   "--spacing", "0.03", "--model", "fisheye", "--out", out, "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    cam = read_camera(out)
    assert cam.fisheye and "distortion_model: equidistant" in out.read_text()
    assert summary["rms_px"] < 0.3 and sum(i["status"] == "used" for i in summary["images"]) >= 12
    got = {"px": cam.px, "py": cam.py, "u0": cam.u0, "v0": cam.v0, **dict(zip(("k1", "k2", "k3", "k4"), cam.dist, strict=True))}
    truth = {"px": FISHEYE.px, "py": FISHEYE.py, "u0": FISHEYE.u0, "v0": FISHEYE.v0,
             **dict(zip(("k1", "k2", "k3", "k4"), FISHEYE.dist, strict=True))}  # fmt: skip
    for name, value in got.items():  # measured: 0.26-1.16 σ
        assert abs(value - truth[name]) < 4 * summary["std"][name], (name, value, truth[name], summary["std"][name])
    refused = run_vservo("calibrate", "intrinsics", folder, "--pattern", "chessboard", "--rows", "6", "--cols", "9",
                         "--spacing", "0.03", "--model", "fisheye", "--distortion", "rational", "--out", out)  # fmt: skip
    assert refused.returncode == 2 and "--distortion rational is a pinhole's" in refused.stderr


def test_dots_are_rendered_tracked_and_posed_through_a_fisheye():
    """The cylinder target 0.4 m off and 45° off axis, rendered through the lens (its outlines
    projected by the model), followed by the model-based tracker over 20 frames as it drifts 2 mm a
    frame, and posed from what the tracker measured: every dot in view (as the loop counts it: not
    seen nearly edge-on) tracked, within 0.25 px of its true image's centroid, the pose within 1 mm
    and 0.5° of the truth in every frame (measured: 0.42 mm, 0.19°); believing the lens a pinhole,
    the same pixels give a pose over 100 mm and 2° off."""
    target = load_target("cylinder")
    tracker = DotTracker(target, FISHEYE)
    pinhole = Camera(FISHEYE.px, FISHEYE.py, FISHEYE.u0, FISHEYE.v0, 800, 600)
    for k in range(20):
        c_M_o = from_pose([0.25 + 0.002 * k, 0.12, 0.28], [0.4, -0.6, 0.1])
        shot = render(target, FISHEYE, c_M_o, RenderOptions(noise=1.0, seed=k))
        if k == 0:
            rows = np.flatnonzero(shot.visible & visible(target, c_M_o, EDGE_ON_COS))  # as the loop starts it
            assert len(rows) >= 6
            tracker.start(shot.image, rows, shot.centroids[rows])
        uv, _, status = tracker.step(shot.image)
        seen = [r for r, st in enumerate(status) if st in MEASURED]
        assert seen == list(rows), k
        assert np.abs(uv[seen] - shot.centroids[seen]).max() < 0.25, k
        for cam, mm, deg in ((FISHEYE, 1.0, 0.5), (pinhole, None, None)):
            r = estimate_pose(target.xyz[seen], uv[seen], cam)
            error = (1e3 * np.linalg.norm(r.c_M_o[:3, 3] - c_M_o[:3, 3]),
                     np.degrees(np.linalg.norm(thetau(r.c_M_o[:3, :3] @ c_M_o[:3, :3].T))))  # fmt: skip
            if mm is not None:
                assert error[0] < mm and error[1] < deg, (k, error)
            else:  # believing the lens a pinhole
                assert error[0] > 100 and error[1] > 2, (k, error)


def test_a_fisheyes_calibration_is_not_taken_for_a_scenarios_pinhole(tmp_path):
    """`tolerance --tolerances-from` with a fisheye's camera file: refused naming it (its k1-k4 are not
    OpenCV's k1 k2 p1 p2 k3 that errors.camera.distortion draws), never read as a pinhole's."""
    from vservo_cli.experiment.tolerance.priors import from_files

    write_camera(FISHEYE, tmp_path / "fisheye.yaml")
    names = ["px", "py", "u0", "v0", "k1", "k2", "k3", "k4"]
    meta = {"covariance": {"parameters": names, "matrix": np.eye(8).tolist()}, "images": []}
    (tmp_path / "fisheye.meta.json").write_text(json.dumps(meta))
    with pytest.raises(VservoError, match="a fisheye's calibration"):
        from_files(tmp_path / "fisheye.yaml", None)


def test_a_scenario_behind_a_fisheye_lens_closes_its_loop_through_the_images():
    """`camera.fisheye: [k1, k2, k3, k4]` puts the lens on the scenario's camera (the truth's and, with
    its calibration errors, the controller's): Table 2's 300 mm move, the head turned 0.2 rad so that
    the target starts near the image's edge (its dots up to 6 px from where a pinhole of the same
    intrinsics would put them), rendered through the lens and tracked, ends within 5 mm / 1° on the
    true error (measured 2.5 mm, 0.06°); four coefficients or none."""
    from vservo_cli.experiment.loop import run
    from vservo_cli.experiment.scenario import build, load_scenario
    from vservo_cli.sim.world import World

    lens = ["camera.fisheye=[-0.012, 0.018, -0.011, 0.0024]", "pantilt_control=false", "pantilt0=[0.2, 0.0]"]
    sc = load_scenario("paper-table2-trans", lens)
    cam = build(sc).true.camera
    assert cam.fisheye and build(sc).believed.camera.fisheye
    world = World(build(sc).true)
    c_M_o = world.c_M_o()
    c_P = world.target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    pinhole = Camera(cam.px, cam.py, cam.u0, cam.v0, cam.width, cam.height)
    assert np.abs(project(cam, c_P) - project(pinhole, c_P)).max() > 4
    r = run(sc, images=True)
    assert r.converged and r.true_error[0] < 5 and r.true_error[1] < 1, (r.status, r.true_error)
    with pytest.raises(VservoError, match="expected 4 finite numbers"):
        load_scenario("paper-table2-trans", ["camera.fisheye=[0.1, 0.0, 0.0]"])
