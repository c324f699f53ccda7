"""Image sources: a folder, a printf pattern, a glob, a video, a ROS 1 bag, a ROS 2 bag, an MCAP file.

Every source yields `Frame`s: the 0-based position in the source as read, the time in integer
nanoseconds (the message's header stamp in a recording, exactly; frame / fps otherwise), the image as
8-bit grey, or None with the reason when it cannot be decoded — the run goes on and the frame's dots
are lost — and the camera's frame_id when the message names one.
"""

import base64
import glob as globlib
import json
import re
import struct
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.captured import NativeStderr
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.core.stamps import Stamped
from vservo_cli.io.images import IMAGE_SUFFIXES, claimed_size, read_image, too_large_claim

VIDEO_SUFFIXES = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".m4v", ".ogv"}
FOXGLOVE_IMAGES = ("foxglove.RawImage", "foxglove.CompressedImage")  # Foxglove SDK's schemas (MCAP)
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", *FOXGLOVE_IMAGES)
DEFAULT_FPS = 25.0


@dataclass(frozen=True)
class Frame(Stamped):
    """One image of a source; ``image`` is None when it could not be decoded (``error`` says why)."""

    index: int
    stamp_ns: int
    image: np.ndarray | None
    name: str
    error: str | None = None
    frame_id: str = ""  # the message header's, in a recording


@dataclass
class Source:
    """An opened source: its kind, the frames it will give, and how many when that is known.
    Iterating it gives the frames, once: they are read as they come, from a file or a stream."""

    kind: str
    frames: Iterator[Frame]
    count: int | None
    description: str
    _read: bool = field(default=False, init=False, repr=False)

    def __iter__(self) -> Iterator[Frame]:
        if self._read:
            raise VservoError(f"{self.description}: its frames were read already; open the source again")
        self._read = True
        return self.frames


def open_source(
    source: str | Path,
    topic: str | None = None,
    first: int = 0,
    last: int | None = None,
    fps: float = DEFAULT_FPS,
) -> Source:
    """Open any supported source; a missing source, unknown format or missing topic is exit 2."""
    text = str(source)
    path = Path(text)
    if "%" in text:
        return _selected(_files_source("pattern", _pattern_files(text), text, fps), first, last)
    if any(c in text for c in "*?["):
        files = sorted(Path(p) for p in globlib.glob(text))
        if not files:
            raise VservoError(f"{text}: the glob matches no file")
        return _selected(_files_source("glob", files, text, fps), first, last)
    if not path.exists():
        raise VservoError(f"{text}: no such file or folder")
    suffix = path.suffix.lower()
    if _recording_kind(path) is not None:
        return _closing(Recording(path), topic, first, last)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise VservoError(f"{text}: folder holds neither images nor a ROS 2 bag (metadata.yaml)")
        return _selected(_files_source("folder", files, text, fps), first, last)
    if suffix == ".db3":
        raise VservoError(f"{text}: a .db3 needs the metadata.yaml of its ROS 2 bag beside it")
    if suffix in VIDEO_SUFFIXES:
        return _selected(_video_source(path, fps), first, last)
    if suffix in IMAGE_SUFFIXES:
        return _selected(_files_source("image", [path], text, fps), first, last)
    raise VservoError(
        f"{text}: unknown source format {suffix or '(no suffix)'} (a folder, a pattern such as image.%04d.pgm, "
        "a glob, a video, .bag, a ROS 2 bag folder or .db3, or .mcap)"
    )


def _selected(src: Source, first: int, last: int | None) -> Source:
    """Frames first..last (inclusive, 0-based positions in the source as read)."""
    if first < 0 or (last is not None and last < first):
        raise VservoError(f"--first {first} --last {last}: not a range of frames")

    def frames() -> Iterator[Frame]:
        for f in src.frames:
            if last is not None and f.index > last:
                return
            if f.index >= first:
                yield f

    count = None
    if src.count is not None:
        end = src.count - 1 if last is None else min(last, src.count - 1)
        count = max(end - first + 1, 0)
    return Source(src.kind, frames(), count, src.description)


