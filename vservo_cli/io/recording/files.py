"""Sources of plain files: a folder of images, a printf pattern, a glob, one image, a video."""

import glob as globlib
import re
import warnings
from collections.abc import Iterator
from pathlib import Path

from vservo_cli.core.captured import NativeStderr
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.io.images import read_image
from vservo_cli.io.recording.frames import Frame, Source

VIDEO_SUFFIXES = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".m4v", ".ogv"}


def pattern_files(pattern: str) -> list[Path]:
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


def files_source(kind: str, files: list[Path], description: str, fps: float) -> Source:
    def frames() -> Iterator[Frame]:
        for k, p in enumerate(files):
            image, trouble = read_image(p)
            yield Frame(k, round(k * 1e9 / fps), image, str(p), trouble)

    return Source(kind, frames(), len(files), description)


def video_source(path: Path, fps: float) -> Source:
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
