"""Still images named on the command line, and the one reader of an image file."""

import re
from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import check_input, read_bytes

IMAGE_SUFFIXES = {".pgm", ".ppm", ".pbm", ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"}
MAX_SIDE, MAX_PIXELS = 1 << 16, 1 << 28  # what an image header may claim before a pixel is decoded
_PNM = re.compile(rb"P[1-6](?:\s|#[^\n]*\n)+(\d+)(?:\s|#[^\n]*\n)+(\d+)")


def expand(paths: list[Path]) -> list[Path]:
    """Files as given, folders as their image files in name order; a missing path is exit 2."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise VservoError(f"{p}: folder holds no image ({', '.join(sorted(IMAGE_SUFFIXES))})")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise VservoError(f"{p}: no such file or folder")
    for q in out:  # a FIFO or a device would hang the first read (the sidecar's hash comes before the images')
        check_input(q, "image")
    return out


def claimed_size(head: bytes) -> tuple[int, int] | None:
    """(width, height) that a PNG's or a PNM's header claims, from its first bytes; None for other
    formats (OpenCV's own pixel limit guards those)."""
    if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    m = _PNM.match(head)
    return (int(m[1]), int(m[2])) if m else None


def too_large_claim(size: tuple[int, int] | None) -> str | None:
    """Why a header's claimed size is refused, or None when it is within MAX_SIDE and MAX_PIXELS."""
    if size is None or (max(size) <= MAX_SIDE and size[0] * size[1] <= MAX_PIXELS):
        return None
    return f"its header claims {size[0]}x{size[1]} px, over {MAX_SIDE} a side or {MAX_PIXELS} in all"


def read_image(path: Path, color: bool = False) -> tuple[np.ndarray | None, str | None]:
    """The image as 8-bit grey (BGR with ``color``) and None, or None and why it cannot be read: a
    file that is not regular, a header claiming more than MAX_SIDE px a side or MAX_PIXELS in all, or bytes that do not
    decode. Nothing is allocated for a header's claim before it is checked."""
    import cv2

    try:
        data = read_bytes(path, "image")  # read once: its header checked, then decoded from memory
    except (OSError, VservoError) as e:
        return None, str(e)
    if (too_large := too_large_claim(claimed_size(data[:256]))) is not None:
        return None, too_large
    if not data:
        return None, "cannot decode the image"
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR if color else cv2.IMREAD_GRAYSCALE)
    except cv2.error as e:  # OpenCV's own limits (CV_IO_MAX_IMAGE_PIXELS) on other formats
        return None, f"OpenCV refuses it ({e.err.strip() or 'decoder error'})"
    return (image, None) if image is not None else (None, "cannot decode the image")