def _pattern_files(pattern: str) -> list[Path]:
    """The files of a printf pattern, in the order of their numbers (gaps skipped)."""
    m = re.search(r"%0?(\d*)d", pattern)
    if m is None or pattern.replace("%%", "").count("%") != 1:
        raise VservoError(f"{pattern}: a pattern needs one %d field, such as image.%04d.pgm")
    head, tail = pattern[: m.start()], pattern[m.end() :]
    regex = re.compile(re.escape(Path(head).name) + r"(\d+)" + re.escape(tail) + "$")
    numbered = []
    for p in globlib.glob(globlib.escape(head) + "*" + globlib.escape(tail)):
        hit = regex.match(Path(p).name)
        if hit and pattern % int(hit.group(1)) == p:
            numbered.append((int(hit.group(1)), Path(p)))
    if not numbered:
        raise VservoError(f"{pattern}: the pattern matches no file")
    return [p for _, p in sorted(numbered)]


def _files_source(kind: str, files: list[Path], description: str, fps: float) -> Source:
    def frames() -> Iterator[Frame]:
        for k, p in enumerate(files):
            image, trouble = read_image(p)
            yield Frame(k, round(k * 1e9 / fps), image, str(p), trouble)

    return Source(kind, frames(), len(files), description)


def _video_source(path: Path, fps: float) -> Source:
    import cv2

    decoder = NativeStderr()
    with decoder:
        cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        decoder.close()
        raise VservoError(f"{path}: cannot open the video ({'; '.join(decoder.lines) or 'no decoder reads it'})")
    rate = cap.get(cv2.CAP_PROP_FPS) or fps
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None

    def frames() -> Iterator[Frame]:
        k = 0
        try:
            while True:
                with decoder:
                    ok, image = cap.read()
                if not ok:
                    return
                yield Frame(k, round(k * 1e9 / rate), cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), f"{path} frame {k}")
                k += 1
        finally:
            cap.release()
            decoder.close()
            if decoder.lines:
                warnings.warn(f"{path}: the video decoder said {len(decoder.lines)} times what went wrong, "
                              f"first: {decoder.lines[0]}", VservoWarning, stacklevel=2)  # fmt: skip

    return Source("video", frames(), count, str(path))


