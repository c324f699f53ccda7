"""Recordings vservo did not make: files written by rosbags', mcap's and Foxglove's writers, read back
with the numbers checked."""

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tests.arms import read_q, trajectory, write_run
from tests.helpers import run_vservo
from vservo_cli.robot.model import load_robot

EPOCH = 1723456789.1234567  # a real stamp: 16 significant digits
EPOCH_NS = 1723456789_123456789  # one a float of seconds cannot hold to the nanosecond


def ros2_joint_states(path: Path, stamps: list[int], names: list[str], positions) -> Path:
    """A ROS 2 bag (rosbags' writer) with one sensor_msgs/JointState per stamp (ns)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for t, p in zip(stamps, positions, strict=True):
            sec, ns = divmod(t, 10**9)
            msg = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=""
                ),
                name=names,
                position=np.asarray(p, dtype=float),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            w.write(c, sec * 10**9 + ns, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    return path


def shift_times(poses: Path, t0_ns: int, fps: float) -> list[int]:
    """Re-stamp poses.csv at ``t0_ns + k / fps`` (ns, written exactly); returns the stamps."""
    with open(poses) as f:
        rows = list(csv.DictReader(f))
    stamps = [t0_ns + round(k * 1e9 / fps) for k in range(len(rows))]
    for row, t in zip(rows, stamps, strict=True):
        row["t"], row["stamp_ns"] = repr(t / 1e9), t
    with open(poses, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return stamps


def joints_cmd(tmp: Path, q0, *extra) -> list:
    return [
        "joints",
        tmp / "poses.csv",
        "--robot",
        "rov-arm6",
        "--rig",
        tmp / "rig.yaml",
        "--pantilt",
        tmp / "js",
        "--q0",
        ",".join(map(str, q0)),
        "--out",
        tmp / "joints.csv",
        *extra,
    ]


@pytest.mark.slow
def test_head_joints_by_name_at_epoch_stamps(tmp_path):
    """A 30 fps JointState of a whole robot (arm and head joints, epoch stamps): without names it is
    refused naming the joints it has; with --pan-joint/--tilt-joint every frame gets its own head
    angles (no frame paired with the previous one), and joints.csv keeps the stamps exactly."""
    robot = load_robot("rov-arm6")
    qs, heads = trajectory(robot, n=30, centre=np.array([0.3, -0.3, 1.2, 0.4, 0.8, 0.0]))
    write_run(tmp_path, robot, qs, heads)
    stamps = shift_times(tmp_path / "poses.csv", EPOCH_NS, 30.0)
    names = ["shoulder_pan", "shoulder_lift", "ptu_pan", "ptu_tilt"]
    ros2_joint_states(tmp_path / "js", stamps, names, [[0.5, -0.5, pan, tilt] for pan, tilt in heads])

    refused = run_vservo(*joints_cmd(tmp_path, qs[0]))
    assert refused.returncode == 2
    assert "no joint 'pan' (it has shoulder_pan, shoulder_lift, ptu_pan, ptu_tilt)" in refused.stderr

    r = run_vservo(*joints_cmd(tmp_path, qs[0], "--pan-joint", "ptu_pan", "--tilt-joint", "ptu_tilt"))
    assert r.returncode == 0, r.stderr
    rows, q = read_q(tmp_path / "joints.csv", 6)
    np.testing.assert_allclose(q, np.array(qs), atol=1e-6)
    assert [int(r["stamp_ns"]) for r in rows] == stamps and [float(r["t"]) for r in rows] == [t / 1e9 for t in stamps]


def mcap_ros2_images(path: Path, frames, t0: float, finish: bool) -> Path:
    """Images written by mcap-ros2-support's writer (one chunk a message); without ``finish`` the
    file ends as a killed recorder leaves it: no summary, no footer."""
    from mcap_ros2.writer import Writer as McapRos2Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    stream = open(path, "wb")  # noqa: SIM115 - closed below, finished or not
    writer = McapRos2Writer(stream, chunk_size=1)
    schema = writer.register_msgdef(
        "sensor_msgs/msg/Image", store.generate_msgdef("sensor_msgs/msg/Image", ros_version=2)[0]
    )
    for f in frames:
        t = t0 + f.t
        sec, ns = int(t), round((t - int(t)) * 1e9)
        h, w = f.image.shape
        msg = {
            "header": {"stamp": {"sec": sec, "nanosec": ns}, "frame_id": "camera"},
            "height": h,
            "width": w,
            "encoding": "mono8",
            "is_bigendian": 0,
            "step": w,
            "data": f.image.tobytes(),
        }
        writer.write_message("/camera/image_raw", schema, msg, log_time=sec * 10**9 + ns)
    if finish:
        writer.finish()
    stream.close()
    return path


@pytest.fixture(scope="module")
def plate():
    from tests.sequences import plate_poses, rendered
    from vservo_cli.io.target_file import load_target
    from vservo_cli.sim.render import RenderOptions

    return rendered(load_target("mire2"), plate_poses(15), RenderOptions(noise=2, texture=20))


def track(tmp: Path, source: Path, truth) -> subprocess.CompletedProcess:
    from tests.sequences import CAM
    from vservo_cli.io.camera_file import write_camera

    write_camera(CAM, tmp / "cam.yaml")
    init = tmp / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    return run_vservo(
        "track",
        source,
        "--target",
        "mire2",
        "--camera",
        tmp / "cam.yaml",
        "--init",
        init,
        "--out",
        tmp / "tracks.csv",
    )


def tracked(tmp: Path, truth) -> tuple[list[float], float]:
    """The frames' times and the worst distance of a dot from its true centre (px)."""
    with open(tmp / "tracks.csv") as f:
        rows = list(csv.DictReader(f))
    uv = np.array([[float(r["u"]), float(r["v"])] for r in rows]).reshape(-1, 5, 2)
    worst = max(np.linalg.norm(uv[k] - truth[k].centroids, axis=1).max() for k in range(len(uv)))
    return [float(r["t"]) for r in rows[::5]], worst


