"""Result tables: CSV with a header row, written atomically with a ``.meta.json`` sidecar."""

import csv
import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.core.files import check_input
from vservo_cli.core.geometry import from_pose
from vservo_cli.core.names import DOT_STATUSES, LOST, MEASURED, OK, POSE_STATUSES
from vservo_cli.core.stamps import Stamped
from vservo_cli.io.atomic import write_bytes, write_meta
from vservo_cli.io.columns import FLOAT, INT, TEXT, csv_bytes, read_typed

TRACK_COLUMNS = ("frame", "t", "stamp_ns", "dot", "u", "v", "area", "status")
POSE_VALUES = ("tx", "ty", "tz", "tux", "tuy", "tuz")
POSE_COLUMNS = ("frame", "t", "stamp_ns", *POSE_VALUES, "n_points", "rms_px", "status")
STD_COLUMNS = tuple(f"std_{k}" for k in POSE_VALUES)  # σ of each pose value, where a table has them
STAMP = "stamp_ns"  # the source's stamp, exact; a table without it (older vservo) has t alone


def _required(columns: Sequence[str]) -> tuple[str, ...]:
    return tuple(c for c in columns if c != STAMP)


def write_csv(
    path: Path, columns: Sequence[str], rows: Iterable[Sequence[Any]], inputs: list[Path], parameters: dict
) -> None:
    """Write the table of rows and its sidecar; None and NaN become empty cells."""
    rows = list(rows)
    cells = list(zip(*rows, strict=True)) if rows else [()] * len(columns)
    write_columns(path, columns, cells, inputs, parameters)


def write_columns(path: Path, names: Sequence[str], columns: Sequence[Any], inputs: list[Path], parameters: dict) -> None:
    """Write the table of columns (NumPy arrays or sequences, one a name) and its sidecar."""
    write_bytes(path, csv_bytes(names, columns))
    write_meta(path, inputs, parameters)


def _header(path: Path, required: Sequence[str]) -> list[str]:
    """A CSV's column names; a missing file or column is exit 2 naming it."""
    path = Path(path)
    try:
        check_input(path, "table")
        with open(path, newline="", encoding="utf-8") as f:
            names = next(csv.reader(f), [])
    except FileNotFoundError:
        raise VservoError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise VservoError(f"{path}: cannot read table ({e})") from None
    missing = [c for c in required if c not in names]
    if missing:
        raise VservoError(f"{path}: missing column {missing[0]!r} (needs {', '.join(required)})")
    return names


def read_csv(path: Path, required: Sequence[str]) -> list[dict[str, str]]:
    """Rows of a CSV as dicts, cell by cell; a missing file or column is exit 2 naming it."""
    path = Path(path)
    _header(path, required)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise VservoError(f"{path}: cannot read table ({e})") from None


def stamp_ns(row: dict[str, str], t: float, path: Path, line: int) -> int:
    """The row's stamp_ns, or t in nanoseconds in a table without it."""
    if (row.get(STAMP) or "").strip() == "":
        if not math.isfinite(t):
            raise VservoError(f"{path}:{line}: t = {t} is not a finite time")
        return round(t * 1e9)
    return number(row, STAMP, path, line, int)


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
class TrackFrame(Stamped):
    """One frame of tracks.csv: its dots, their pixels and statuses."""

    frame: int
    stamp_ns: int
    dots: np.ndarray
    uv: np.ndarray
    status: tuple[str, ...]


@dataclass(frozen=True)
class Tracks:
    """tracks.csv by columns: the frames in file order, frame k's dots in rows starts[k]:starts[k+1]."""

    frame: np.ndarray
    stamp_ns: np.ndarray
    starts: np.ndarray
    dot: np.ndarray
    uv: np.ndarray
    status: list[str]

    def __len__(self) -> int:
        return len(self.frame)

    def frames(self) -> list[TrackFrame]:
        """The table as a frame each."""
        bounds = self.starts.tolist()
        return [
            TrackFrame(int(f), int(ns), self.dot[a:b], self.uv[a:b], tuple(self.status[a:b]))
            for f, ns, a, b in zip(self.frame.tolist(), self.stamp_ns.tolist(), bounds[:-1], bounds[1:], strict=True)
        ]

    @classmethod
    def of(cls, frames: list[TrackFrame]) -> "Tracks":
        """The frames as one table."""
        starts = np.r_[0, np.cumsum([len(f.dots) for f in frames])].astype(np.int64)
        return cls(
            np.array([f.frame for f in frames], dtype=np.int64), np.array([f.stamp_ns for f in frames], dtype=np.int64),
            starts, np.concatenate([f.dots for f in frames]).astype(int) if frames else np.zeros(0, dtype=int),
            np.concatenate([f.uv for f in frames]).reshape(-1, 2) if frames else np.zeros((0, 2)),
            [s for f in frames for s in f.status],
        )  # fmt: skip


