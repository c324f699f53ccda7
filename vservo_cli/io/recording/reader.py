"""One recording (a ROS 1 bag, a ROS 2 bag or an MCAP file) opened once, whatever its storage: each
storage is a reader of its own behind one protocol, chosen by the file's kind, as rosbags' storage
plugins are; above them, the image topic to read, the head's joint states and the camera_info."""

import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.io.camera_file import FISHEYE_MODELS, ros_distortion_trouble
from vservo_cli.io.recording.bag import BagStorage
from vservo_cli.io.recording.frames import Frame, Source, selected
from vservo_cli.io.recording.mcap import McapStorage
from vservo_cli.io.recording.messages import pick_topic, stamp_ns

CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


class Storage(Protocol):
    """What a recording's storage gives: its topics (topic → message type, ROS 2 spelling), every frame
    of an image topic, the messages of any topic, and its release."""

    topics: dict[str, str]

    def images(self, chosen: str, scale: float | None) -> Source: ...

    def messages(self, topic: str) -> Iterator[tuple[int, object]]: ...

    def close(self) -> None: ...


STORAGES: dict[str, type] = {"ros1": BagStorage, "ros2": BagStorage, "mcap": McapStorage}


class Recording:
    """One recording, opened once: its topics, its images, its CameraInfo and its JointState
    messages, read from the one reader of its storage. Close it (or use it in a ``with``) when done;
    `open_source` closes its own once the frames are read."""

    def __init__(self, path: Path):
        self.path, self.kind = Path(path), recording_kind(Path(path))
        self.image_scale: float | None = None  # 16-bit images: times this to 8 bits (None: cv_bridge's ÷256)
        self._storage: Storage | None = STORAGES[self.kind](self.path, self.kind)
        self.topics = self._storage.topics

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._storage is not None:
            self._storage.close()
        self._storage = None

    def images(self, topic: str | None = None, first: int = 0, last: int | None = None) -> Source:
        """The frames first..last of the image topic (the only one, or ``topic``)."""
        chosen = pick_topic(self.path, self.topics, topic)
        return selected(self._storage.images(chosen, self.image_scale), first, last)

    def messages(self, topic: str) -> Iterator[tuple[int, object]]:
        """(log time in ns, the message deserialised) of one topic, in the order written."""
        return self._storage.messages(topic)

    def topic_of(self, msgtype: str, topic: str | None, what: str, hint: str) -> str:
        """The topic of ``msgtype`` asked for, or the only one: exit 2 naming those there are."""
        have = sorted(t for t, ty in self.topics.items() if ty == msgtype)
        if topic is None:
            if len(have) != 1:
                raise VservoError(f"{self.path}: {len(have)} {what} topics, {hint}: {', '.join(have) or 'none'}")
            return have[0]
        if topic not in have:
            raise VservoError(f"{self.path}: no {what} topic {topic} ({what} topics: {', '.join(have) or 'none'})")
        return topic


def closing(recording: Recording, topic: str | None, first: int, last: int | None) -> Source:
    """The recording's images as a source that closes the recording once its frames are read."""
    try:
        src = recording.images(topic, first, last)
    except VservoError:
        recording.close()
        raise

    def frames() -> Iterator[Frame]:
        try:
            yield from src.frames
        finally:
            recording.close()

    return Source(src.kind, frames(), src.count, src.description)


def read_joint_states(path: Path, topic: str | None, names: tuple[str, ...] = ("pan", "tilt")):
    """(stamp in integer ns, positions of ``names``) of every sensor_msgs/JointState message of a
    recording's topic that has those joints.

    Without a topic the only JointState topic is read. Joints are found by name, never positions
    taken by their order (which would read an arm's joints as the head's). A message without them
    is another publisher's on the same topic, as a robot's arm and its head each publish their own
    (counted in one warning); when no message has them, exit 2 naming the joints the first one has.
    """
    path = Path(path)
    if not path.exists():
        raise VservoError(f"{path}: no such file or folder")
    with _open_recording(path) as rec:
        topic = rec.topic_of("sensor_msgs/msg/JointState", topic, "JointState", "pick one with --topic")
        messages = [(stamp_ns(msg, t_ns), msg) for t_ns, msg in rec.messages(topic)]
    kept = [(t, msg) for t, msg in messages if set(names) <= set(msg.name)]
    if messages and not kept:
        _joint_positions(path, topic, messages[0][1], names)  # raises, naming the joints it has
    if len(kept) < len(messages):
        warnings.warn(f"{path}: {len(messages) - len(kept)} of {len(messages)} messages of {topic} lack "
                      f"{', '.join(names)} (another publisher's): skipped", VservoWarning, stacklevel=2)  # fmt: skip
    return [(t, _joint_positions(path, topic, msg, names)) for t, msg in kept]


def _joint_positions(path: Path, topic: str, msg, names: tuple[str, ...]) -> np.ndarray:
    have = list(msg.name)
    missing = [n for n in names if n not in have]
    if missing:
        raise VservoError(
            f"{path}: {topic} has no joint {missing[0]!r} (it has {', '.join(have) or 'none'}); "
            "name them with --pan-joint / --tilt-joint"
        )
    idx = [have.index(n) for n in names]
    if max(idx) >= len(msg.position):
        raise VservoError(f"{path}: {topic} message names {len(have)} joints but has {len(msg.position)} positions")
    return np.array([msg.position[i] for i in idx])


def camera_info(rec: Recording, topic: str | None = None) -> Camera:
    """The camera of the recording's first CameraInfo message (of ``topic``, or of the only topic)."""
    path = rec.path
    topic = rec.topic_of(CAMERA_INFO, topic, "CameraInfo", "name one")
    msg = next((m for _, m in rec.messages(topic)), None)
    if msg is None:
        raise VservoError(f"{path}: {topic} has no message")
    K = np.asarray(getattr(msg, "k", getattr(msg, "K", None)), dtype=float).reshape(3, 3)
    d = np.asarray(getattr(msg, "d", getattr(msg, "D", [])), dtype=float)
    trouble = ros_distortion_trouble(msg.distortion_model or "plumb_bob", d)
    if trouble:
        raise VservoError(f"{path}: {topic}: {trouble}")
    if K[0, 0] <= 0:
        raise VservoError(f"{path}: {topic}: the camera is not calibrated (K is zero)")
    fisheye = msg.distortion_model in FISHEYE_MODELS
    dist = tuple(float(x) for x in d) if np.any(d) or fisheye else ()
    try:
        return Camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], int(msg.width), int(msg.height), dist=dist, fisheye=fisheye)
    except VservoError as e:
        raise VservoError(f"{path}: {topic}: {e}") from None


def open_recording(path: Path) -> Recording | None:
    """The recording at ``path`` opened, or None when it names another kind of source."""
    path = Path(path)
    return Recording(path) if path.exists() and recording_kind(path) is not None else None


def _open_recording(path: Path) -> Recording:
    """A recording opened for reading its topics, with rosbags' messages about a broken file said as
    a recording's (not a bag's: an MCAP and a bag alike)."""
    try:
        return Recording(path)
    except VservoError as e:
        raise VservoError(str(e).replace(f"cannot read the {recording_kind(path)} bag", "cannot read the recording")) from None


def recording_kind(path: Path) -> str | None:
    if path.is_dir() and (path / "metadata.yaml").exists():
        return "ros2"
    if path.suffix.lower() == ".db3" and (path.parent / "metadata.yaml").exists():
        return "ros2"
    return {".bag": "ros1", ".mcap": "mcap"}.get(path.suffix.lower())