def decode_image_message(msg, msgtype: str, scale: float | None = None, source: str = "") -> np.ndarray:
    """8-bit grey pixels of a sensor_msgs/Image or CompressedImage (ValueError when undecodable). A
    16-bit image becomes 8 bits as cv_bridge does (÷256), or times ``scale`` (clipped to 0–255);
    one whose values all fit in 8 bits, so shifted black, warns once naming ``source`` (its topic)."""
    import cv2

    yuv422 = {  # ROS's names of the two byte orders
        "yuv422": cv2.COLOR_YUV2GRAY_UYVY,
        "uyvy": cv2.COLOR_YUV2GRAY_UYVY,
        "yuv422_yuy2": cv2.COLOR_YUV2GRAY_YUY2,
        "yuyv": cv2.COLOR_YUV2GRAY_YUY2,
    }

    if msgtype.endswith("CompressedImage"):
        data = bytes(msg.data)
        if (too_large := too_large_claim(claimed_size(data[:256]))) is not None:
            raise ValueError(too_large)
        try:
            image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        except cv2.error as e:
            raise ValueError(f"OpenCV refuses the {msg.format or 'compressed'} data ({e.err.strip()})") from None
        if image is None:
            raise ValueError(f"cannot decode the {msg.format or 'compressed'} data")
        return image
    enc = msg.encoding.lower()
    if enc in yuv422:  # two bytes a pixel, the luma every other byte (usb_cam, many UVC cameras)
        data = np.frombuffer(bytes(msg.data), np.uint8)
        if msg.step < 2 * msg.width or len(data) < msg.step * msg.height:
            raise ValueError(f"{len(data)} bytes do not hold a {msg.width}x{msg.height} {msg.encoding} image")
        rows = data[: msg.step * msg.height].reshape(msg.height, msg.step)[:, : 2 * msg.width]
        return cv2.cvtColor(np.ascontiguousarray(rows).reshape(msg.height, msg.width, 2), yuv422[enc])
    channels = {"mono8": 1, "8uc1": 1, "mono16": 1, "16uc1": 1, "rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4}
    if enc not in channels and not enc.startswith("bayer_"):
        raise ValueError(f"image encoding {msg.encoding!r} is not supported")
    wide = enc in ("mono16", "16uc1")
    dtype = np.dtype(">u2" if msg.is_bigendian else "<u2") if wide else np.dtype(np.uint8)
    n = channels.get(enc, 1)
    row = msg.width * n * dtype.itemsize
    data = np.frombuffer(bytes(msg.data), np.uint8)
    if msg.step < row or len(data) < msg.step * msg.height:
        raise ValueError(f"{len(data)} bytes do not hold a {msg.width}x{msg.height} {msg.encoding} image")
    rows = data[: msg.step * msg.height].reshape(msg.height, msg.step)[:, :row]
    pixels = np.ascontiguousarray(rows).view(dtype).reshape(msg.height, msg.width, n)
    if wide:
        values = pixels[:, :, 0]
        if scale is not None:
            return np.clip(values * scale, 0, 255).astype(np.uint8)
        if values.size and values.max() < 256:  # the same words for each frame of a topic: said once
            warnings.warn(f"{source}: 16-bit images whose values all fit in 8 bits ({msg.encoding}): read as "
                          "cv_bridge reads them (÷256) they are black; give --image-scale 1 to take their values as "
                          "they are", VservoWarning, stacklevel=2)  # fmt: skip
        return (values >> 8).astype(np.uint8)  # cv_bridge's mono16 → mono8 scaling
    if n == 1:
        if enc.startswith("bayer_"):
            code = {
                "rggb": cv2.COLOR_BayerBG2GRAY,
                "bggr": cv2.COLOR_BayerRG2GRAY,
                "gbrg": cv2.COLOR_BayerGR2GRAY,
                "grbg": cv2.COLOR_BayerGB2GRAY,
            }[enc[6:10]]
            return cv2.cvtColor(pixels[:, :, 0], code)
        return pixels[:, :, 0].copy()
    code = {
        "rgb8": cv2.COLOR_RGB2GRAY,
        "bgr8": cv2.COLOR_BGR2GRAY,
        "rgba8": cv2.COLOR_RGBA2GRAY,
        "bgra8": cv2.COLOR_BGRA2GRAY,
    }[enc]
    return cv2.cvtColor(pixels, code)


def _stamp_ns(msg, fallback_ns: int) -> int:
    """The header's stamp in nanoseconds, exactly (sec · 10⁹ + nanosec), or the log time without one."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return int(fallback_ns)


def _pick_topic(path: Path, topics: dict[str, str], wanted: str | None) -> str:
    """The image topic: the one asked for, or the only one; otherwise exit 2 listing them."""
    images = sorted(t for t, ty in topics.items() if ty in IMAGE_TYPES)
    if wanted is not None:
        if wanted not in topics:
            raise VservoError(f"{path}: no topic {wanted} (image topics: {', '.join(images) or 'none'})")
        if topics[wanted] not in IMAGE_TYPES:
            raise VservoError(f"{path}: topic {wanted} is {topics[wanted]}, not an image")
        return wanted
    if len(images) == 1:
        return images[0]
    if not images:
        raise VservoError(f"{path}: no sensor_msgs/Image or CompressedImage topic")
    raise VservoError(f"{path}: several image topics, pick one with --topic: {', '.join(images)}")


def _ros2_name(msgtype: str) -> str:
    """rosbags names ROS 1 types the ROS 2 way already; keep any other spelling comparable too."""
    return msgtype if "/msg/" in msgtype else msgtype.replace("/", "/msg/", 1)


def _until_damaged(path: Path, records: Iterator, what: str) -> Iterator:
    """The records of a recording as far as they can be read: a damaged chunk or index (a bit
    flipped, a compressed block broken) ends the stream with a warning naming where, and what was
    read before it is kept, as for a file cut short."""
    k = 0
    try:
        for k, record in enumerate(records, 1):  # noqa: B007 -- k counts what was read
            yield record
    except Exception as e:  # every reader (rosbags, mcap, zstd, lz4, sqlite) has its own errors
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        warnings.warn(f"{path}: damaged after {k} {what}{'s' * (k != 1)} ({reason}); what was read before it is kept",
                      VservoWarning, stacklevel=2)  # fmt: skip


def _message_frame(k: int, t_ns: int, decode, msgtype: str, name: str, scale: float | None = None,
                   topic: str = "") -> Frame:  # fmt: skip
    try:
        msg = decode()
        image = decode_image_message(msg, msgtype, scale, topic)
        if image.size == 0:
            raise ValueError(f"an empty {image.shape[1] if image.ndim > 1 else 0}x{image.shape[0]} image")
        frame_id = str(getattr(getattr(msg, "header", None), "frame_id", "") or "")
        return Frame(k, _stamp_ns(msg, t_ns), image, name, frame_id=frame_id)
    except Exception as e:  # a corrupt message is one lost frame, not a failed run
        return Frame(k, int(t_ns), None, name, f"cannot decode: {e}")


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
            types[ch.topic] = _ros2_name(schema.name) if schema else "?"
            encodings[ch.topic] = ch.message_encoding
            if summary.statistics:
                counts[ch.topic] = counts.get(ch.topic, 0) + summary.statistics.channel_message_counts.get(
                    cid, 0
                )
        return _McapIndex(types, encodings, counts if summary.statistics else None, True)
    types, encodings = {}, {}
    for schema, channel, _ in _mcap_stream(path, stream, None, warn=False):
        types.setdefault(channel.topic, _ros2_name(schema.name) if schema else "?")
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


class Recording:
    """One recording (a ROS 1 bag, a ROS 2 bag or an MCAP file), opened once: its topics, its images,
    its CameraInfo and its JointState messages, read from the one reader. Close it (or use it in a
    ``with``) when done; `open_source` closes its own once the frames are read."""

    def __init__(self, path: Path):
        from rosbags.highlevel import AnyReader

        self.path, self.kind = Path(path), _recording_kind(Path(path))
        self.image_scale: float | None = None  # 16-bit images: times this to 8 bits (None: cv_bridge's ÷256)
        self._reader = self._stream = None
        if self.kind == "mcap":
            try:
                self._stream = open(self.path, "rb")  # noqa: SIM115 -- held until close()
                self._index = _mcap_index(self.path, self._stream)
            except Exception as e:
                self.close()
                raise VservoError(f"{self.path}: cannot read the MCAP file ({e})") from None
            self.topics = dict(self._index.types)
            return
        try:
            self._reader = AnyReader([self.path.parent if self.path.suffix == ".db3" else self.path])
            self._reader.open()
        except Exception as e:  # rosbags raises its own errors for every kind of broken bag
            raise VservoError(f"{self.path}: cannot read the {self.kind} bag ({e}){_reindex_hint(e)}") from None
        self.topics = {c.topic: _ros2_name(c.msgtype) for c in self._reader.connections}

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
        if self._stream is not None:
            self._stream.close()
        self._reader = self._stream = None

    def images(self, topic: str | None = None, first: int = 0, last: int | None = None) -> Source:
        """The frames first..last of the image topic (the only one, or ``topic``)."""
        chosen = _pick_topic(self.path, self.topics, topic)
        if self.kind == "mcap":
            return _selected(self._mcap_images(chosen), first, last)
        connections = [c for c in self._reader.connections if c.topic == chosen]
        reader, name, scale = self._reader, f"{self.path} {chosen}", self.image_scale

        def frames() -> Iterator[Frame]:
            messages = _until_damaged(self.path, reader.messages(connections=connections), "message")
            for k, (con, t_ns, raw) in enumerate(messages):
                decode = lambda con=con, raw=raw: reader.deserialize(raw, con.msgtype)  # noqa: E731
                yield _message_frame(k, t_ns, decode, _ros2_name(con.msgtype), f"{name} message {k}", scale, name)

        return _selected(Source(self.kind, frames(), sum(c.msgcount for c in connections), name), first, last)

    def messages(self, topic: str) -> Iterator[tuple[int, object]]:
        """(log time in ns, the message deserialised) of one topic, in the order written."""
        if self.kind == "mcap":
            from rosbags.typesys import Stores, get_typestore

            cdr = self._index.encodings[topic] == "cdr"
            store = get_typestore(Stores.ROS2_HUMBLE if cdr else Stores.ROS1_NOETIC)
            msgtype = self._index.types[topic]
            records = _mcap_records(self.path, self._stream, self._index, topic)
            for _, _, m in _until_damaged(self.path, records, f"{topic} message"):
                yield m.log_time, store.deserialize_cdr(m.data, msgtype) if cdr else store.deserialize_ros1(m.data, msgtype)
            return
        connections = [c for c in self._reader.connections if c.topic == topic]
        for con, t_ns, raw in _until_damaged(self.path, self._reader.messages(connections=connections),
                                             f"{topic} message"):  # fmt: skip
            yield t_ns, self._reader.deserialize(raw, con.msgtype)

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

    def _mcap_images(self, chosen: str) -> Source:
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
            records = _until_damaged(path, _mcap_records(path, stream, index, chosen), "message")
            for k, (schema, _, message) in enumerate(records):
                yield _message_frame(
                    k,
                    message.log_time,
                    lambda d=message.data, s=schema: decode(d, s),
                    msgtype.replace("foxglove.", "foxglove/"),
                    f"{path} {chosen} message {k}",
                    self.image_scale,
                    f"{path} {chosen}",
                )

        count = index.counts.get(chosen) if index.counts is not None else None
        return Source("mcap", frames(), count, f"{path} {chosen}")


def _closing(recording: Recording, topic: str | None, first: int, last: int | None) -> Source:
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
    """(t, positions of ``names``) of every sensor_msgs/JointState message of a recording's topic.

    Without a topic the only JointState topic is read. Joints are found by name: a message without
    one of them is exit 2 naming the joints it has (never positions taken by their order, which
    would read an arm's joints as the head's).
    """
    path = Path(path)
    if not path.exists():
        raise VservoError(f"{path}: no such file or folder")
    with _open_recording(path) as rec:
        topic = rec.topic_of("sensor_msgs/msg/JointState", topic, "JointState", "pick one with --topic")
        return [(_stamp_ns(msg, t_ns) / 1e9, _joint_positions(path, topic, msg, names)) for t_ns, msg in rec.messages(topic)]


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


CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


def recording_topics(path: Path) -> dict[str, str] | None:
    """Topic → message type of a recording (ROS 1 bag, ROS 2 bag, MCAP); None for other sources."""
    if _recording_kind(Path(path)) is None:
        return None
    with _open_recording(Path(path)) as rec:
        return rec.topics


def read_camera_info(path: Path, topic: str | None = None):
    """The camera of a recording's first sensor_msgs/CameraInfo message (of ``topic``, or of the
    only CameraInfo topic): its K, distortion (plumb_bob or rational_polynomial) and image size."""
    path = Path(path)
    if _recording_kind(path) is None:
        raise VservoError(
            f"{path}: not a recording (a .bag, a ROS 2 bag or an .mcap) to take camera_info from"
        )
    with _open_recording(path) as rec:
        return camera_info(rec, topic)


def camera_info(rec: Recording, topic: str | None = None) -> Camera:
    """The camera of the recording's first CameraInfo message (of ``topic``, or of the only topic)."""
    path = rec.path
    topic = rec.topic_of(CAMERA_INFO, topic, "CameraInfo", "name one")
    msg = next((m for _, m in rec.messages(topic)), None)
    if msg is None:
        raise VservoError(f"{path}: {topic} has no message")
    K = np.asarray(getattr(msg, "k", getattr(msg, "K", None)), dtype=float).reshape(3, 3)
    d = np.asarray(getattr(msg, "d", getattr(msg, "D", [])), dtype=float)
    model = msg.distortion_model or "plumb_bob"
    if model not in ("plumb_bob", "rational_polynomial", ""):
        raise VservoError(f"{path}: {topic}: distortion model {model!r} is not supported")
    if K[0, 0] <= 0:
        raise VservoError(f"{path}: {topic}: the camera is not calibrated (K is zero)")
    dist = tuple(float(x) for x in d) if np.any(d) else ()
    try:
        return Camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], int(msg.width), int(msg.height), dist=dist)
    except VservoError as e:
        raise VservoError(f"{path}: {topic}: {e}") from None


def open_recording(path: Path) -> Recording | None:
    """The recording at ``path`` opened, or None when it names another kind of source."""
    path = Path(path)
    return Recording(path) if path.exists() and _recording_kind(path) is not None else None


def _open_recording(path: Path) -> Recording:
    """A recording opened for reading its topics, with rosbags' messages about a broken file said as
    a recording's (not a bag's: an MCAP and a bag alike)."""
    try:
        return Recording(path)
    except VservoError as e:
        raise VservoError(str(e).replace(f"cannot read the {_recording_kind(path)} bag", "cannot read the recording")) from None


def _recording_kind(path: Path) -> str | None:
    if path.is_dir() and (path / "metadata.yaml").exists():
        return "ros2"
    if path.suffix.lower() == ".db3" and (path.parent / "metadata.yaml").exists():
        return "ros2"
    return {".bag": "ros1", ".mcap": "mcap"}.get(path.suffix.lower())


def _reindex_hint(e: Exception) -> str:
    """A ROS 1 bag cut short has no index; rosbags reads only indexed bags."""
    return "; a bag cut short needs `rosbag reindex` first" if "index" in str(e).lower() else ""