def read_tracks(path: Path) -> list[TrackFrame]:
    """tracks.csv grouped by frame, in file order (`read_track_table`, a frame each)."""
    return read_track_table(path).frames()


def read_track_table(path: Path) -> Tracks:
    """tracks.csv by columns.

    Refused (exit 2 naming the line): a status that is not a dot's, a frame whose rows are not
    together or that comes after a later one, a dot twice in a frame. A dot without finite u, v is
    dropped from its frame (its status becomes ``lost``) with a warning naming the line.
    """
    names = _header(path, _required(TRACK_COLUMNS))
    fast = _tracks_of_columns(path, STAMP in names)
    return fast if fast is not None else Tracks.of(_tracks_by_row(path))


def _stamps(cols: dict, with_stamp: bool) -> np.ndarray | None:
    """stamp_ns, or t in nanoseconds in a table without it; None where t is not a finite time."""
    t = cols["t"]
    if not np.all(np.isfinite(t)) or np.any(np.abs(t) >= 9e9):
        return None
    return cols[STAMP] if with_stamp else np.rint(t * 1e9).astype(np.int64)


def _tracks_of_columns(path: Path, with_stamp: bool) -> Tracks | None:
    """`read_track_table` by columns, for a table that passes every check; None otherwise (the row
    reader then names the first fault, or warns)."""
    types = {"frame": INT, "t": FLOAT, "dot": INT, "u": FLOAT, "v": FLOAT, "status": TEXT}
    cols = read_typed(path, types | ({STAMP: INT} if with_stamp else {}))
    if cols is None or (ns := _stamps(cols, with_stamp)) is None:
        return None
    f, dot, status = cols["frame"], cols["dot"], cols["status"]
    uv = np.column_stack([cols["u"], cols["v"]])
    if not set(status) <= set(DOT_STATUSES):
        return None
    measured = np.fromiter((s in MEASURED for s in status), dtype=bool, count=len(status))
    starts, group = _groups(f)
    if starts is None or np.any(measured & ~np.all(np.isfinite(uv), axis=1)) or (len(f) and f[0] < 0):
        return None
    if np.any(np.diff(cols["t"][starts]) < 0):
        return None  # t before the previous frame's
    order = np.lexsort((dot, group))
    if np.any((np.diff(group[order]) == 0) & (np.diff(dot[order]) == 0)):
        return None  # a dot twice in a frame
    if np.any(ns != ns[starts][group]) or np.any(np.diff(ns[starts]) < 0):
        return None  # two times in a frame, or a frame before the previous one
    return Tracks(f[starts], ns[starts], np.r_[starts, len(f)].astype(np.int64), dot, uv, status)


def _groups(frame: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
    """Where each frame's rows start, and each row's frame index; None when frames are not each
    together, once, in increasing order."""
    starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]]) if len(frame) else np.zeros(0, dtype=int)
    group = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, len(frame)]))
    return (starts if np.all(np.diff(frame[starts]) > 0) else None), group


