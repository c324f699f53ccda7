"""Tables by columns (pyarrow's CSV) against the cell-by-cell reader they stand in for: the same frames
from every valid table, the same message from every faulty one, floats that read back bit for bit."""

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vservo_cli.core.errors import VservoError
from vservo_cli.io import tables
from vservo_cli.io.columns import FLOAT, TEXT, read_typed
from vservo_cli.io.tables import POSE_COLUMNS, STD_COLUMNS, TRACK_COLUMNS, write_csv

STATUSES = ("tracked", "predicted", "reacquired", "lost", "hidden")


def tracks_rows(rng: np.random.Generator, frames: int, epoch_ns: int = 1_723_456_789_123_456_789) -> list[list]:
    """Frames of five dots with every status, lost and hidden ones without u, v, some frames skipped."""
    rows, frame = [], 0
    for _ in range(frames):
        frame += int(rng.integers(1, 3))
        ns = epoch_ns + 33_333_333 * frame
        for dot in rng.permutation(5):
            status = STATUSES[int(rng.integers(0, 5))]
            u, v = (None, None) if status in ("lost", "hidden") else rng.uniform(0, 640, 2)
            rows.append([frame, ns / 1e9, ns, int(dot), u, v, float(rng.uniform(10, 400)), status])
    return rows


def same_tracks(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert (x.frame, x.stamp_ns, x.status) == (y.frame, y.stamp_ns, y.status)
        np.testing.assert_array_equal(x.dots, y.dots)
        np.testing.assert_array_equal(x.uv, y.uv)


@pytest.mark.parametrize("with_stamp", [True, False])
def test_tracks_by_columns_are_the_rows_reader_s(tmp_path, with_stamp):
    rows = tracks_rows(np.random.default_rng(3), 300)
    columns = list(TRACK_COLUMNS)
    if not with_stamp:  # an older vservo's table: the stamp from t
        columns.remove("stamp_ns")
        rows = [[r[0], r[1], *r[3:]] for r in rows]
    write_csv(tmp_path / "tracks.csv", columns, rows, [], {})
    table = tables._tracks_of_columns(tmp_path / "tracks.csv", with_stamp)
    assert table is not None and len(table) == 300
    fast = table.frames()
    same_tracks(tables.Tracks.of(fast).frames(), fast)
    same_tracks(fast, tables._tracks_by_row(tmp_path / "tracks.csv"))
    assert fast[0].stamp_ns == rows[0][2] if with_stamp else fast[0].stamp_ns == round(rows[0][1] * 1e9)


def test_poses_by_columns_are_the_rows_reader_s(tmp_path):
    rng = np.random.default_rng(4)
    rows = []
    for k in range(200):
        ok = rng.uniform() > 0.2
        pose = [*rng.normal(0, 0.1, 2), rng.uniform(0.5, 2), *rng.normal(0, 0.5, 3)] if ok else [None] * 6
        std = list(rng.uniform(1e-5, 1e-2, 6)) if ok and rng.uniform() > 0.1 else [None] * 6
        rows.append([k, k / 30, round(k / 30 * 1e9), *pose, 5, 0.2 if ok else None, "ok" if ok else "degenerate", *std])
    write_csv(tmp_path / "poses.csv", [*POSE_COLUMNS, *STD_COLUMNS], rows, [], {})
    fast = tables._poses_of_columns(tmp_path / "poses.csv", True, True)
    slow = tables._poses_by_row(tmp_path / "poses.csv")
    assert fast is not None and len(fast) == len(slow) == 200
    for x, y in zip(fast, slow, strict=True):
        assert (x.frame, x.stamp_ns) == (y.frame, y.stamp_ns)
        assert (x.c_M_o is None) == (y.c_M_o is None) and (x.std is None) == (y.std is None)
        if x.c_M_o is not None:
            np.testing.assert_array_equal(x.c_M_o, y.c_M_o)
        if x.std is not None:
            np.testing.assert_array_equal(x.std, y.std)
    assert sum(p.c_M_o is None for p in fast) == sum(r[11] != "ok" for r in rows) > 0


HEADER = "frame,t,stamp_ns,dot,u,v,area,status\n"


@pytest.mark.parametrize(
    "body,message",
    [
        ("0,0,0,0,1,2,3,tracked\n0,0,0,0,1,2,3,tracked\n", "tracks.csv:3: dot 0 of frame 0 a second time"),
        ("1,0,0,0,1,2,3,tracked\n0,0,0,0,1,2,3,tracked\n", "tracks.csv:3: frame 0 after frame 1"),
        ("0,0,0,0,1,2,3,tracked\n1,0,0,0,1,2,3,tracked\n0,0,0,1,1,2,3,tracked\n", "tracks.csv:4: frame 0 a second time"),
        ("0,0,0,0,1,2,3,tracked\n0,0,5,1,1,2,3,tracked\n", "tracks.csv:3: frame 0 has two times"),
        ("0,1,1000000000,0,1,2,3,tracked\n1,0,0,1,1,2,3,tracked\n", "tracks.csv:3: frame 1 at t = 0.0 comes before"),
        ("0,0,0,0,1,2,3,seen\n", "tracks.csv:2: column 'status' holds 'seen'"),
        ("0,0,0,0,1,x,3,tracked\n", "tracks.csv:2: column 'v' holds 'x', not a number"),
        ("0,0,0,,1,2,3,tracked\n", "tracks.csv:2: column 'dot' holds '', not a number"),
        ("0.5,0,0,0,1,2,3,tracked\n", "tracks.csv:2: column 'frame' holds '0.5'"),
        ("0,inf,,0,1,2,3,tracked\n", "tracks.csv:2: t = inf is not a finite time"),
    ],
)
def test_a_faulty_tracks_table_is_named_as_the_rows_reader_names_it(tmp_path, body, message):
    (tmp_path / "tracks.csv").write_text(HEADER + body)
    assert tables._tracks_of_columns(tmp_path / "tracks.csv", True) is None
    with pytest.raises(VservoError, match="^.*" + message.replace(".", r"\.").replace("(", r"\(")):
        tables.read_tracks(tmp_path / "tracks.csv")


def test_a_measured_dot_without_pixels_is_dropped_with_the_rows_reader_s_warning(tmp_path):
    (tmp_path / "tracks.csv").write_text(HEADER + "0,0,0,0,,2,3,tracked\n0,0,0,1,1,2,3,tracked\n")
    with pytest.warns(UserWarning, match="tracks.csv:2: dot 0 of frame 0 has no finite u, v; dropped"):
        (frame,) = tables.read_tracks(tmp_path / "tracks.csv")
    assert frame.status == ("lost", "tracked")


finite = st.floats(allow_nan=False, allow_infinity=True, allow_subnormal=True)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(finite, st.none()), min_size=1, max_size=40))
def test_floats_read_back_bit_for_bit(tmp_path_factory, values):
    """Every float, subnormals, ±0, ±inf and 17-digit ones included, through the writer and both
    readers; None and NaN become empty cells, read back as NaN."""
    path = tmp_path_factory.mktemp("f") / "floats.csv"
    write_csv(path, ["x", "s"], [[v, "ok"] for v in values], [], {})
    read = read_typed(path, {"x": FLOAT, "s": TEXT})
    by_row = [tables.number(r, "x", path, k) for k, r in enumerate(tables.read_csv(path, ["x"]), start=2)]
    expected = np.array([math.nan if v is None else v for v in values])
    for got in (read["x"], np.array(by_row)):
        np.testing.assert_array_equal(got.view(np.int64)[~np.isnan(expected)], expected.view(np.int64)[~np.isnan(expected)])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))


