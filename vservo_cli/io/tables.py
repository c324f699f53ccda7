"""Result tables: CSV with a header row, written atomically with a ``.meta.json`` sidecar."""

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vservo_cli.errors import VservoError
from vservo_cli.io.atomic import write_meta, write_text
from vservo_cli.names import OK

TRACK_COLUMNS = ("frame", "t", "dot", "u", "v", "area", "status")
POSE_COLUMNS = ("frame", "t", "tx", "ty", "tz", "tux", "tuy", "tuz", "n_points", "rms_px", "status")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        return "" if math.isnan(value) else f"{float(value):.12g}"
    return str(value)


def write_csv(
    path: Path, columns: Sequence[str], rows: Iterable[Sequence[Any]], inputs: list[Path], parameters: dict
) -> None:
    """Write the table and its sidecar; None and NaN become empty cells."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_cell(v) for v in row])
    write_text(path, buf.getvalue())
    write_meta(path, inputs, parameters)


def read_csv(path: Path, required: Sequence[str]) -> list[dict[str, str]]:
    """Rows of a CSV as dicts; a missing file or column is exit 2 naming it."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [c for c in required if c not in (reader.fieldnames or [])]
            if missing:
                raise VservoError(f"{path}: missing column {missing[0]!r} (needs {', '.join(required)})")
            return list(reader)
    except FileNotFoundError:
        raise VservoError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise VservoError(f"{path}: cannot read table ({e})") from None


def number(row: dict[str, str], key: str, path: Path, line: int, kind=float):
    """A cell as a number (empty: NaN for floats); anything else is exit 2 naming file, line and column."""
    text = (row.get(key) or "").strip()
    if text == "" and kind is float:
        return math.nan
    try:
        return kind(text)
    except ValueError:
        raise VservoError(f"{path}:{line}: column {key!r} holds {text!r}, not a number") from None


@dataclass(frozen=True)
class TrackFrame:
    """One frame of tracks.csv: its dots, their pixels and statuses."""

    frame: int
    t: float
    dots: np.ndarray
    uv: np.ndarray
    status: tuple[str, ...]


def read_tracks(path: Path) -> list[TrackFrame]:
    """tracks.csv grouped by frame, in file order."""
    rows = read_csv(path, TRACK_COLUMNS)
    frames: dict[int, list] = {}
    for line, row in enumerate(rows, start=2):
        f = number(row, "frame", path, line, int)
        frames.setdefault(f, []).append(
            (
                number(row, "t", path, line),
                number(row, "dot", path, line, int),
                number(row, "u", path, line),
                number(row, "v", path, line),
                row["status"].strip(),
            )
        )
    out = []
    for f, items in frames.items():
        out.append(
            TrackFrame(
                f,
                items[0][0],
                np.array([i[1] for i in items], dtype=int),
                np.array([[i[2], i[3]] for i in items], dtype=float).reshape(-1, 2),
                tuple(i[4] for i in items),
            )
        )
    return out


def read_init(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The first frame's clicks: a CSV ``dot, u, v`` → (ids, (N,2) pixels)."""
    rows = read_csv(path, ("dot", "u", "v"))
    ids = [number(r, "dot", path, k, int) for k, r in enumerate(rows, start=2)]
    uv = [[number(r, "u", path, k), number(r, "v", path, k)] for k, r in enumerate(rows, start=2)]
    if len(set(ids)) != len(ids):
        raise VservoError(f"{path}: a dot appears twice")
    if not np.all(np.isfinite(uv)):
        raise VservoError(f"{path}: every dot needs u and v")
    return np.array(ids, dtype=int), np.array(uv, dtype=float).reshape(-1, 2)


@dataclass(frozen=True)
class PoseRow:
    """One frame of poses.csv: cc_M_oc (None without a pose) and σ of (t, θu) when the table has them."""

    frame: int
    t: float
    c_M_o: np.ndarray | None
    std: np.ndarray | None


def read_poses(path: Path) -> list[PoseRow]:
    from vservo_cli.geometry import from_pose

    rows = read_csv(path, POSE_COLUMNS)
    out = []
    std_cols = ("std_tx", "std_ty", "std_tz", "std_tux", "std_tuy", "std_tuz")
    for line, row in enumerate(rows, start=2):
        frame, t = number(row, "frame", path, line, int), number(row, "t", path, line)
        values = [number(row, k, path, line) for k in POSE_COLUMNS[2:8]]
        ok = row["status"].strip() == OK and np.all(np.isfinite(values))
        std = (
            np.array([number(row, k, path, line) for k in std_cols])
            if all(k in row for k in std_cols)
            else None
        )
        if std is not None and not np.all(np.isfinite(std)):
            std = None
        out.append(
            PoseRow(frame, t, from_pose(np.array(values[:3]), np.array(values[3:])) if ok else None, std)
        )
    return out


def read_pantilt(path: Path) -> dict[int, tuple[float, float]]:
    """The head's odometry: a CSV ``frame, pan, tilt`` (radians) → {frame: (pan, tilt)}."""
    rows = read_csv(path, ("frame", "pan", "tilt"))
    return {
        number(r, "frame", path, k, int): (number(r, "pan", path, k), number(r, "tilt", path, k))
        for k, r in enumerate(rows, start=2)
    }


def read_joint_table(path: Path, n: int) -> dict[int, np.ndarray]:
    """Known joint values per frame: a CSV ``frame, q0 … q{n-1}`` → {frame: q}."""
    columns = [f"q{i}" for i in range(n)]
    return {
        number(r, "frame", path, k, int): np.array([number(r, c, path, k) for c in columns])
        for k, r in enumerate(read_csv(path, ("frame", *columns)), start=2)
    }