def _tracks_by_row(path: Path) -> list[TrackFrame]:
    """`read_tracks` cell by cell: the reference, and the reader that names a fault."""
    rows = read_csv(path, _required(TRACK_COLUMNS))
    frames: dict[int, list] = {}
    last, previous, previous_t = None, -math.inf, -math.inf
    for line, row in enumerate(rows, start=2):
        f = number(row, "frame", path, line, int)
        if f != last:
            _check_next_frame(path, line, f, last, frames)
            last = f
        dot, u, v = (
            number(row, "dot", path, line, int),
            number(row, "u", path, line),
            number(row, "v", path, line),
        )
        status = _known(row, "status", DOT_STATUSES, path, line)
        if any(d == dot for _, d, *_ in frames[f]):
            raise VservoError(f"{path}:{line}: dot {dot} of frame {f} a second time")
        if status in MEASURED and not (math.isfinite(u) and math.isfinite(v)):
            warnings.warn(
                f"{path}:{line}: dot {dot} of frame {f} has no finite u, v; dropped",
                VservoWarning,
                stacklevel=2,
            )
            status = LOST
        t = number(row, "t", path, line)
        if not math.isfinite(t):
            raise VservoError(f"{path}:{line}: t = {t} is not a finite time")
        ns = stamp_ns(row, t, path, line)
        if frames[f] and ns != frames[f][0][0]:
            raise VservoError(f"{path}:{line}: frame {f} has two times, {frames[f][0][0] / 1e9} and {ns / 1e9}")
        if not frames[f]:
            if ns < previous:
                raise VservoError(f"{path}:{line}: frame {f} at t = {t} comes before the previous frame ({previous / 1e9})")
            _check_time(t, previous_t, path, line)
            previous, previous_t = ns, t
        frames[f].append((ns, dot, u, v, status))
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


def _check_next_frame(path: Path, line: int, frame: int, last: int | None, seen) -> None:
    """A new frame's number must be new, not negative, and larger than the last one's."""
    _check_frame(frame, path, line)
    if frame in seen:
        raise VservoError(f"{path}:{line}: frame {frame} a second time (its rows must be together, once)")
    if last is not None and frame < last:
        raise VservoError(f"{path}:{line}: frame {frame} after frame {last}: frames out of order")
    seen[frame] = []


def _check_frame(frame: int, path: Path, line: int) -> None:
    if frame < 0:
        raise VservoError(f"{path}:{line}: frame {frame}: frames count from 0")


def _check_time(t: float, previous: float, path: Path, line: int) -> None:
    """A frame's t is not before the previous frame's (t and stamp_ns tell the same stamp)."""
    if t < previous:
        raise VservoError(f"{path}:{line}: t = {t} comes before the previous frame's ({previous})")


def _known(row: dict[str, str], key: str, allowed: Sequence[str], path: Path, line: int) -> str:
    value = (row.get(key) or "").strip()
    if value not in allowed:
        raise VservoError(f"{path}:{line}: column {key!r} holds {value!r}, not one of {', '.join(allowed)}")
    return value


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
class PoseRow(Stamped):
    """One frame of poses.csv: cc_M_oc (None without a pose) and σ of (t, θu) when the table has them."""

    frame: int
    stamp_ns: int
    c_M_o: np.ndarray | None
    std: np.ndarray | None


def read_poses(path: Path) -> list[PoseRow]:
    """poses.csv; a frame twice or out of order, or a status that is not a pose's, is exit 2 naming
    the line."""
    names = _header(path, _required(POSE_COLUMNS))
    fast = _poses_of_columns(path, STAMP in names, all(k in names for k in STD_COLUMNS))
    return fast if fast is not None else _poses_by_row(path)


def _poses_of_columns(path: Path, with_stamp: bool, with_std: bool) -> list[PoseRow] | None:
    """`read_poses` by columns, for a table that passes every check; None otherwise."""
    floats = (*POSE_VALUES, *(STD_COLUMNS if with_std else ()))
    types = {"frame": INT, "t": FLOAT, "status": TEXT} | dict.fromkeys(floats, FLOAT)
    cols = read_typed(path, types | ({STAMP: INT} if with_stamp else {}))
    if cols is None or (ns := _stamps(cols, with_stamp)) is None:
        return None
    frame, status = cols["frame"], cols["status"]
    if not set(status) <= set(POSE_STATUSES) or np.any(np.diff(frame) <= 0) or (len(frame) and frame[0] < 0):
        return None
    if np.any(np.diff(cols["t"]) < 0):
        return None  # t before the previous frame's
    values = np.column_stack([cols[k] for k in POSE_VALUES])
    ok = np.array(status, dtype=object) == OK
    if np.any(ok & ~np.all(np.isfinite(values), axis=1)):
        return None  # the row reader warns of each
    std = np.column_stack([cols[k] for k in STD_COLUMNS]) if with_std else None
    has_std = np.all(np.isfinite(std), axis=1) if with_std else np.zeros(len(frame), dtype=bool)
    return [
        PoseRow(
            int(frame[k]), int(ns[k]), from_pose(values[k, :3], values[k, 3:]) if ok[k] else None,
            std[k] if has_std[k] else None,
        )
        for k in range(len(frame))
    ]  # fmt: skip


