"""The files vservo reads and writes are regular files (folders where a folder is asked for): a
device, a FIFO or a socket is refused by name before a read can hang on it or a write replace it,
and an input file of a kind that is small by nature is read only up to its size limit."""

import os
import stat
from pathlib import Path

from vservo_cli.core.errors import VservoError

MB = 1 << 20
LIMITS = {"camera file": MB, "rig file": MB, "target file": MB, "scenario": MB, "URDF": 16 * MB,
          "calibration sidecar": 16 * MB}  # fmt: skip

_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))  # fmt: skip


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def resolved(path: Path) -> Path:
    """The absolute path with its links followed; a symlink loop is exit 2 naming the path."""
    try:
        return Path(path).resolve()
    except (RuntimeError, OSError) as e:  # 3.11-3.12: RuntimeError("Symlink loop …"); 3.13: OSError(ELOOP)
        raise VservoError(f"{path}: a symlink loop, not a file") from e


def check_input(path: Path, what: str) -> os.stat_result:
    """The input's stat; FileNotFoundError for a missing one (its reader says which file it wanted),
    exit 2 for anything but a regular file, or a file over the limit of its kind (LIMITS)."""
    return check_stat(path, os.stat(path), what)


def read_bytes(path: Path, what: str) -> bytes:
    """An input file's bytes, checked as `check_input` does on the very file opened (opened without
    waiting, so that a FIFO is refused rather than waited on)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = check_stat(path, os.fstat(fd), what)
        with open(fd, "rb", closefd=False) as f:
            return f.read(st.st_size + 1)
    finally:
        os.close(fd)


def check_stat(path: Path, st: os.stat_result, what: str) -> os.stat_result:
    """``st``, the stat of ``path``, when it is a regular file within the limit of its kind; else exit 2."""
    if not stat.S_ISREG(st.st_mode):
        article = "an" if what[0] in "aeiou" else "a"
        raise VservoError(f"{path}: {_kind(st.st_mode)}, not a file; {article} {what} is read from a regular file")
    limit = LIMITS.get(what)
    if limit is not None and st.st_size > limit:
        raise VservoError(f"{path}: {st.st_size} bytes; a {what} is at most {limit // MB} MB")
    return st


def read_text(path: Path, what: str) -> str:
    """The UTF-8 text of an input file, checked as `check_input` does."""
    check_input(path, what)
    with open(path, encoding="utf-8") as f:
        return f.read()


def check_output(path: Path, folder: bool = False) -> None:
    """An output (a file, or a ``folder``) may replace a regular file (fill a folder), never a device,
    a FIFO or a socket: exit 2 before any work."""
    try:
        st = os.stat(path)
    except OSError:
        return  # not there yet: it will be made
    if folder and not stat.S_ISDIR(st.st_mode):
        raise VservoError(f"{path}: {_kind(st.st_mode) if not stat.S_ISREG(st.st_mode) else 'a file'}, not a folder")
    if not folder and not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        raise VservoError(f"{path}: cannot write, it is {_kind(st.st_mode)}; vservo writes only regular files")
    if not folder and stat.S_ISDIR(st.st_mode):
        raise VservoError(f"{path}: cannot write, it is a folder, not a file")