@pytest.mark.slow
def test_mcap_without_summary_and_cut_short(plate, tmp_path):
    """An MCAP whose recorder was killed (no summary) is read whole; one cut in the middle of a
    message is read up to the last whole one, with a warning giving its time; the dots within 0.2 px."""
    frames, truth = plate
    stamps = [EPOCH + f.t for f in frames]
    for name, finish in (("whole.mcap", True), ("killed.mcap", False)):
        r = track(tmp_path, mcap_ros2_images(tmp_path / name, frames, EPOCH, finish), truth)
        assert r.returncode == 0, r.stderr
        times, worst = tracked(tmp_path, truth)
        assert times == pytest.approx(stamps, abs=1e-6) and worst < 0.2
    killed = (tmp_path / "killed.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(killed[: int(len(killed) * 0.6)])
    r = track(tmp_path, tmp_path / "cut.mcap", truth)
    assert r.returncode == 0, r.stderr
    times, worst = tracked(tmp_path, truth)
    assert 5 <= len(times) < 15 and worst < 0.2
    assert f"cut.mcap: the recording is cut short after t = {times[-1]:.6f} s" in r.stderr


def bag1_with_camera_info(path: Path, frames, K, D, model: str) -> None:
    """A ROS 1 bag (rosbags' writer) of mono8 images and a sensor_msgs/CameraInfo (K, D, model) each."""
    from rosbags.rosbag1 import Writer as Bag1Writer

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    h, w = frames[0].image.shape
    with Bag1Writer(path) as bag:
        image = bag.add_connection("/cam/image_raw", "sensor_msgs/msg/Image", typestore=store)
        info = bag.add_connection("/cam/camera_info", "sensor_msgs/msg/CameraInfo", typestore=store)
        for f in frames:
            t = EPOCH + f.t
            stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t - int(t)) * 1e9))
            header = T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="cam")
            ns = int(t) * 10**9 + round((t - int(t)) * 1e9)
            msg = T["sensor_msgs/msg/Image"](
                header=header,
                height=h,
                width=w,
                encoding="mono8",
                is_bigendian=0,
                step=w,
                data=f.image.ravel(),
            )
            bag.write(image, ns, store.serialize_ros1(msg, "sensor_msgs/msg/Image"))
            roi = T["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            )
            P = np.hstack([np.asarray(K, dtype=float).reshape(3, 3), np.zeros((3, 1))]).ravel()
            cam = T["sensor_msgs/msg/CameraInfo"](
                header=header,
                height=h,
                width=w,
                distortion_model=model,
                D=np.asarray(D, dtype=float),
                K=np.asarray(K, dtype=float),
                R=np.eye(3).ravel(),
                P=P,
                binning_x=0,
                binning_y=0,
                roi=roi,
            )
            bag.write(info, ns, store.serialize_ros1(cam, "sensor_msgs/msg/CameraInfo"))


@pytest.mark.slow
def test_intrinsics_from_the_recordings_camera_info(plate, tmp_path):
    """A ROS 1 bag of rosbags' writer with images and a sensor_msgs/CameraInfo: `--camera
    topic:/cam/camera_info`, and no --camera at all (saying so), track as the camera file does."""

    from tests.sequences import CAM
    from vservo_cli.io.camera_file import write_camera

    frames, truth = plate
    bag1_with_camera_info(
        tmp_path / "rec.bag", frames, CAM.K.ravel(), np.array(CAM.opencv_dist()[:5]), "plumb_bob"
    )
    write_camera(CAM, tmp_path / "cam.yaml")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    outputs = {}
    for name, camera in (
        ("file", ["--camera", tmp_path / "cam.yaml"]),
        ("topic", ["--camera", "topic:/cam/camera_info"]),
        ("none", []),
    ):
        r = run_vservo(
            "track",
            tmp_path / "rec.bag",
            "--target",
            "mire2",
            *camera,
            "--init",
            init,
            "--out",
            tmp_path / f"{name}.csv",
        )
        assert r.returncode == 0, r.stderr
        outputs[name] = (tmp_path / f"{name}.csv").read_text()
        if name == "none":
            assert "camera: the recording's /cam/camera_info" in r.stderr
    assert outputs["file"] == outputs["topic"] == outputs["none"]


@pytest.mark.slow
def test_synth_stamps_at_an_epoch_and_offers_qos(tmp_path):
    """`vservo synth` stamps its messages from --start-time (not 0, which ROS 1 players drop), and
    each MCAP channel says the QoS it was offered with, as `ros2 bag record` does."""
    import yaml
    from mcap.reader import make_reader

    r = run_vservo("synth", "paper-table2-trans", "--out", tmp_path, "--start-time", "1723456789.5")
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "recording.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        first = next(reader.iter_messages())[2]
    assert first.log_time == 1723456789_500000000
    for channel in summary.channels.values():
        qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == 1 and qos[0]["durability"] == 2
    with open(tmp_path / "truth_poses.csv") as f:
        assert float(next(csv.DictReader(f))["t"]) == 1723456789.5


@pytest.mark.slow
def test_visp_xml_with_several_cameras(tmp_path):
    """A ViSP XML of two cameras (as vpXmlParserCamera writes when cameras are added to a file):
    refused without a name, listing them; each picked by --camera-name gives its own pose."""
    from tests.helpers import TRACKS

    xml = """<?xml version="1.0"?>
<root>
  <camera><name>left</name><image_width>384</image_width><image_height>288</image_height>
    <model><type>perspectiveProjWithoutDistortion</type><px>820</px><py>820</py><u0>192</u0><v0>144</v0></model>
  </camera>
  <camera><name>right</name><image_width>384</image_width><image_height>288</image_height>
    <model><type>perspectiveProjWithoutDistortion</type><px>410</px><py>410</py><u0>192</u0><v0>144</v0></model>
  </camera>
</root>
"""
    (tmp_path / "cams.xml").write_text(xml)
    (tmp_path / "tracks.csv").write_bytes(
        TRACKS.replace(
            b"0,0.0,1,200,80,30,tracked\n",
            b"".join(
                b"0,0.0,%d,%s,30,tracked\n" % (d, uv)
                for d, uv in (
                    (1, b"242.4,248.1"),
                    (2, b"93.0,266.0"),
                    (3, b"85.3,178.8"),
                    (4, b"159.6,212.8"),
                )
            ),
        ).replace(b"0,0.0,0,100.5,80.25", b"0,0.0,0,215.4,166.8")
    )
    args = ["pose", tmp_path / "tracks.csv", "--target", "mire2", "--camera", tmp_path / "cams.xml"]
    refused = run_vservo(*args, "--out", tmp_path / "p.csv")
    assert (
        refused.returncode == 2 and "2 cameras (left, right): pick one with --camera-name" in refused.stderr
    )
    for name, px in (("left", 820), ("right", 410)):
        r = run_vservo(*args, "--camera-name", name, "--out", tmp_path / f"{name}.csv")
        assert r.returncode == 0, r.stderr
        alone = (
            "image_width: 384\nimage_height: 288\ncamera_matrix: {rows: 3, cols: 3, data: "
            f"[{px}, 0, 192, 0, {px}, 144, 0, 0, 1]}}\n"
        )
        (tmp_path / f"{name}.yaml").write_text(alone)
        r = run_vservo(*args[:-1], tmp_path / f"{name}.yaml", "--out", tmp_path / f"{name}-alone.csv")
        assert r.returncode == 0, r.stderr
        assert (tmp_path / f"{name}.csv").read_text() == (tmp_path / f"{name}-alone.csv").read_text()
    assert (tmp_path / "left.csv").read_text() != (tmp_path / "right.csv").read_text()


def test_yuv422_images_decode_as_rosbags_image_does(plate):
    """yuv422 (UYVY) and yuv422_yuy2 (YUYV), as usb_cam publishes them: the luma, equal to
    rosbags-image's conversion to mono8."""
    from rosbags.image import message_to_cvimage

    from vservo_cli.io.recording import decode_image_message

    frames, _ = plate
    grey = frames[0].image
    T = get_typestore(Stores.ROS2_HUMBLE).types
    h, w = grey.shape
    chroma = np.full_like(grey, 128)
    for encoding, order in (("yuv422", (chroma, grey)), ("yuv422_yuy2", (grey, chroma))):
        packed = np.stack(order, axis=-1).reshape(h, w * 2)  # U Y V Y … or Y U Y V …
        msg = T["sensor_msgs/msg/Image"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="c"
            ),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=2 * w,
            data=packed.ravel(),
        )
        ours = decode_image_message(msg, "sensor_msgs/msg/Image")
        np.testing.assert_array_equal(ours, grey)
        theirs = message_to_cvimage(msg, "mono8")
        assert np.abs(theirs.astype(int) - grey).max() <= 1


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["RawImage", "CompressedImage"])
def test_foxglove_sdk_images(plate, tmp_path, kind):
    """An MCAP written by the Foxglove SDK (foxglove.RawImage or CompressedImage, protobuf): the
    same tracks as the image folder, the stamps the messages' timestamps."""
    import cv2
    import foxglove
    from foxglove.messages import CompressedImage, RawImage, Timestamp

    from tests.sequences import write_images

    frames, truth = plate
    writer = foxglove.open_mcap(tmp_path / "fox.mcap")
    for f in frames:
        t = EPOCH + f.t
        stamp = Timestamp(sec=int(t), nsec=round((t - int(t)) * 1e9))
        h, w = f.image.shape
        if kind == "RawImage":
            msg = RawImage(
                timestamp=stamp,
                frame_id="cam",
                width=w,
                height=h,
                encoding="mono8",
                step=w,
                data=f.image.tobytes(),
            )
        else:
            msg = CompressedImage(
                timestamp=stamp, frame_id="cam", format="png", data=cv2.imencode(".png", f.image)[1].tobytes()
            )
        foxglove.log(f"/camera/{kind}", msg, log_time=int(t) * 10**9 + round((t - int(t)) * 1e9))
    writer.close()
    r = track(tmp_path, tmp_path / "fox.mcap", truth)
    assert r.returncode == 0, r.stderr
    from_mcap = (tmp_path / "tracks.csv").read_text()
    times, worst = tracked(tmp_path, truth)
    assert times == pytest.approx([EPOCH + f.t for f in frames], abs=1e-6) and worst < 0.2
    r = track(tmp_path, write_images(tmp_path / "images", frames), truth)
    strip = lambda text: [line.split(",", 3)[3] for line in text.splitlines()]  # noqa: E731 - all but the time
    assert strip(from_mcap) == strip((tmp_path / "tracks.csv").read_text())


