"""The bag storages, through rosbags' reader: a ROS 1 bag, and a ROS 2 bag (its folder, or the .db3
beside its metadata.yaml)."""

from collections.abc import Iterator
from pathlib import Path

from vservo_cli.core.errors import VservoError
from vservo_cli.io.recording.frames import Frame, Source
from vservo_cli.io.recording.messages import message_frame, ros2_name, until_damaged


class BagStorage:
    """A ROS 1 or ROS 2 bag held open: its topics, one topic's images and its messages."""

    def __init__(self, path: Path, kind: str):
        from rosbags.highlevel import AnyReader

        self.path, self.kind = path, kind
        try:
            self._reader = AnyReader([path.parent if path.suffix == ".db3" else path])
            self._reader.open()
        except Exception as e:  # rosbags raises its own errors for every kind of broken bag
            raise VservoError(f"{path}: cannot read the {kind} bag ({e}){_reindex_hint(e)}") from None
        self.topics = {c.topic: ros2_name(c.msgtype) for c in self._reader.connections}

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
        self._reader = None

    def messages(self, topic: str) -> Iterator[tuple[int, object]]:
        """(log time in ns, the message deserialised) of one topic, in the order written."""
        connections = [c for c in self._reader.connections if c.topic == topic]
        for con, t_ns, raw in until_damaged(self.path, self._reader.messages(connections=connections),
                                            f"{topic} message"):  # fmt: skip
            yield t_ns, self._reader.deserialize(raw, con.msgtype)

    def images(self, chosen: str, scale: float | None) -> Source:
        """Every frame of the image topic ``chosen``."""
        connections = [c for c in self._reader.connections if c.topic == chosen]
        reader, name = self._reader, f"{self.path} {chosen}"

        def frames() -> Iterator[Frame]:
            messages = until_damaged(self.path, reader.messages(connections=connections), "message")
            for k, (con, t_ns, raw) in enumerate(messages):
                decode = lambda con=con, raw=raw: reader.deserialize(raw, con.msgtype)  # noqa: E731
                yield message_frame(k, t_ns, decode, ros2_name(con.msgtype), f"{name} message {k}", scale, name)

        return Source(self.kind, frames(), sum(c.msgcount for c in connections), name)


def _reindex_hint(e: Exception) -> str:
    """A ROS 1 bag cut short has no index; rosbags reads only indexed bags."""
    return "; a bag cut short needs `rosbag reindex` first" if "index" in str(e).lower() else ""
