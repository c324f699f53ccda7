"""Camera files: every format written and read back, detection by content, and broken files refused."""

import warnings
from pathlib import Path

import numpy as np
import pytest

from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import VservoError
from vservo_cli.core.housing import Housing
from vservo_cli.io.camera_file import read_camera, write_camera

CALIB = Path(__file__).resolve().parents[2] / "calib"
OPENCV_CAM = Camera(612.25, 608.5, 318.75, 243.125, 640, 480, dist=(-0.28, 0.09, 0.0012, -0.0008, -0.01))
RATIONAL_CAM = Camera(
    612.25, 608.5, 318.75, 243.125, 640, 480, dist=(0.3, -0.1, 0.001, -0.002, 0.02, 0.35, -0.08, 0.03)
)
VISP_CAM = Camera(1089.9, 1090.1, 326.1, 230.5, 640, 480, kud=-0.196, kdu=0.204)
PINHOLE_CAM = Camera(1129.0, 1130.6, 317.9, 229.1, 640, 480)


@pytest.mark.parametrize(
    "cam", [OPENCV_CAM, RATIONAL_CAM, PINHOLE_CAM], ids=["plumb_bob", "rational", "pinhole"]
)
@pytest.mark.parametrize("fmt,name", [("ros", "c.yaml"), ("opencv", "c.yaml"), ("opencv", "c.xml")])
def test_ros_and_opencv_round_trip_exactly(tmp_path, cam, fmt, name):
    """ROS YAML, OpenCV YAML and OpenCV XML hold the camera to the last bit."""
    write_camera(cam, tmp_path / name, fmt)
    assert read_camera(tmp_path / name) == cam


@pytest.mark.parametrize("cam", [VISP_CAM, PINHOLE_CAM], ids=["with-distortion", "without"])
def test_visp_round_trips_exactly(tmp_path, cam):
    """ViSP XML holds px, py, u0, v0, kud and kdu."""
    write_camera(cam, tmp_path / "c.xml", "visp")
    assert read_camera(tmp_path / "c.xml") == cam


def test_visp_written_as_ros_keeps_projection(tmp_path):
    """ViSP's kud becomes k1, exact for projection; the lost kdu is said in a warning."""
    with pytest.warns(UserWarning, match="kdu"):
        write_camera(VISP_CAM, tmp_path / "c.yaml", "ros")
    back = read_camera(tmp_path / "c.yaml")
    assert back.dist == (-0.196, 0.0, 0.0, 0.0, 0.0) and back.px == VISP_CAM.px


def test_opencv_written_as_visp_warns_with_the_fit_error(tmp_path):
    """A multi-term OpenCV model written to ViSP gets fitted kud/kdu and a warning with the pixel error."""
    with pytest.warns(UserWarning, match=r"px apart at worst"):
        write_camera(OPENCV_CAM, tmp_path / "c.xml", "visp")
    back = read_camera(tmp_path / "c.xml")
    assert back.model == "visp" and back.kud < 0 < back.kdu


def test_visp_file_with_both_models_reads_the_distorted_one(tmp_path):
    """ViSP's own example layout: the model with distortion is preferred."""
    (tmp_path / "c.xml").write_text(
        '<?xml version="1.0"?><root><camera><name>myCamera</name><image_width>640</image_width>'
        "<image_height>480</image_height><model><type>perspectiveProjWithoutDistortion</type><px>1129.0</px>"
        "<py>1130.6</py><u0>317.9</u0><v0>229.1</v0></model><model><type>perspectiveProjWithDistortion</type>"
        "<px>1089.9</px><py>1090.1</py><u0>326.1</u0><v0>230.5</v0><kud>-0.196</kud><kdu>0.204</kdu></model>"
        "</camera></root>"
    )
    assert read_camera(tmp_path / "c.xml") == VISP_CAM


def test_ros_file_as_written_by_camera_calibration(tmp_path):
    """A camera_info YAML as ROS's calibrator writes it."""
    (tmp_path / "c.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [612.25, 0, 318.75, 0, 608.5, 243.125, 0, 0, 1]\ndistortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.28, 0.09, 0.0012, -0.0008, -0.01]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
        "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [612.25, 0, 318.75, 0, 0, 608.5, 243.125, 0, 0, 0, 1, 0]\n"
    )
    assert read_camera(tmp_path / "c.yaml") == OPENCV_CAM


@pytest.mark.parametrize(
    "name", ["camera.ros.yaml", "camera.opencv.yaml", "camera.opencv.xml", "camera.visp.xml"]
)
def test_example_files_in_calib_read(name):
    """The example files in calib/ are the same camera in each format."""
    cam = read_camera(CALIB / name)
    assert (cam.px, cam.py, cam.width, cam.height) == pytest.approx((550.04, 542.37, 640, 480), abs=0.01)