@pytest.mark.slow
def test_estimates_as_mcap_for_foxglove(tmp_path):
    """`vservo joints --mcap`: read back with mcap-ros2-support's decoder, /vservo/joint_states carries
    the URDF's joint names and joints.csv's values, /vservo/target_pose and /tf the poses.csv pose
    and the head's pt_M_c."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from vservo_cli.core.geometry import from_pose
    from vservo_cli.io.rig_file import read_rig

    robot = load_robot("rov-arm6")
    qs, heads = trajectory(robot, n=10, centre=np.array([0.3, -0.3, 1.2, 0.4, 0.8, 0.0]))
    write_run(tmp_path, robot, qs, heads)
    r = run_vservo(
        "joints",
        tmp_path / "poses.csv",
        "--robot",
        "rov-arm6",
        "--rig",
        tmp_path / "rig.yaml",
        "--pantilt",
        tmp_path / "pantilt.csv",
        "--q0",
        ",".join(map(str, qs[0])),
        "--out",
        tmp_path / "joints.csv",
        "--mcap",
        tmp_path / "est.mcap",
    )
    assert r.returncode == 0, r.stderr
    _, q = read_q(tmp_path / "joints.csv", 6)
    with open(tmp_path / "poses.csv") as f:
        poses = list(csv.DictReader(f))
    rig = read_rig(tmp_path / "rig.yaml")
    seen = {"/vservo/joint_states": 0, "/vservo/target_pose": 0, "/tf": 0, "/tf_static": 0}
    with open(tmp_path / "est.mcap", "rb") as f:
        for _, channel, message, msg in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            k = seen[channel.topic]
            seen[channel.topic] += 1
            assert message.log_time == int(poses[k]["stamp_ns"])
            if channel.topic == "/tf_static":
                continue
            if channel.topic == "/vservo/joint_states":
                assert list(msg.name) == robot.joint_names
                np.testing.assert_allclose(msg.position, q[k], atol=1e-12)
                continue
            expected = from_pose(
                np.array([float(poses[k][c]) for c in ("tx", "ty", "tz")]),
                np.array([float(poses[k][c]) for c in ("tux", "tuy", "tuz")]),
            )
            if channel.topic == "/vservo/target_pose":
                p = msg.pose.position
                np.testing.assert_allclose([p.x, p.y, p.z], expected[:3, 3], atol=1e-12)
            else:
                head, target = msg.transforms
                assert (head.header.frame_id, head.child_frame_id, target.child_frame_id) == (
                    "pantilt_base",
                    "camera",
                    "target",
                )
                tr = head.transform.translation
                np.testing.assert_allclose(
                    [tr.x, tr.y, tr.z], rig.pantilt.pt_M_c(*heads[k])[:3, 3], atol=1e-12
                )
                tr = target.transform.translation
                np.testing.assert_allclose([tr.x, tr.y, tr.z], expected[:3, 3], atol=1e-12)
    assert seen == {"/vservo/joint_states": 10, "/vservo/target_pose": 10, "/tf": 10, "/tf_static": 1}


def test_a_frame_without_a_head_reading_has_no_head_transform(tmp_path):
    """The head's JointState (rosbags' writer) misses frames 4 and 5: `vservo joints --mcap` gives
    them no-head, and their /tf (read back with mcap-ros2-support's decoder) holds camera → target
    alone, never a pantilt_base → camera at pan = tilt = 0 (Foxglove would show the camera jump)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    robot = load_robot("rov-arm6")
    qs, heads = trajectory(robot, n=10, centre=np.array([0.3, -0.3, 1.2, 0.4, 0.8, 0.0]))
    write_run(tmp_path, robot, qs, heads)
    stamps = shift_times(tmp_path / "poses.csv", EPOCH_NS, 30.0)
    kept = [k for k in range(10) if k not in (4, 5)]
    ros2_joint_states(tmp_path / "js", [stamps[k] for k in kept], ["pan", "tilt"], [heads[k] for k in kept])
    r = run_vservo(*joints_cmd(tmp_path, qs[0]), "--mcap", tmp_path / "est.mcap")
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "joints.csv") as f:
        assert [row["status"] == "no-head" for row in csv.DictReader(f)] == [k in (4, 5) for k in range(10)]
    with open(tmp_path / "est.mcap", "rb") as f:
        tf = [(m.log_time, [(t.header.frame_id, t.child_frame_id) for t in msg.transforms])
              for _, c, m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
              if c.topic == "/tf"]  # fmt: skip
    assert [t for t, _ in tf] == stamps
    for k, (_, pairs) in enumerate(tf):
        head = [("pantilt_base", "camera")] if k not in (4, 5) else []
        assert pairs == [*head, ("camera", "target")], (k, pairs)


