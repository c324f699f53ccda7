"""Where the built-in robots, targets and scenarios are, and how a name or a path finds one."""

from importlib.resources import files
from pathlib import Path

from vservo_cli.errors import VservoError


def builtin_dir(kind: str) -> Path:
    """The folder of built-in ``kind`` (robots, targets, scenarios): ``datasets/`` installed as
    vservo_cli.datasets, or beside the package in a source tree that is imported directly."""
    try:
        root = Path(str(files("vservo_cli.datasets")))
    except ModuleNotFoundError:
        root = Path(__file__).resolve().parent.parent / "datasets"
    return root / kind


def builtin_names(kind: str, suffix: str) -> list[str]:
    """Names of the built-ins of a kind, sorted."""
    folder = builtin_dir(kind)
    return sorted(p.name[: -len(suffix)] for p in folder.glob("*" + suffix)) if folder.is_dir() else []


def resolve(name_or_path: str | Path, kind: str, suffix: str) -> Path:
    """A path as given when it exists, else the built-in of that name; exit 2 naming both choices."""
    path = Path(name_or_path)
    if path.exists():
        return path
    builtin = builtin_dir(kind) / (str(name_or_path) + suffix)
    if builtin.exists():
        return builtin
    names = ", ".join(builtin_names(kind, suffix)) or "none"
    raise VservoError(f"{name_or_path}: no such file, nor a built-in {kind[:-1]} (built-in: {names})")
