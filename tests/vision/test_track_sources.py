"""`vservo track` on real sequences and on recordings in every container, and its bad inputs."""

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tests.dots import mire2_dots
from tests.helpers import run_vservo
from tests.sequences import CAM, plate_poses, rendered, write_images
from vservo_cli.io.camera_file import write_camera
from vservo_cli.io.recording import RecordingWriter, decode_image_message, open_source
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions

CALIB = Path(__file__).resolve().parents[2] / "calib"
PLATE = load_target("mire2")


def read_rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_mire2_all_five_dots_tracked_in_every_frame(visp_images, tmp_path):
    """ViSP's mire-2, 501 real frames: from the first frame's positions the five dots are tracked in
    every frame, each within 0.5 px of an independent per-frame detection (tests/dots.py)."""
    r = run_vservo(
        "track",
        str(visp_images / "mire-2/image.%04d.pgm"),
        "--target",
        "mire2",
        "--camera",
        CALIB / "mire2.ros.yaml",
        "--init",
        CALIB / "mire2-init.csv",
        "--out",
        tmp_path / "tracks.csv",
    )
    assert r.returncode == 0, r.stderr
    rows = read_rows(tmp_path / "tracks.csv")
    assert len(rows) == 5 * 501 and {row["status"] for row in rows} == {"tracked"}
    uv = np.array([[float(row["u"]), float(row["v"])] for row in rows]).reshape(501, 5, 2)
    previous = None
    for k in range(501):
        gray = cv2.imread(str(visp_images / f"mire-2/image.{k + 1:04d}.pgm"), cv2.IMREAD_GRAYSCALE)
        previous = mire2_dots(gray, previous)
        assert np.linalg.norm(uv[k] - previous, axis=1).max() < 0.5, k
    assert np.abs(np.diff(uv, axis=0)).max() < 15  # no jump: hand-held motion only


@pytest.fixture(scope="module")
def plate_sequence():
    return rendered(PLATE, plate_poses(15), RenderOptions(noise=2, texture=20))


def write_recording(path: Path, fmt: str, frames) -> Path:
    with RecordingWriter(path, fmt) as w:
        for f in frames:
            w.add_image("/camera/image_raw", 10**11 + f.stamp_ns, f.image)
            w.add_joint_state("/pantilt/joint_states", 10**11 + f.stamp_ns, ["pan", "tilt"], [0.0, 0.0])
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    "fmt,name", [("mcap", "rec.mcap"), ("ros1", "rec.bag"), ("ros2", "rec2"), ("ros2-sqlite3", "rec3")]
)
def test_every_container_gives_the_same_tracks(plate_sequence, tmp_path, fmt, name):
    """A rendered sequence written as MCAP, ROS 1 bag, ROS 2 bag (MCAP and sqlite3 storage) and read
    back by `vservo track` gives the tracks of the image folder, with the message stamps as times."""
    frames, truth = plate_sequence
    folder = write_images(tmp_path / "images", frames)
    recording = write_recording(tmp_path / name, fmt, frames)
    write_camera(CAM, tmp_path / "cam.yaml")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    source = recording / "rec3.db3" if fmt == "ros2-sqlite3" else recording
    for src, out in [(folder, "a.csv"), (source, "b.csv")]:
        r = run_vservo(
            "track",
            src,
            "--target",
            "mire2",
            "--camera",
            tmp_path / "cam.yaml",
            "--init",
            init,
            "--out",
            tmp_path / out,
        )
        assert r.returncode == 0, r.stderr
    a, b = read_rows(tmp_path / "a.csv"), read_rows(tmp_path / "b.csv")
    assert [(x["frame"], x["dot"], x["u"], x["v"], x["status"]) for x in a] == [
        (x["frame"], x["dot"], x["u"], x["v"], x["status"]) for x in b
    ]
    assert [float(x["t"]) for x in b[::5]] == pytest.approx([100.0 + k / 25 for k in range(15)])
    uv = np.array([[float(x["u"]), float(x["v"])] for x in b]).reshape(15, 5, 2)
    assert max(np.linalg.norm(uv[k] - truth[k].centroids, axis=1).max() for k in range(15)) < 0.2


