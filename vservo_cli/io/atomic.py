"""Atomic writes and the JSON sidecar every written table carries."""

import contextlib
import contextvars
import fcntl
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from vservo_cli.core.errors import FAILED, InterruptError, VservoError
from vservo_cli.core.files import check_output, read_text, resolved
from vservo_cli.core.interrupts import deferred
from vservo_cli.core.version import installed_version


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()  # what open() would give: mkstemp's 0600 is for secrets


_journals: list[list[Path]] = []  # what each open `all_or_nothing` block has made, innermost last


def made(path: Path) -> None:
    """Note a file or a folder just made, for the enclosing `all_or_nothing` to remove on failure."""
    if _journals:
        _journals[-1].append(Path(path))


def made_in(folder: Path) -> int:
    """How many files the enclosing `all_or_nothing` block has made in ``folder`` (noted and there)."""
    folder = Path(folder).resolve()
    return sum(p.parent.resolve() == folder and p.is_file() for p in (_journals[-1] if _journals else []))


def make_folder(folder: Path) -> None:
    """``folder`` and its missing parents made, each one noted (`made`)."""
    if folder.is_dir():
        return
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    folder.mkdir(parents=True, exist_ok=True)
    for p in reversed(missing):
        made(p)


@contextlib.contextmanager
def all_or_nothing():
    """A command's outputs written whole or not at all: when the block fails (an error, a full
    disk), every file and folder it made is removed again. An interrupt keeps them (what finished
    is kept and said), and so does a verdict on work that was written (exit 1: "no frame gave a
    pose"), and so does a reader that stopped reading what the command prints (`| head`): the
    outputs are not at fault. A file it replaced holds its new, complete content (each write is
    atomic)."""
    journal: list[Path] = []
    _journals.append(journal)
    try:
        yield
    except (InterruptError, BrokenPipeError):
        raise
    except VservoError as e:
        if e.exit_code != FAILED:
            _remove(journal)
        raise
    except Exception:
        _remove(journal)
        raise
    finally:
        _journals.pop()


def _remove(journal: list[Path]) -> None:
    for p in reversed(journal):
        with contextlib.suppress(OSError):
            p.rmdir() if p.is_dir() and not p.is_symlink() else p.unlink()


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename, so no half file is left,
    whatever stops it (an error, Ctrl-C): the temporary file is removed."""
    path = Path(path)
    check_output(path)
    blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise VservoError(f"{path}: cannot write, {blocking} is a file and not a folder")
    tmp, new = None, not path.exists()
    try:
        make_folder(path.parent)
        with deferred():  # a Ctrl-C inside mkstemp would leave its file made and unnamed here
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), FILE_MODE)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if new:  # noted first: a Ctrl-C between the two leaves no file made and unnoted
            made(path)
        os.replace(tmp, path)
        tmp = None
    except OSError as e:
        raise VservoError(f"{path}: cannot write ({e.strerror or e})") from e
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def write_text(path: Path, text: str) -> None:
    """UTF-8 text, written atomically."""
    write_bytes(path, text.encode("utf-8"))


def sha256(path: Path) -> str:
    """Hex digest of a file's content."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


_reproducible: contextvars.ContextVar[bool] = contextvars.ContextVar("reproducible", default=False)


@contextlib.contextmanager
def reproducible_sidecars():
    """Sidecars written in the block leave out the time and name the command `vservo ARGS` (not the
    path it was started from): the same work written twice gives the same files, as a folder kept
    under version control (the report) needs."""
    token = _reproducible.set(True)
    try:
        yield
    finally:
        _reproducible.reset(token)


def sidecar(path: Path) -> Path:
    """The ``<name>.meta.json`` beside ``path``: where `write_meta` writes."""
    path = Path(path)
    return path.with_name(path.stem + ".meta.json")


def read_calibration_meta(path: Path) -> Any:
    """The sidecar `vservo calibrate` wrote beside the file ``path``, as JSON; one line naming it
    where it cannot be read."""
    where = sidecar(path)
    try:
        return json.loads(read_text(where, "calibration sidecar"))
    except (OSError, ValueError, RecursionError) as e:
        reason = "nested too deeply" if isinstance(e, RecursionError) else e
        raise VservoError(f"{where}: cannot read the calibration's sidecar ({reason})") from None


def write_meta(path: Path, inputs: list[Path], parameters: dict[str, Any], **extra: Any) -> None:
    """The sidecar ``<name>.meta.json`` of a written file: version, command line, inputs and their
    sha256, parameters, time, and whatever the command adds."""
    path = Path(path)
    same = _reproducible.get()
    meta = {
        "vservo": installed_version(),
        "command": ["vservo", *sys.argv[1:]] if same else sys.argv,
        "inputs": {str(p): sha256(p) for p in inputs},
        "parameters": parameters,
        **({} if same else {"time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}),
        **extra,
    }
    write_text(sidecar(path), json.dumps(meta, indent=2, default=str) + "\n")


@contextlib.contextmanager
def locked(folder: Path):
    """``folder`` held by this process for the block: a second vservo on it is exit 2 at once, naming
    the holder's pid (an advisory lock, .NAME.lock beside the folder, gone with the block)."""
    where = resolved(Path(folder))  # "." has no name to lock by; its absolute path has
    if not where.name:
        raise VservoError(f"{folder}: the file system's root is no output folder; give one of its folders")
    lock = where.with_name(f".{where.name}.lock")
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, FILE_MODE)
    except OSError as e:
        raise VservoError(f"{folder}: cannot write there ({e.strerror or e})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise VservoError(f"{folder}: in use by another vservo (pid {holder}); wait for it, or give another --out") from None
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)