BROKEN = {
    "missing.yaml": None,
    "empty.yaml": "",
    "list.yaml": "- 1\n- 2\n",
    "no_data.yaml": "camera_matrix:\n  rows: 3\n",
    "short_K.yaml": "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 2, 3]\n",
    "equidistant_no_coefficients.yaml": "camera_matrix:\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: equidistant\n",
    "unknown_model.yaml": "camera_matrix:\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: double_sphere\n",
    "bad_yaml.yaml": "camera_matrix: [unclosed\n",
    "opencv_broken.yaml": "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: [\n",
    "opencv_no_K.xml": '<?xml version="1.0"?><opencv_storage><x>1</x></opencv_storage>',
    "visp_no_px.xml": "<root><camera><model><type>perspectiveProjWithoutDistortion</type><py>1</py></model></camera></root>",
    "visp_no_model.xml": "<root><camera><name>c</name></camera></root>",
    "other.xml": "<robot name='r'/>",
    "truncated.xml": "<root><camera>",
    "zero_focal.yaml": "camera_matrix:\n  data: [0, 0, 320, 0, 500, 240, 0, 0, 1]\n",
    "binary.yaml": b"\xff\xfe\x00garbage",
}


@pytest.mark.parametrize("name", BROKEN)
def test_broken_camera_file_is_a_usage_error_naming_it(tmp_path, name):
    """Every broken or unsupported file is a VservoError (exit 2) whose one-line message names the file."""
    content = BROKEN[name]
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(VservoError) as e:
        read_camera(path)
    assert e.value.exit_code == 2
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_write_is_atomic_and_leaves_no_temporary(tmp_path):
    """Writing replaces the file whole and leaves nothing else in the folder."""
    write_camera(OPENCV_CAM, tmp_path / "c.yaml", "ros")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_camera(VISP_CAM, tmp_path / "c.yaml", "ros")
    assert [p.name for p in tmp_path.iterdir()] == ["c.yaml"]
    assert read_camera(tmp_path / "c.yaml").px == VISP_CAM.px
    np.testing.assert_equal(read_camera(tmp_path / "c.yaml").K, VISP_CAM.K)


HOUSED = [
    Camera(800.0, 790.0, 319.5, 239.5, 640, 480, dist=(0.1, -0.02, 0.0, 0.0, 0.0),
           housing=Housing("flat", 1.34, distance=0.025, thickness=0.008, normal=(0.02, 0.0, 1.0))),
    Camera(800.0, 790.0, 319.5, 239.5, 640, 480, housing=Housing("dome", 1.333, radius=0.06, offset=(0.001, -0.002, 0.003))),
    Camera(800.0, 790.0, 319.5, 239.5, 640, 480, housing=Housing("flat", 1.34, distance=0.025, thickness=0.008,
                                                                 outer_layers=((0.003, 1.52), (0.005, 1.49)))),
]  # fmt: skip


@pytest.mark.parametrize("name,fmt", [("c.yaml", "ros"), ("c.yml", "opencv"), ("c.xml", "opencv")])
@pytest.mark.parametrize("cam", HOUSED, ids=["flat", "dome", "layered"])
def test_a_housing_block_goes_through_ros_and_opencv_files(tmp_path, cam, name, fmt):
    """A camera behind a port written as ROS YAML or OpenCV YAML/XML (a `housing:` block, which ROS's
    and OpenCV's own readers skip) reads back with the same housing and intrinsics: its pixels the
    same to 1e-12 px."""
    from vservo_cli.core.camera import project

    write_camera(cam, tmp_path / name, fmt)
    back = read_camera(tmp_path / name)
    assert back.housing == cam.housing
    P = np.array([[0.1, -0.05, 1.0], [-0.3, 0.2, 1.5]])
    np.testing.assert_allclose(project(back, P), project(cam, P), rtol=0, atol=1e-12)


def test_a_housing_is_never_dropped_silently(tmp_path):
    """ViSP's XML has no place for a housing: writing one there is refused, naming the formats that
    hold it; a housing block with a key it does not have is refused, naming the key."""
    with pytest.raises(VservoError, match="ViSP's camera XML has no place for a housing"):
        write_camera(HOUSED[0], tmp_path / "c.xml", "visp")
    assert not (tmp_path / "c.xml").exists()
    write_camera(HOUSED[0], tmp_path / "c.yaml", "ros")
    (tmp_path / "c.yaml").write_text((tmp_path / "c.yaml").read_text() + "  depth: 30\n")
    with pytest.raises(VservoError, match="housing: depth: unknown key"):
        read_camera(tmp_path / "c.yaml")
    write_camera(HOUSED[2], tmp_path / "c.yaml", "ros")
    (tmp_path / "c.yaml").write_text((tmp_path / "c.yaml").read_text() + "  thickness: 0.01\n")
    with pytest.raises(VservoError, match="layers and thickness or glass_index both given"):
        read_camera(tmp_path / "c.yaml")


