"""The MCAP storage: a bare MCAP file, with or without a summary (a recorder killed leaves none, and
may end in the middle of a record), ROS messages in CDR or ROS 1 encoding and Foxglove's images."""

import base64
import json
import struct
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.io.recording.frames import Frame, Source
from vservo_cli.io.recording.messages import FOXGLOVE_IMAGES, message_frame, ros2_name, until_damaged


@dataclass
class _McapIndex:
    """What an MCAP file holds: each topic's message type and encoding, its message count when the
    file has a summary (None without), and whether it has one (a file whose recorder was killed
    has none, and may end in the middle of a record)."""

    types: dict[str, str]
    encodings: dict[str, str]
    counts: dict[str, int] | None
    summary: bool


def _mcap_index(path: Path, stream) -> _McapIndex:
    from mcap.reader import make_reader

    try:
        summary = make_reader(stream).get_summary()
    except Exception:  # a file cut short: its end is not a summary section
        summary = None
    if summary is not None:
        types, encodings, counts = {}, {}, {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            types[ch.topic] = ros2_name(schema.name) if schema else "?"
            encodings[ch.topic] = ch.message_encoding
            if summary.statistics:
                counts[ch.topic] = counts.get(ch.topic, 0) + summary.statistics.channel_message_counts.get(
                    cid, 0
                )
        return _McapIndex(types, encodings, counts if summary.statistics else None, True)
    types, encodings = {}, {}
    for schema, channel, _ in _mcap_stream(path, stream, None, warn=False):
        types.setdefault(channel.topic, ros2_name(schema.name) if schema else "?")
        encodings.setdefault(channel.topic, channel.message_encoding)
    return _McapIndex(types, encodings, None, False)


def _mcap_stream(path: Path, stream, topic: str | None, warn: bool = True):
    """(schema, channel, message) of every message (of ``topic``) in the order written, read from
    the start of the open ``stream`` without the summary; a file cut short is read as far as it
    goes, with a warning giving the last good time."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    last = None
    stream.seek(0)
    try:
        for schema, channel, message in NonSeekingReader(stream, validate_crcs=True).iter_messages(log_time_order=False):
            last = message.log_time
            if topic is None or channel.topic == topic:
                yield schema, channel, message
    except (McapError, struct.error, EOFError, ValueError) as e:
        if warn:
            when = "before its first message" if last is None else f"after t = {last * 1e-9:.6f} s"
            warnings.warn(
                f"{path}: the recording is cut short {when} ({type(e).__name__}); read as far as it goes",
                VservoWarning,
                stacklevel=2,
            )


def _mcap_records(path: Path, stream, index: _McapIndex, topic: str):
    """(schema, channel, message) of one topic of the open ``stream``: through the summary's index
    when the file has one, else read from the start (as far as it goes)."""
    if not index.summary:
        yield from _mcap_stream(path, stream, topic)
        return
    from mcap.reader import make_reader

    stream.seek(0)
    yield from make_reader(stream, validate_crcs=True).iter_messages(topics=[topic])  # damage is found, not read as pixels


def _foxglove_decoder(path: Path, encoding: str, schema):
    """bytes → a Foxglove message: protobuf from the schema the file carries, or JSON."""
    if encoding == "json":
        return lambda data: json.loads(data)
    try:
        from mcap_protobuf.decoder import DecoderFactory
    except ImportError:
        raise VservoError(
            f"{path}: Foxglove protobuf images need mcap-protobuf-support: pip install mcap-protobuf-support"
        ) from None
    return DecoderFactory().decoder_for("protobuf", schema)


@dataclass(frozen=True)
class _FoxgloveImage:
    """A foxglove.RawImage / CompressedImage under sensor_msgs' field names, for the decoder."""

    header: object
    data: bytes
    format: str = ""
    encoding: str = ""
    width: int = 0
    height: int = 0
    step: int = 0
    is_bigendian: bool = False

    @classmethod
    def of(cls, msg, msgtype: str) -> "_FoxgloveImage":
        get = msg.get if isinstance(msg, dict) else lambda k, d=None: getattr(msg, k, d)
        ts = get("timestamp") or {}
        tget = ts.get if isinstance(ts, dict) else lambda k, d=None: getattr(ts, k, d)
        stamp = SimpleNamespace(
            sec=int(tget("sec", tget("seconds", 0)) or 0), nanosec=int(tget("nsec", tget("nanos", 0)) or 0)
        )
        data = get("data") or b""
        if isinstance(data, str):  # JSON carries bytes as base64
            data = base64.b64decode(data)
        fields = (
            {"format": get("format") or ""}
            if msgtype.endswith("CompressedImage")
            else {
                "encoding": get("encoding") or "",
                "width": int(get("width") or 0),
                "height": int(get("height") or 0),
                "step": int(get("step") or 0),
            }
        )
        return cls(SimpleNamespace(stamp=stamp, frame_id=get("frame_id") or ""), bytes(data), **fields)


class McapStorage:
    """An MCAP file held open: its topics, one topic's images and its messages."""

    def __init__(self, path: Path, kind: str = "mcap"):
        self.path = path
        try:
            self._stream = open(path, "rb")  # noqa: SIM115 -- held until close()
            self._index = _mcap_index(path, self._stream)
        except Exception as e:
            self.close()
            raise VservoError(f"{path}: cannot read the MCAP file ({e})") from None
        self.topics = dict(self._index.types)

    def close(self) -> None:
        if getattr(self, "_stream", None) is not None:
            self._stream.close()
        self._stream = None

    def messages(self, topic: str) -> Iterator[tuple[int, object]]:
        """(log time in ns, the message deserialised) of one topic, in the order written."""
        from rosbags.typesys import Stores, get_typestore

        cdr = self._index.encodings[topic] == "cdr"
        store = get_typestore(Stores.ROS2_HUMBLE if cdr else Stores.ROS1_NOETIC)
        msgtype = self._index.types[topic]
        records = _mcap_records(self.path, self._stream, self._index, topic)
        for _, _, m in until_damaged(self.path, records, f"{topic} message"):
            yield m.log_time, store.deserialize_cdr(m.data, msgtype) if cdr else store.deserialize_ros1(m.data, msgtype)

    def images(self, chosen: str, scale: float | None) -> Source:
        """Every frame of the image topic ``chosen``."""
        from rosbags.typesys import Stores, get_typestore

        path, index, stream = self.path, self._index, self._stream
        encoding = index.encodings[chosen]
        msgtype = index.types[chosen]
        foxglove = msgtype in FOXGLOVE_IMAGES
        if foxglove and encoding not in ("protobuf", "json"):
            raise VservoError(f"{path}: topic {chosen} is {msgtype} encoded as {encoding}, not protobuf or JSON")
        if not foxglove and encoding not in ("cdr", "ros1"):
            raise VservoError(f"{path}: topic {chosen} is encoded as {encoding}, not ROS (cdr or ros1)")
        store = get_typestore(Stores.ROS2_HUMBLE if encoding == "cdr" else Stores.ROS1_NOETIC)
        decoders = {}

        def decode(data: bytes, schema):
            if foxglove:
                if "decoder" not in decoders:
                    decoders["decoder"] = _foxglove_decoder(path, encoding, schema)
                return _FoxgloveImage.of(decoders["decoder"](data), msgtype)
            if encoding == "cdr":
                return store.deserialize_cdr(data, msgtype)
            return store.deserialize_ros1(data, msgtype)

        def frames() -> Iterator[Frame]:
            records = until_damaged(path, _mcap_records(path, stream, index, chosen), "message")
            for k, (schema, _, message) in enumerate(records):
                yield message_frame(
                    k,
                    message.log_time,
                    lambda d=message.data, s=schema: decode(d, s),
                    msgtype.replace("foxglove.", "foxglove/"),
                    f"{path} {chosen} message {k}",
                    scale,
                    f"{path} {chosen}",
                )

        count = index.counts.get(chosen) if index.counts is not None else None
        return Source("mcap", frames(), count, f"{path} {chosen}")
