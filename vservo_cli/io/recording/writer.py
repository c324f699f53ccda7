"""Writing recordings: a bare MCAP file, a ROS 1 bag or a ROS 2 bag (sqlite3 or MCAP storage).

Messages are built with rosbags' type stores (ROS 2 Humble for CDR, Noetic for ROS 1) and written
with rosbags' writers or the mcap library, so that any ROS tool reads them back.
"""

import contextlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import check_output
from vservo_cli.core.geometry import thetau
from vservo_cli.core.names import BASE_FRAME, CAMERA_FRAME, TARGET_FRAME
from vservo_cli.io.atomic import FILE_MODE, made, make_folder, sidecar, write_text

FORMATS = ("mcap", "ros1", "ros2", "ros2-sqlite3")


# What `ros2 bag record` writes for a reliable, volatile publisher that keeps the last message:
# players (`ros2 bag play`, Foxglove) read it to publish each topic as it was offered
QOS_RELIABLE_VOLATILE = """- history: 1
  depth: 1
  reliability: 1
  durability: 2
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: 1
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false
"""


# /tf_static is latched: a player offers it transient-local, so a late subscriber still gets it
QOS_RELIABLE_LATCHED = QOS_RELIABLE_VOLATILE.replace("durability: 2", "durability: 1")

ROS2_VERSIONS = (5, 9)  # 5: as Humble's rosbag2 writes; 9: as Jazzy's and rosbags write


def _as_humble(metadata: Path) -> None:
    """A version-9 metadata.yaml (rosbags') rewritten as version 5, Humble's: no
    ros_distro, custom_data or type_description_hash, and each topic's offered QoS an empty text
    (the players' default; a QoS text here would no longer match the storage's own record of it)."""

    doc = yaml.safe_load(metadata.read_text())
    info = doc["rosbag2_bagfile_information"]
    info["version"] = 5
    for key in ("ros_distro", "custom_data"):
        info.pop(key, None)
    for topic in info["topics_with_message_count"]:
        meta = topic["topic_metadata"]
        meta.pop("type_description_hash", None)
        meta["offered_qos_profiles"] = ""
    write_text(metadata, yaml.safe_dump(doc, sort_keys=False))