def test_vservo_pose_through_a_camera_file_s_housing(tmp_path):
    """`vservo pose` with a camera file behind a flat port computes each pose through the port:
    the dots' exact refracted pixels give the true pose (1e-6 m), which the same file without its
    housing misses by centimetres."""
    from tests.helpers import run_vservo
    from vservo_cli.core.camera import project
    from vservo_cli.core.geometry import from_pose
    from vservo_cli.io.tables import TRACK_COLUMNS, read_poses, write_csv
    from vservo_cli.io.target_file import load_target

    target, cam = load_target("mire2"), HOUSED[0]
    rows = []
    truths = [from_pose(np.array([0.02 * k, -0.01, 0.9 + 0.02 * k]), np.array([0.1, 0.05 * k, 0.0])) for k in range(5)]
    for k, M in enumerate(truths):
        uv = project(cam, target.xyz @ M[:3, :3].T + M[:3, 3])
        rows += [[k, k / 25, k * 40_000_000, d, u, v, 300.0, "tracked"] for d, (u, v) in zip(target.ids, uv, strict=True)]
    write_csv(tmp_path / "tracks.csv", TRACK_COLUMNS, rows, [], {})
    write_camera(cam, tmp_path / "cam.yaml", "ros")
    write_camera(Camera(cam.px, cam.py, cam.u0, cam.v0, 640, 480, dist=cam.dist), tmp_path / "air.yaml", "ros")
    for camera, out in (("cam.yaml", "p.csv"), ("air.yaml", "air.csv")):
        r = run_vservo("-q", "pose", tmp_path / "tracks.csv", "--target", "mire2", "--camera", tmp_path / camera,
                       "--out", tmp_path / out)  # fmt: skip
        assert r.returncode == 0, r.stderr
    through = [np.linalg.norm(p.c_M_o[:3, 3] - M[:3, 3]) for p, M in zip(read_poses(tmp_path / "p.csv"), truths, strict=True)]
    air = [np.linalg.norm(p.c_M_o[:3, 3] - M[:3, 3]) for p, M in zip(read_poses(tmp_path / "air.csv"), truths, strict=True)]
    assert max(through) < 1e-6 and min(air) > 0.01


VISP_KANNALA_BRANDT = """<?xml version="1.0"?>
<root>
  <camera>
    <name>Camera</name>
    <image_width>640</image_width>
    <image_height>480</image_height>
    <model>
      <type>perspectiveProjWithoutDistortion</type>
      <px>287.6</px>
      <py>287.4</py>
      <u0>320.3</u0>
      <v0>241.1</v0>
    </model>
    <model>
      <type>ProjWithKannalaBrandtDistortion</type>
      <px>287.6</px>
      <py>287.4</py>
      <u0>320.3</u0>
      <v0>241.1</v0>
      <k1>-0.0086</k1>
      <k2>0.0438</k2>
      <k3>-0.0403</k3>
      <k4>0.0071</k4>
      <k5>0</k5>
    </model>
  </camera>
</root>
"""


def test_a_visp_fisheye_calibration_is_read_as_the_fisheye_not_the_pinhole(tmp_path):
    """A ViSP XML whose distortion is Kannala-Brandt (beside its distortion-free pinhole, as ViSP
    writes it) is the fisheye with its k1-k4, never the pinhole beside it."""
    (tmp_path / "kb.xml").write_text(VISP_KANNALA_BRANDT)
    cam = read_camera(tmp_path / "kb.xml")
    assert cam == Camera(287.6, 287.4, 320.3, 241.1, 640, 480, dist=(-0.0086, 0.0438, -0.0403, 0.0071), fisheye=True)


def test_rational_polynomial_short_of_its_eight_coefficients_is_refused_naming_the_count(tmp_path):
    (tmp_path / "r.yaml").write_text(
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n"
        "distortion_model: rational_polynomial\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
        "  data: [0.1, -0.05, 0, 0, 0.01]\n"
    )
    with pytest.raises(VservoError, match=r"rational_polynomial has 8 coefficients \(k1 k2 p1 p2 k3 k4 k5 k6\), not 5"):
        read_camera(tmp_path / "r.yaml")