def test_compressed_and_other_encodings_decode():
    """CompressedImage (PNG) and Image in mono16, rgb8 and bgr8 all decode to the same grey image."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="c")
    gray = np.random.default_rng(0).integers(0, 256, (6, 8)).astype(np.uint8)
    png = T["sensor_msgs/msg/CompressedImage"](
        header=header, format="png", data=np.frombuffer(cv2.imencode(".png", gray)[1], np.uint8)
    )
    assert np.array_equal(decode_image_message(png, "sensor_msgs/msg/CompressedImage"), gray)
    wide = (gray.astype(np.uint16) << 8).astype("<u2")
    mono16 = T["sensor_msgs/msg/Image"](
        header=header,
        height=6,
        width=8,
        encoding="mono16",
        is_bigendian=0,
        step=16,
        data=np.frombuffer(wide.tobytes(), np.uint8),
    )
    assert np.array_equal(decode_image_message(mono16, "sensor_msgs/msg/Image"), gray)
    rgb = np.repeat(gray[:, :, None], 3, axis=2)
    for enc in ("rgb8", "bgr8"):
        msg = T["sensor_msgs/msg/Image"](
            header=header, height=6, width=8, encoding=enc, is_bigendian=0, step=24, data=rgb.ravel()
        )
        assert np.array_equal(decode_image_message(msg, "sensor_msgs/msg/Image"), gray)


def test_several_image_topics_need_topic(plate_sequence, tmp_path):
    """A bag with two image topics: without --topic exit 2 listing both; with it, that topic is read."""
    frames, _ = plate_sequence
    with RecordingWriter(tmp_path / "two.mcap", "mcap") as w:
        for f in frames[:3]:
            w.add_image("/left/image_raw", f.stamp_ns, f.image)
            w.add_image("/right/image_raw", f.stamp_ns, 255 - f.image)
    r = run_vservo("track", tmp_path / "two.mcap", "--target", "mire2", "--out", tmp_path / "t.csv")
    assert r.returncode == 2 and "/left/image_raw, /right/image_raw" in r.stderr
    src = open_source(tmp_path / "two.mcap", topic="/right/image_raw")
    assert np.array_equal(next(src.frames).image, 255 - frames[0].image)


@pytest.mark.slow
def test_corrupt_frame_is_a_warning_and_a_lost_frame(plate_sequence, tmp_path):
    """A broken file in the folder: one warning naming it, its dots lost, the run completes (exit 0)."""
    frames, truth = plate_sequence
    folder = write_images(tmp_path / "images", frames)
    (folder / "image.0007.png").write_bytes(b"not a png at all")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    r = run_vservo("track", folder, "--target", "mire2", "--init", init, "--out", tmp_path / "t.csv")
    assert r.returncode == 0, r.stderr
    assert "image.0007.png: cannot decode the image; its dots are lost" in r.stderr
    rows = read_rows(tmp_path / "t.csv")
    assert {x["status"] for x in rows if x["frame"] == "7"} == {"lost"}
    assert {x["status"] for x in rows if int(x["frame"]) > 8} == {"tracked"}


def ros2_bag_with_joint_states_only(path: Path) -> Path:
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        msg = T["sensor_msgs/msg/JointState"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
            ),
            name=["a"],
            position=np.zeros(1),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        w.write(c, 0, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    "case,code,needle",
    [
        ("missing", 2, "nowhere.bag: no such file or folder"),
        ("unknown format", 2, "unknown source format .xyz"),
        ("pattern without files", 2, "the pattern matches no file"),
        ("missing topic", 2, "no topic /nope"),
        ("no image topic", 2, "no sensor_msgs/Image or CompressedImage topic"),
        ("three clicks", 2, "--init gives 3 dots; at least 4 are needed"),
        ("unknown dot", 2, "dot 7 is not in target 'mire2'"),
        ("symmetric auto", 1, "auto init is ambiguous"),
    ],
)
def test_track_bad_input(plate_sequence, tmp_path, case, code, needle):
    """Bad input gets the documented exit code and one line naming the cause."""
    frames, truth = plate_sequence
    folder = write_images(tmp_path / "images", frames[:3])
    source, extra = str(folder), ["--init", str(tmp_path / "init.csv")]
    clicks = list(enumerate(truth[0].centroids))
    if case == "missing":
        source = str(tmp_path / "nowhere.bag")
    elif case == "unknown format":
        source = str(tmp_path / "x.xyz")
        Path(source).write_text("?")
    elif case == "pattern without files":
        source = str(tmp_path / "frame%03d.png")
    elif case == "missing topic":
        source = str(write_recording(tmp_path / "r.bag", "ros1", frames[:2]))
        extra += ["--topic", "/nope"]
    elif case == "no image topic":
        source = str(ros2_bag_with_joint_states_only(tmp_path / "js"))
    elif case == "three clicks":
        clicks = clicks[:3]
    elif case == "unknown dot":
        clicks = [*clicks[:4], (7, clicks[4][1])]
    elif case == "symmetric auto":
        write_camera(CAM, tmp_path / "cam.yaml")
        extra = ["--init", "auto", "--camera", str(tmp_path / "cam.yaml")]
    (tmp_path / "init.csv").write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in clicks))
    r = run_vservo("track", source, "--target", "mire2", *extra, "--out", tmp_path / "t.csv")
    assert r.returncode == code, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_visp_cube_dots_coming_into_view_are_picked_up(visp_images, tmp_path):
    """ViSP's cube, 80 real frames, turning: from the first face's twelve dots the model-based tracker
    keeps them all and picks up the bottom face's dots as they come round; at the end every measured
    dot sits on a blob found by an independent detector (tests/dots.py), and over the sequence at
    least 95 % of the measurements do (the rest are dots just coming round, seen edge-on)."""
    from tests.dots import bright_blobs_on_dark

    r = run_vservo(
        "track",
        str(visp_images / "cube/image.%04d.pgm"),
        "--target",
        "visp-cube",
        "--camera",
        CALIB / "visp-cube.ros.yaml",
        "--init",
        CALIB / "visp-cube-init.csv",
        "--out",
        tmp_path / "t.csv",
    )
    assert r.returncode == 0, r.stderr
    rows = read_rows(tmp_path / "t.csv")
    measured = [x for x in rows if x["status"] in ("tracked", "reacquired")]
    first_face = [x for x in measured if int(x["dot"]) < 12]
    assert len(first_face) == 12 * 80
    blobs = {}
    near = 0
    for x in measured:
        k = int(x["frame"])
        if k not in blobs:
            gray = cv2.imread(str(visp_images / f"cube/image.{k:04d}.pgm"), cv2.IMREAD_GRAYSCALE)
            blobs[k] = bright_blobs_on_dark(gray, threshold=100)[:, :2]
        d = np.linalg.norm(blobs[k] - [float(x["u"]), float(x["v"])], axis=1).min()
        near += d < 1.5
        if k == 79:
            assert d < 0.5, x
    assert near >= 0.95 * len(measured)
    last = {int(x["dot"]) for x in measured if x["frame"] == "79"}
    assert len({d for d in last if 12 <= d < 24}) >= 8  # the bottom face, picked up on the way


@pytest.mark.slow
def test_video_and_glob_sources_track_like_the_folder(plate_sequence, tmp_path):
    """The rendered sequence as an MJPEG video (times from its frame rate) and as a glob gives the
    folder's tracks: the glob exactly, the video within the compression's 0.3 px."""
    frames, truth = plate_sequence
    folder = write_images(tmp_path / "images", frames)
    video = cv2.VideoWriter(
        str(tmp_path / "rec.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25, (640, 480), isColor=False
    )
    assert video.isOpened()
    for f in frames:
        video.write(f.image)
    video.release()
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    for src, out in [
        (folder, "folder.csv"),
        (str(folder / "image.*.png"), "glob.csv"),
        (tmp_path / "rec.avi", "video.csv"),
    ]:
        r = run_vservo("track", src, "--target", "mire2", "--init", init, "--out", tmp_path / out)
        assert r.returncode == 0, r.stderr
    a, g, v = (read_rows(tmp_path / n) for n in ("folder.csv", "glob.csv", "video.csv"))
    assert a == g
    assert len(v) == len(a) and {x["status"] for x in v} == {"tracked"}
    gap = max(
        np.hypot(float(x["u"]) - float(y["u"]), float(x["v"]) - float(y["v"]))
        for x, y in zip(a, v, strict=True)
    )
    assert gap < 0.3
    assert float(v[-1]["t"]) == pytest.approx(14 / 25)


def test_overlay_draws_every_frame_with_its_dots(plate_sequence, tmp_path):
    """--overlay writes one image a frame, a tracked dot ringed in green where it was found."""
    frames, truth = plate_sequence
    folder = write_images(tmp_path / "images", frames[:4])
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    r = run_vservo(
        "track",
        folder,
        "--target",
        "mire2",
        "--init",
        init,
        "--out",
        tmp_path / "t.csv",
        "--overlay",
        tmp_path / "ov",
    )
    assert r.returncode == 0, r.stderr
    drawn = sorted((tmp_path / "ov").iterdir())
    assert [p.name for p in drawn] == [f"frame_{k:06d}.png" for k in range(4)]
    image = cv2.imread(str(drawn[3]))
    u, v = truth[3].centroids[0]
    ring = image[int(v) - 15 : int(v) + 16, int(u) - 15 : int(u) + 16]
    green = (ring[:, :, 1] > 150) & (ring[:, :, 0] < 80) & (ring[:, :, 2] < 80)
    assert green.sum() > 10


def test_the_sidecar_names_the_recording_and_its_camera_info(plate_sequence, tmp_path):
    """tracks.meta.json carries the recording's sha256 among its inputs and the CameraInfo topic the
    camera was read from, so that a table says which recording and which calibration made it."""
    import hashlib
    import json

    frames, truth = plate_sequence
    path = tmp_path / "rec.mcap"
    with RecordingWriter(path, "mcap") as w:
        for f in frames[:4]:
            w.add_image("/camera/image_raw", 10**11 + f.stamp_ns, f.image)
            w.add_camera_info("/camera/camera_info", 10**11 + f.stamp_ns, CAM)
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    r = run_vservo("track", path, "--target", "mire2", "--init", init, "--out", tmp_path / "t.csv")
    assert r.returncode == 0, r.stderr
    meta = json.loads((tmp_path / "t.meta.json").read_text())
    assert meta["inputs"][str(path)] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert meta["parameters"]["camera_info_topic"] == "/camera/camera_info"


def test_16_bit_images_holding_8_bits_are_named_and_scaled_on_request(plate_sequence, tmp_path):
    """A 16UC1 topic (rosbags' writer) whose values are 0-255: read as cv_bridge reads it (÷256) it
    is black, and the warning names the topic and --image-scale; with --image-scale 1 the tracks
    are those of the same frames as mono8."""
    frames, truth = plate_sequence
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    bag = tmp_path / "wide"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=store)
        for f in frames[:5]:
            ns = round((100 + f.t) * 1e9)
            stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            h, wd = f.image.shape
            msg = T["sensor_msgs/msg/Image"](header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="camera"),
                                             height=h, width=wd, encoding="16UC1", is_bigendian=0, step=2 * wd,
                                             data=f.image.astype("<u2").view(np.uint8).ravel())  # fmt: skip
            w.write(c, ns, store.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    folder = write_images(tmp_path / "images", frames[:5])
    write_camera(CAM, tmp_path / "cam.yaml")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    given = ["--target", "mire2", "--camera", tmp_path / "cam.yaml", "--init", init]
    black = run_vservo("track", bag, *given, "--out", tmp_path / "black.csv")
    warned = [line for line in black.stderr.splitlines() if "16-bit images whose values all fit in 8 bits" in line]
    assert len(warned) == 1 and "/camera/image_raw" in warned[0] and "--image-scale 1" in warned[0], black.stderr
    scaled = run_vservo("track", bag, *given, "--image-scale", "1", "--out", tmp_path / "scaled.csv")
    plain = run_vservo("track", folder, *given, "--out", tmp_path / "plain.csv")
    assert scaled.returncode == 0 and plain.returncode == 0, scaled.stderr
    assert "16-bit" not in scaled.stderr
    cols = ("frame", "dot", "u", "v", "status")
    a, b = read_rows(tmp_path / "scaled.csv"), read_rows(tmp_path / "plain.csv")
    assert [tuple(x[k] for k in cols) for x in a] == [tuple(x[k] for k in cols) for x in b]