class RecordingWriter:
    """Open with a path and a format; add messages with their time in seconds; close (or use ``with``)."""

    def __init__(self, path: Path, fmt: str = "mcap", ros2_version: int = 5):
        from rosbags.typesys import Stores, get_typestore

        if fmt not in FORMATS:
            raise VservoError(f"unknown recording format {fmt!r} (use one of {', '.join(FORMATS)})")
        if ros2_version not in ROS2_VERSIONS:
            raise VservoError(
                f"ROS 2 bag metadata version {ros2_version}: one of {', '.join(map(str, ROS2_VERSIONS))}"
            )
        self.path, self.fmt, self.ros2_version = Path(path), fmt, ros2_version
        self.store = get_typestore(Stores.ROS1_NOETIC if fmt == "ros1" else Stores.ROS2_HUMBLE)
        self._channels: dict[str, object] = {}
        if self.path.exists():
            raise VservoError(f"{self.path}: already exists; a recording is never overwritten")
        make_folder(self.path.parent)
        if fmt == "mcap":
            from mcap.writer import Writer

            self._stream = open(self.path, "wb")  # noqa: SIM115 - closed by close()
            self._writer = Writer(self._stream)
            self._writer.start(profile="ros2", library="vservo")
        elif fmt == "ros1":
            from rosbags.rosbag1 import Writer

            self._writer = Writer(self.path)
            self._writer.open()
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            plugin = StoragePlugin.SQLITE3 if fmt == "ros2-sqlite3" else StoragePlugin.MCAP
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
            self._writer.open()

    def __enter__(self) -> "RecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.fmt == "mcap":
            self._writer.finish()
            self._stream.close()
            return
        self._writer.close()
        if self.fmt.startswith("ros2") and self.ros2_version == 5:
            _as_humble(self.path / "metadata.yaml")

    def _write(self, topic: str, msgtype: str, ns: int, msg) -> None:
        if self.fmt == "mcap":
            if topic not in self._channels:
                schema = self._writer.register_schema(
                    msgtype, "ros2msg", self.store.generate_msgdef(msgtype, ros_version=2)[0].encode()
                )
                qos = QOS_RELIABLE_LATCHED if topic == "/tf_static" else QOS_RELIABLE_VOLATILE
                self._channels[topic] = self._writer.register_channel(
                    topic, "cdr", schema, metadata={"offered_qos_profiles": qos}
                )
            self._writer.add_message(
                self._channels[topic], ns, bytes(self.store.serialize_cdr(msg, msgtype)), ns
            )
            return
        if topic not in self._channels:
            self._channels[topic] = self._writer.add_connection(topic, msgtype, typestore=self.store)
        data = (
            self.store.serialize_ros1(msg, msgtype)
            if self.fmt == "ros1"
            else self.store.serialize_cdr(msg, msgtype)
        )
        self._writer.write(self._channels[topic], ns, bytes(data))

    def _header(self, ns: int, frame_id: str):
        types = self.store.types
        sec, nanosec = divmod(int(ns), 1_000_000_000)  # exact: a float's seconds lose the nanoseconds
        stamp = types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        if self.fmt == "ros1":
            return types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)
        return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def add_image(self, topic: str, ns: int, image: np.ndarray, frame_id: str = "camera") -> None:
        """A sensor_msgs/Image: mono8, or bgr8 for a colour image (H, W, 3)."""
        Image = self.store.types["sensor_msgs/msg/Image"]
        h, w = image.shape[:2]
        colour = image.ndim == 3
        msg = Image(
            header=self._header(ns, frame_id),
            height=h,
            width=w,
            encoding="bgr8" if colour else "mono8",
            is_bigendian=0,
            step=3 * w if colour else w,
            data=np.ascontiguousarray(image, dtype=np.uint8).ravel(),
        )
        self._write(topic, "sensor_msgs/msg/Image", ns, msg)

    def add_camera_info(self, topic: str, ns: int, cam: Camera, frame_id: str = "camera") -> None:
        """sensor_msgs/CameraInfo with the plumb_bob coefficients (ViSP's kud as k1), a fisheye's as
        equidistant."""
        types = self.store.types
        d = list(cam.opencv_dist())
        roi = types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        P = np.hstack([cam.K, np.zeros((3, 1))]).ravel()
        fields = {
            "header": self._header(ns, frame_id),
            "height": cam.height,
            "width": cam.width,
            "distortion_model": "equidistant" if cam.fisheye else "rational_polynomial" if len(d) == 8 else "plumb_bob",
            "binning_x": 0,
            "binning_y": 0,
            "roi": roi,
        }
        if self.fmt == "ros1":
            fields.update(D=np.array(d[:8]), K=cam.K.ravel(), R=np.eye(3).ravel(), P=P)
        else:
            fields.update(d=np.array(d[:8]), k=cam.K.ravel(), r=np.eye(3).ravel(), p=P)
        self._write(topic, "sensor_msgs/msg/CameraInfo", ns, types["sensor_msgs/msg/CameraInfo"](**fields))

    def add_joint_state(self, topic: str, ns: int, names: list[str], positions: np.ndarray) -> None:
        """sensor_msgs/JointState with positions only."""
        JointState = self.store.types["sensor_msgs/msg/JointState"]
        msg = JointState(
            header=self._header(ns, ""),
            name=list(names),
            position=np.asarray(positions, dtype=float),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        self._write(topic, "sensor_msgs/msg/JointState", ns, msg)

    def add_pose(self, topic: str, ns: int, a_M_b: np.ndarray, frame_id: str) -> None:
        """geometry_msgs/PoseStamped of a homogeneous matrix."""
        types = self.store.types
        q = _quaternion(a_M_b[:3, :3])
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=a_M_b[0, 3], y=a_M_b[1, 3], z=a_M_b[2, 3]),
            orientation=types["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        )
        msg = types["geometry_msgs/msg/PoseStamped"](header=self._header(ns, frame_id), pose=pose)
        self._write(topic, "geometry_msgs/msg/PoseStamped", ns, msg)

    def add_transforms(self, topic: str, ns: int, transforms: list[tuple[str, str, np.ndarray]]) -> None:
        """tf2_msgs/TFMessage: each (parent, child, parent_M_child) as a TransformStamped."""
        types = self.store.types
        stamped = []
        for parent, child, M in transforms:
            q = _quaternion(M[:3, :3])
            transform = types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](x=M[0, 3], y=M[1, 3], z=M[2, 3]),
                rotation=types["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            )
            stamped.append(
                types["geometry_msgs/msg/TransformStamped"](
                    header=self._header(ns, parent), child_frame_id=child, transform=transform
                )
            )
        self._write(topic, "tf2_msgs/msg/TFMessage", ns, types["tf2_msgs/msg/TFMessage"](transforms=stamped))


@contextlib.contextmanager
def mcap_output(path: Path):
    """A writer of an MCAP output: written beside and renamed into place whole when the block ends
    without error (replaced if it exists, like the tables); nothing is left otherwise."""
    path = Path(path)
    check_output(path)
    tmp, new = path.with_name(f".{path.name}.{os.getpid()}.tmp"), not path.exists()
    try:
        with RecordingWriter(tmp, "mcap") as writer:
            yield writer
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
        if new:
            made(path)
    except OSError as e:
        raise VservoError(f"{path}: cannot write ({e.strerror or e})") from e
    finally:
        tmp.unlink(missing_ok=True)


def write_mcap(path: Path, fill) -> None:
    """An MCAP output of what ``fill(writer)`` adds (see `mcap_output`)."""
    with mcap_output(path) as writer:
        fill(writer)


def _quaternion(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix, w ≥ 0."""
    tu = thetau(R)
    theta = float(np.linalg.norm(tu))
    if theta < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    xyz = np.sin(theta / 2) * tu / theta
    return np.append(xyz, np.cos(theta / 2))


@dataclass(frozen=True)
class TfFrames:
    """The frame names of an export's TF tree: the camera's, the pan/tilt head's base and the target's."""

    camera: str = CAMERA_FRAME
    base: str = BASE_FRAME
    target: str = TARGET_FRAME

    @property
    def target_on_arm(self) -> str:
        """Where the arm's estimated joints and e_M_o put the target (on ``target`` when all agree)."""
        return f"{self.target}_on_arm"


def recorded_frame(table: Path, asked: str | None) -> str:
    """The camera's frame name: the one asked for, else the source's frame_id kept in the table's
    sidecar (by `vservo track`, carried on by `vservo pose`), else ``camera``."""
    if asked:
        return asked
    try:
        meta = json.loads(sidecar(table).read_text())
        return str(meta["parameters"]["frame_id"] or TfFrames.camera)
    except (OSError, ValueError, KeyError, TypeError):  # no sidecar, or one from before frame_id
        return TfFrames.camera


def write_joints_mcap(
    path: Path, joint_names: list[str], links: tuple[str, str], rig, poses, heads, results, tf: TfFrames,
    locked: dict[str, float] | None = None,
) -> None:  # fmt: skip
    """`vservo joints`' estimates as ROS 2 messages, each at its image's stamp: the joints (the URDF's
    names), the target's pose, the tree base → camera → target on /tf, and on /tf_static the arm's
    base link in the head's base (pt_M_m) and the target on the end-effector link (e_M_o), so that
    the joints pose the URDF where it stands. ``links`` is (base link, end-effector link); ``heads``
    the head's (pan, tilt) per frame, None where it had no reading (no head transform then);
    ``locked`` the joints held, published at their values beside the solved ones so that a
    robot_state_publisher finds every joint of the chain."""
    base_link, ee_link = links
    held = locked or {}
    names = [*joint_names, *held]

    def fill(w):
        w.add_transforms("/tf_static", poses[0].stamp_ns, [(tf.base, base_link, rig.pt_M_m),
                                                           (ee_link, tf.target_on_arm, rig.e_M_o)])  # fmt: skip
        for p, head, r in zip(poses, heads, results, strict=True):
            tree = [] if head is None else [(tf.base, tf.camera, rig.pantilt.pt_M_c(*head))]  # no reading: no head
            if p.c_M_o is not None:
                w.add_pose("/vservo/target_pose", p.stamp_ns, p.c_M_o, tf.camera)
                tree.append((tf.camera, tf.target, p.c_M_o))
            if tree:
                w.add_transforms("/tf", p.stamp_ns, tree)
            if r.q is not None:
                w.add_joint_state("/vservo/joint_states", p.stamp_ns, names, [*r.q, *held.values()])

    write_mcap(path, fill)
