"""Image and other messages of a recording, decoded: the pixels of a sensor_msgs/Image or
CompressedImage as 8-bit grey, their stamps, the image topic to read, and records read as far as a
damaged file lets them be."""

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.io.images import claimed_size, too_large_claim
from vservo_cli.io.recording.frames import Frame

FOXGLOVE_IMAGES = ("foxglove.RawImage", "foxglove.CompressedImage")  # Foxglove SDK's schemas (MCAP)
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", *FOXGLOVE_IMAGES)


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


def stamp_ns(msg, fallback_ns: int) -> int:
    """The header's stamp in nanoseconds, exactly (sec · 10⁹ + nanosec), or the log time without one."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return int(fallback_ns)


def pick_topic(path: Path, topics: dict[str, str], wanted: str | None) -> str:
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


def ros2_name(msgtype: str) -> str:
    """rosbags names ROS 1 types the ROS 2 way already; keep any other spelling comparable too."""
    return msgtype if "/msg/" in msgtype else msgtype.replace("/", "/msg/", 1)


def until_damaged(path: Path, records: Iterator, what: str) -> Iterator:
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


def message_frame(k: int, t_ns: int, decode, msgtype: str, name: str, scale: float | None = None,
                   topic: str = "") -> Frame:  # fmt: skip
    try:
        msg = decode()
        image = decode_image_message(msg, msgtype, scale, topic)
        if image.size == 0:
            raise ValueError(f"an empty {image.shape[1] if image.ndim > 1 else 0}x{image.shape[0]} image")
        frame_id = str(getattr(getattr(msg, "header", None), "frame_id", "") or "")
        return Frame(k, stamp_ns(msg, t_ns), image, name, frame_id=frame_id)
    except Exception as e:  # a corrupt message is one lost frame, not a failed run
        return Frame(k, int(t_ns), None, name, f"cannot decode: {e}")
