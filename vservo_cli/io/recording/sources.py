"""Any image source opened by its name: a folder, a printf pattern, a glob, a video, one image, a ROS 1
bag, a ROS 2 bag or an MCAP file."""

import fnmatch
import glob as globlib
import re
from pathlib import Path

from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import resolved
from vservo_cli.io.images import IMAGE_SUFFIXES
from vservo_cli.io.recording.files import VIDEO_SUFFIXES, files_source, pattern_files, video_source
from vservo_cli.io.recording.frames import DEFAULT_FPS, Source, selected
from vservo_cli.io.recording.reader import Recording, closing, recording_kind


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
        return selected(files_source("pattern", pattern_files(text), text, fps), first, last)
    if any(c in text for c in "*?["):
        files = sorted(Path(p) for p in globlib.glob(text))
        if not files:
            raise VservoError(f"{text}: the glob matches no file")
        return selected(files_source("glob", files, text, fps), first, last)
    if not path.exists():
        raise VservoError(f"{text}: no such file or folder")
    suffix = path.suffix.lower()
    if recording_kind(path) is not None:
        return closing(Recording(path), topic, first, last)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise VservoError(f"{text}: folder holds neither images nor a ROS 2 bag (metadata.yaml)")
        return selected(files_source("folder", files, text, fps), first, last)
    if suffix == ".db3":
        raise VservoError(f"{text}: a .db3 needs the metadata.yaml of its ROS 2 bag beside it")
    if suffix in VIDEO_SUFFIXES:
        return selected(video_source(path, fps), first, last)
    if suffix in IMAGE_SUFFIXES:
        return selected(files_source("image", [path], text, fps), first, last)
    raise VservoError(
        f"{text}: unknown source format {suffix or '(no suffix)'} (a folder, a pattern such as image.%04d.pgm, "
        "a glob, a video, .bag, a ROS 2 bag folder or .db3, or .mcap)"
    )


def reads_as_frame(source: str | Path, path: Path) -> bool:
    """Whether a file at ``path`` is, or once written would be read as, a frame of ``source``: an
    image of its folder, a name its printf pattern or its glob matches (a recording's or a video's
    frames are not files)."""
    text = str(source)
    where = resolved(Path(path))
    name = Path(text).name
    if "%" in text:
        m = re.search(r"%0?(\d*)d", name)
        return (m is not None and where.parent == resolved(Path(text).parent)
                and re.fullmatch(re.escape(name[: m.start()]) + r"\d+" + re.escape(name[m.end():]), where.name) is not None)  # fmt: skip
    if any(c in text for c in "*?["):
        return any(where == resolved(Path(p)) for p in globlib.glob(text)) or (
            where.parent == resolved(Path(text).parent) and fnmatch.fnmatchcase(where.name, name))  # fmt: skip
    folder = Path(text)
    return (folder.is_dir() and not (folder / "metadata.yaml").exists() and where.parent == resolved(folder)
            and where.suffix.lower() in IMAGE_SUFFIXES) or (folder.is_file() and where == resolved(folder))  # fmt: skip