def test_text_that_needs_quotes_is_quoted_and_reads_back(tmp_path):
    rows = [[1, 'a "quoted", comma'], [2, "line\nbreak"], [3, None], [4, True]]
    write_csv(tmp_path / "t.csv", ["k", "note"], rows, [], {})
    read = tables.read_csv(tmp_path / "t.csv", ["k", "note"])
    assert [r["note"] for r in read] == ['a "quoted", comma', "line\nbreak", "", "True"]
    write_csv(tmp_path / "plain.csv", ["k", "status"], [[1, "ok"], [2, 2.5]], [], {})
    assert (tmp_path / "plain.csv").read_text() == "k,status\n1,ok\n2,2.5\n"


def test_reading_and_writing_tables_imports_no_pandas(tmp_path):
    """pyarrow imports pandas where it is installed when it converts Python objects or makes NumPy
    arrays (a quarter of a second): columns cross as buffers instead."""
    code = (
        "import sys; from pathlib import Path; from vservo_cli.io.tables import write_csv, read_tracks;"
        f"p = Path({str(tmp_path / 't.csv')!r});"
        "write_csv(p, ['frame','t','stamp_ns','dot','u','v','area','status'], [[0, 0.0, 0, 1, 2.5, 4.0, 3, 'tracked'], [0, 0.0, 0, 2, None, None, None, 'lost']], [], {});"
        "(f,) = read_tracks(p); assert f.stamp_ns == 0 and f.status == ('tracked', 'lost'), f;"
        "print('pandas' in sys.modules, 'pyarrow' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "True"]


@pytest.mark.parametrize(
    "values",
    [
        [1.5, None, float("nan"), -0.0, 1e300, 2.0],
        [1, 2, None, 3],
        [1, 2, 3],
        [np.int64(4), 5, np.int32(-6)],
        [np.float32(0.1), 0.25, None],
        [1, 2.5],
        ["a,b", 'say "x"', None, "plain"],
        [True, False, None],
        [np.bool_(True), 1],
        [1.0, "x", None],
        [2**70, 1],
        [None, None],
    ],
)
def test_a_column_converted_whole_is_the_column_cell_by_cell(values):
    """The whole-column conversions of a list (one type: floats, integers, text) give the very Arrow
    column the cell-by-cell reference gives (or its very error: an integer beyond 64 bits)."""
    from vservo_cli.io.columns import by_cell, column

    try:
        expected = by_cell(list(values))
    except OverflowError:
        with pytest.raises(OverflowError):
            column(list(values))
        return
    assert column(list(values)).equals(expected)
