"""Where the built-in robots, targets and scenarios are, and how a name or a path finds one."""

import functools
import os
import warnings
from importlib.resources import files
from pathlib import Path

from vservo_cli.core.errors import VservoError, VservoWarning


def builtin_dir(kind: str) -> Path:
    """The folder of built-in ``kind`` (robots, targets, scenarios): ``datasets/`` installed as
    vservo_cli.datasets, or beside the package in a source tree that is imported directly."""
    return _datasets() / kind


@functools.cache
def _datasets() -> Path:
    """Found once a process (every run of a sweep resolves its robots and targets)."""
    try:
        return Path(str(files("vservo_cli.datasets")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "datasets"


def builtin_names(kind: str, suffix: str) -> list[str]:
    """Names of the built-ins of a kind, sorted."""
    folder = builtin_dir(kind)
    return sorted(p.name[: -len(suffix)] for p in folder.glob("*" + suffix)) if folder.is_dir() else []


def resolve(name_or_path: str | Path, kind: str, suffix: str) -> Path:
    """A built-in when a name is meant (no folder separator, no extension), else the path.

    A bare name that is both a built-in and a file or folder here takes the built-in and says so;
    ``./NAME`` means the other. Neither is exit 2 naming both choices.
    """
    text = str(name_or_path)
    path = Path(text)
    builtin = builtin_dir(kind) / (text + suffix)
    if "/" not in text and os.sep not in text and not path.suffix and builtin.exists():
        if path.exists():
            warnings.warn(
                f"{text}: a built-in {kind[:-1]} and a {'folder' if path.is_dir() else 'file'} here; "
                f"took the built-in (write ./{text} for the other)",
                VservoWarning,
                stacklevel=2,
            )
        return builtin
    if path.exists():
        return path
    names = ", ".join(n for n in builtin_names(kind, suffix) if not n.startswith("_")) or "none"
    raise VservoError(f"{name_or_path}: no such file, nor a built-in {kind[:-1]} (built-in: {names})")