def ros2_images(path: Path, frames, stamps_ns: list[int], frame_id: str) -> Path:
    """A ROS 2 bag (rosbags' writer) of mono8 images with these header stamps and frame_id."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=store)
        for f, ns in zip(frames, stamps_ns, strict=True):
            h, width = f.image.shape
            msg = T["sensor_msgs/msg/Image"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id
                ),
                height=h, width=width, encoding="mono8", is_bigendian=0, step=width, data=f.image.ravel(),
            )  # fmt: skip
            w.write(c, ns + 3_000, store.serialize_cdr(msg, "sensor_msgs/msg/Image"))  # logged a little later
    return path


def decoded(path: Path) -> dict[str, list]:
    """An MCAP's messages by topic, (log_time, message) decoded by mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _, channel, message, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, msg))
    return out


@pytest.mark.slow
def test_exact_stamps_and_the_sources_frame_through_every_export(plate, tmp_path):
    """Images of a rosbags-written bag stamped 1723456789.123456789 s on (a float of seconds keeps
    only ~0.2 µs there) in frame camera_optical: tracks, poses and joints carry each image's stamp
    exactly in stamp_ns; `pose --mcap` and `joints --mcap` headers and log times equal the images'
    stamps to the nanosecond and name camera_optical; /tf_static carries pt_M_m from the head's base
    to the URDF's base link and e_M_o from its end effector; --camera-frame and --base-frame rename."""
    from tests.sequences import CAM
    from vservo_cli.io.camera_file import write_camera
    from vservo_cli.io.rig_file import read_rig

    frames, truth = plate
    stamps = [1723456789_123456789 + 33_333_333 * k for k in range(len(frames))]
    assert any(round((s / 1e9) * 1e9) != s for s in stamps)  # what float seconds lose
    bag = ros2_images(tmp_path / "bag", frames, stamps, "camera_optical")
    write_camera(CAM, tmp_path / "cam.yaml")
    (tmp_path / "init.csv").write_text(
        "dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids))
    )
    r = run_vservo("track", bag, "--target", "mire2", "--camera", tmp_path / "cam.yaml", "--init",
                   tmp_path / "init.csv", "--out", tmp_path / "tracks.csv")  # fmt: skip
    assert r.returncode == 0, r.stderr
    tracks = list(csv.DictReader((tmp_path / "tracks.csv").read_text().splitlines()))
    assert [int(row["stamp_ns"]) for row in tracks[::5]] == stamps
    r = run_vservo("pose", tmp_path / "tracks.csv", "--target", "mire2", "--camera", tmp_path / "cam.yaml",
                   "--out", tmp_path / "poses.csv", "--mcap", tmp_path / "poses.mcap")  # fmt: skip
    assert r.returncode == 0, r.stderr
    poses = list(csv.DictReader((tmp_path / "poses.csv").read_text().splitlines()))
    assert [int(row["stamp_ns"]) for row in poses] == stamps
    got = decoded(tmp_path / "poses.mcap")["/vservo/target_pose"]
    assert [t for t, _ in got] == stamps
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in got] == stamps
    assert {m.header.frame_id for _, m in got} == {"camera_optical"}

    rig = read_rig(Path(__file__).resolve().parents[2] / "calib" / "rig.yaml")
    for extra, camera, base in (((), "camera_optical", "pantilt_base"),
                                (("--camera-frame", "cam", "--base-frame", "ptu"), "cam", "ptu")):  # fmt: skip
        r = run_vservo("joints", tmp_path / "poses.csv", "--robot", "gantry6", "--rig",
                       Path(__file__).resolve().parents[2] / "calib" / "rig.yaml", "--out", tmp_path / "joints.csv",
                       "--mcap", tmp_path / "joints.mcap", *extra)  # fmt: skip
        assert r.returncode in (0, 1), r.stderr  # the plate's poses need not be the arm's
        joints = list(csv.DictReader((tmp_path / "joints.csv").read_text().splitlines()))
        assert [int(row["stamp_ns"]) for row in joints] == stamps
        out = decoded(tmp_path / "joints.mcap")
        assert [t for t, _ in out["/tf"]] == stamps and [t for t, _ in out["/vservo/target_pose"]] == stamps
        for _, m in out["/tf"]:
            (head, target) = m.transforms
            assert (head.header.frame_id, head.child_frame_id, target.header.frame_id, target.child_frame_id) == (
                base, camera, camera, "target")
            assert head.header.stamp.sec * 10**9 + head.header.stamp.nanosec in stamps
        [(t, static)] = out["/tf_static"]
        arm_base, on_arm = static.transforms
        assert t == stamps[0]
        assert (arm_base.header.frame_id, arm_base.child_frame_id) == (base, "base_link")
        assert (on_arm.header.frame_id, on_arm.child_frame_id) == ("flange", "target_on_arm")
        tr = arm_base.transform.translation
        np.testing.assert_allclose([tr.x, tr.y, tr.z], rig.pt_M_m[:3, 3], atol=1e-12)
        tr = on_arm.transform.translation
        np.testing.assert_allclose([tr.x, tr.y, tr.z], rig.e_M_o[:3, 3], atol=1e-12)