def _poses_by_row(path: Path) -> list[PoseRow]:
    """`read_poses` cell by cell: the reference, and the reader that names a fault."""
    rows = read_csv(path, _required(POSE_COLUMNS))
    out = []
    seen: dict[int, list] = {}
    previous_t = -math.inf
    for line, row in enumerate(rows, start=2):
        frame, t = number(row, "frame", path, line, int), number(row, "t", path, line)
        _check_next_frame(path, line, frame, out[-1].frame if out else None, seen)
        _check_time(t, previous_t, path, line)
        previous_t = t if math.isfinite(t) else previous_t
        values = [number(row, k, path, line) for k in POSE_VALUES]
        ok = _known(row, "status", POSE_STATUSES, path, line) == OK
        if ok and not np.all(np.isfinite(values)):
            warnings.warn(f"{path}:{line}: frame {frame} is ok but its pose is not finite; read as no pose",
                          VservoWarning, stacklevel=2)  # fmt: skip
            ok = False
        std = (
            np.array([number(row, k, path, line) for k in STD_COLUMNS])
            if all(k in row for k in STD_COLUMNS)
            else None
        )
        if std is not None and not np.all(np.isfinite(std)):
            std = None
        out.append(
            PoseRow(frame, stamp_ns(row, t, path, line), from_pose(np.array(values[:3]), np.array(values[3:])) if ok else None, std)
        )
    return out


ANGLE_LIMIT = 2 * math.pi  # a head angle beyond one turn is taken for degrees, and refused


def check_head_angles(pan: float, tilt: float, where: str) -> None:
    """Pan and tilt in radians, finite and within ±2π (90 is degrees, most likely)."""
    for name, a in (("pan", pan), ("tilt", tilt)):
        if not math.isfinite(a):
            raise VservoError(f"{where}: {name} is {a}, not an angle")
        if abs(a) > ANGLE_LIMIT:
            raise VservoError(f"{where}: {name} = {a:g} is beyond ±2π: radians are expected (degrees?)")


def read_pantilt(path: Path) -> dict[int, tuple[float, float]]:
    """The head's odometry: a CSV ``frame, pan, tilt`` (radians) → {frame: (pan, tilt)}; a frame
    twice, or an angle that is not one in radians, is exit 2 naming the line."""
    out = {}
    for k, r in enumerate(read_csv(path, ("frame", "pan", "tilt")), start=2):
        frame = number(r, "frame", path, k, int)
        _check_frame(frame, path, k)
        if frame in out:
            raise VservoError(f"{path}:{k}: frame {frame} a second time")
        out[frame] = (number(r, "pan", path, k), number(r, "tilt", path, k))
        check_head_angles(*out[frame], f"{path}:{k}")
    return out


def read_joint_table(path: Path, n: int) -> dict[int, np.ndarray]:
    """Known joint values per frame: a CSV ``frame, q0 … q{n-1}`` → {frame: q}; a frame twice is
    exit 2 naming the line."""
    columns = [f"q{i}" for i in range(n)]
    out = {}
    for k, r in enumerate(read_csv(path, ("frame", *columns)), start=2):
        frame = number(r, "frame", path, k, int)
        _check_frame(frame, path, k)
        if frame in out:
            raise VservoError(f"{path}:{k}: frame {frame} a second time")
        out[frame] = np.array([number(r, c, path, k) for c in columns])
    return out


def write_joints(out: Path, poses, results, n: int, inputs: list[Path], params: dict) -> None:
    """joints.csv: frame, t, stamp_ns, q0 … q{n-1}, branch, status, then σ of each joint when any frame
    has them."""
    with_std = any(r.std is not None for r in results)
    columns = ["frame", "t", STAMP, *[f"q{i}" for i in range(n)], "branch", "status"]
    columns += [f"std_q{i}" for i in range(n)] if with_std else []
    rows = []
    for p, r in zip(poses, results, strict=True):
        row = [p.frame, p.t, p.stamp_ns, *(r.q if r.q is not None else [None] * n), r.branch, r.status]
        if with_std:
            row += list(r.std) if r.std is not None else [None] * n
        rows.append(row)
    write_csv(out, columns, rows, inputs, params)