@pytest.mark.slow
def test_track_overlays_as_mcap(plate, tmp_path):
    """`vservo track --mcap`: one bgr8 overlay a frame, read back with mcap-ros2-support's decoder,
    pixel for pixel the PNG of --overlay."""
    import cv2
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from tests.sequences import CAM, write_images
    from vservo_cli.io.camera_file import write_camera

    frames, truth = plate
    write_camera(CAM, tmp_path / "cam.yaml")
    (tmp_path / "init.csv").write_text(
        "dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids))
    )
    r = run_vservo(
        "track",
        write_images(tmp_path / "images", frames),
        "--target",
        "mire2",
        "--camera",
        tmp_path / "cam.yaml",
        "--init",
        tmp_path / "init.csv",
        "--out",
        tmp_path / "t.csv",
        "--overlay",
        tmp_path / "png",
        "--mcap",
        tmp_path / "overlay.mcap",
    )
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "overlay.mcap", "rb") as f:
        images = [m for *_, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert len(images) == len(frames) and {m.encoding for m in images} == {"bgr8"}
    png = cv2.imread(str(tmp_path / "png" / "frame_000003.png"))
    np.testing.assert_array_equal(np.frombuffer(images[3].data, np.uint8).reshape(png.shape), png)


@pytest.mark.slow
def test_replay_as_mcap(tmp_path):
    """`vservo replay --mcap`: each iteration's estimated and true joints and head angles, read back
    with mcap-ros2-support's decoder, equal timeseries.csv's, stamped from the epoch synth's
    recordings start at (2024-01-01), not from 0."""
    from vservo_cli.experiment.synth import START_TIME

    r = run_vservo("replay", "paper-table2-trans", "--out", tmp_path / "run", "--mcap", tmp_path / "run.mcap")
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "run" / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    got = decoded(tmp_path / "run.mcap")
    columns = {"/vservo/joint_states": "qhat", "/truth/joint_states": "q"}
    for topic, prefix in columns.items():
        expected = [[float(row[f"{prefix}{i}"]) for i in range(6)] for row in rows]
        np.testing.assert_allclose([list(m.position) for _, m in got[topic]], expected, atol=1e-12)
    head = got["/vservo/pantilt"]
    np.testing.assert_allclose([list(m.position) for _, m in head], [[float(r["pan"]), float(r["tilt"])] for r in rows])
    assert [t for t, _ in head] == [1704067200 * 10**9 + round(float(r["t"]) * 1e9) for r in rows]
    assert START_TIME == 1704067200.0 and head[0][1].header.stamp.sec == 1704067200 + round(float(rows[0]["t"]))


@pytest.mark.slow
def test_ros2_bags_in_humbles_metadata_version(tmp_path):
    """`vservo synth --format ros2` writes metadata version 5 (Humble's `ros2 bag` reads 5; rosbags
    writes 9): none of the later keys, and rosbags' reader gets every message back; `--ros2-version 9`
    keeps rosbags' own."""
    import yaml
    from rosbags.highlevel import AnyReader

    r = run_vservo("synth", "paper-table2-trans", "--format", "ros2", "--out", tmp_path / "five")
    assert r.returncode == 0, r.stderr
    info = yaml.safe_load((tmp_path / "five" / "recording" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert info["version"] == 5 and not {"ros_distro", "custom_data"} & set(info)
    assert all("type_description_hash" not in t["topic_metadata"] for t in info["topics_with_message_count"])
    with AnyReader([tmp_path / "five" / "recording"]) as reader:
        assert sum(1 for _ in reader.messages()) == info["message_count"] > 0
    from vservo_cli.io.recording import RecordingWriter

    with RecordingWriter(tmp_path / "nine", "ros2", ros2_version=9) as w:
        w.add_joint_state("/js", 10**9, ["pan", "tilt"], [0.0, 0.0])
    assert (
        yaml.safe_load((tmp_path / "nine" / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
            "version"
        ]
        == 9
    )


@pytest.mark.slow
def test_calibrate_rig_from_a_recorded_arm(tmp_path):
    """The instrumented arm's joints of a calibration run from a ROS 2 bag's JointState (rosbags'
    writer), named as in the URDF and in another order, with a gripper joint besides: the rig that
    made the poses comes back within 1e-6, as from the CSV."""
    import json

    from vservo_cli.io.rig_file import read_rig

    robot = load_robot("gantry6")
    rng = np.random.default_rng(4)
    qs = [rng.uniform(robot.lower * 0.6, robot.upper * 0.6) for _ in range(12)]
    heads = [(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)) for _ in range(12)]
    truth = write_run(tmp_path, robot, qs, heads)
    stamps = shift_times(tmp_path / "poses.csv", EPOCH_NS, 2.0)
    names = [*reversed(robot.joint_names), "gripper"]
    ros2_joint_states(tmp_path / "js", stamps, names, [[*reversed(q), 0.01] for q in qs])
    r = run_vservo(
        "calibrate",
        "rig",
        tmp_path / "poses.csv",
        "--joints",
        tmp_path / "js",
        "--robot",
        "gantry6",
        "--rig",
        tmp_path / "rig.yaml",
        "--pantilt",
        tmp_path / "pantilt.csv",
        "--out",
        tmp_path / "fitted.yaml",
    )
    assert r.returncode == 0, r.stderr
    assert "(the end effector flange)" in r.stderr
    assert json.loads((tmp_path / "fitted.meta.json").read_text())["parameters"]["ee_frame"] == "flange"
    fitted = read_rig(tmp_path / "fitted.yaml")
    np.testing.assert_allclose(fitted.pt_M_m, truth.pt_M_m, atol=1e-6)
    np.testing.assert_allclose(fitted.e_M_o, truth.e_M_o, atol=1e-6)


@pytest.mark.slow
def test_an_uncalibrated_camera_info_is_not_used_unasked(plate, tmp_path):
    """A recording whose CameraInfo is all zeros (an uncalibrated driver): without --camera the
    tracker stays model-free, saying why; asked for by topic, it is exit 2."""

    frames, truth = plate
    bag1_with_camera_info(tmp_path / "rec.bag", frames, np.zeros(9), np.zeros(0), "")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    args = ["track", tmp_path / "rec.bag", "--target", "mire2", "--init", init, "--out", tmp_path / "t.csv"]
    r = run_vservo(*args)
    assert r.returncode == 0, r.stderr
    assert "not using the recording's camera" in r.stderr and "the camera is not calibrated" in r.stderr
    asked = run_vservo(*args, "--camera", "topic:/cam/camera_info")
    assert asked.returncode == 2 and "the camera is not calibrated" in asked.stderr


def test_a_recording_is_opened_once_for_its_camera_topics_and_images(plate, tmp_path, monkeypatch):
    """`vservo track` on a bag with its CameraInfo, no --camera: the topics, the camera and the
    images all come from one opening of the bag (rosbags' reader opened once), and the tracks are
    those of the camera file."""
    from rosbags.highlevel import AnyReader

    from tests.sequences import CAM
    from vservo_cli.cli.track import track

    frames, truth = plate
    bag1_with_camera_info(tmp_path / "rec.bag", frames, CAM.K.ravel(), np.array(CAM.opencv_dist()[:5]), "plumb_bob")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(truth[0].centroids)))
    opened = []
    real_open = AnyReader.open
    monkeypatch.setattr(AnyReader, "open", lambda self: (opened.append(self.paths), real_open(self))[1])
    common = dict(camera_name=None, init=str(init), topic=None, first=0, last=None, poses=None, overlay=None,
                  mcap=None, json_out=False)  # fmt: skip
    track(str(tmp_path / "rec.bag"), target="mire2", camera=None, out=tmp_path / "tracks.csv", **common)
    assert len(opened) == 1
    rows = list(csv.DictReader((tmp_path / "tracks.csv").open()))
    assert len(rows) == 5 * len(frames) and {r["status"] for r in rows} == {"tracked"}


def test_a_fisheyes_camera_info_is_read_as_one(tmp_path):
    """A ROS 1 bag (rosbags' writer) whose CameraInfo says equidistant, with its four coefficients:
    the recording's camera is the fisheye, as a camera file saying so is; the same with vservo's own
    writer (what `synth` records), whose CameraInfo says equidistant too."""
    from types import SimpleNamespace

    from tests.core.test_fisheye import FISHEYE
    from vservo_cli.io.recording.reader import camera_info, open_recording
    from vservo_cli.io.recording.writer import RecordingWriter

    frames = [SimpleNamespace(t=0.1 * k, image=np.zeros((600, 800), np.uint8)) for k in range(2)]
    bag1_with_camera_info(tmp_path / "fisheye.bag", frames, FISHEYE.K.ravel(), np.array(FISHEYE.dist), "equidistant")
    assert camera_info(open_recording(tmp_path / "fisheye.bag")) == FISHEYE
    with RecordingWriter(tmp_path / "ours.mcap") as w:
        w.add_camera_info("/camera/camera_info", 10**11, FISHEYE)
    recording = open_recording(tmp_path / "ours.mcap")
    assert camera_info(recording) == FISHEYE
    msg = next(m for _, m in recording.messages("/camera/camera_info"))
    assert msg.distortion_model == "equidistant" and len(msg.d) == 4
