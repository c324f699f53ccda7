"""Tables as typed columns through pyarrow's CSV reader and writer: parsing and float formatting in
compiled code (a float written as the shortest text that reads back as the same float, as ``repr``
would, except that 1.0 is written ``1``). pyarrow is imported where a table is read or written,
never at start-up.

Columns cross between NumPy and Arrow as buffers: pyarrow's conversions of Python objects, of
scalars and to NumPy import pandas where it is installed (a quarter of a second), and a command
that writes a table has no use for it.

The reader is the fast path only: where a cell does not convert, it answers None and the caller's
cell-by-cell reader, the reference, reads the file again and names the line and column.
"""

import csv
import io
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

FLOAT, INT, TEXT = "float64", "int64", "string"  # a column's type, by its Arrow name
_QUOTED = re.compile(rb'[,"\r\n]')  # a text cell holding one of these is written quoted


def _validity(valid: np.ndarray):
    import pyarrow as pa

    return None if valid.all() else pa.py_buffer(np.packbits(valid, bitorder="little"))


def _numbers(values: np.ndarray, valid: np.ndarray):
    import pyarrow as pa

    kind = FLOAT if values.dtype.kind == "f" else INT
    data = np.ascontiguousarray(values, dtype=kind)
    return pa.Array.from_buffers(pa.type_for_alias(kind), len(data), [_validity(valid), pa.py_buffer(data)])


def _texts(values: Sequence[str | None]):
    import pyarrow as pa

    valid = np.array([v is not None for v in values], dtype=bool)
    encoded = [v.encode("utf-8") if v is not None else b"" for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(encoded), [_validity(valid), pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float | np.floating) and math.isnan(v))


def _kind(types: set[type]) -> str | None:
    """FLOAT, INT or TEXT when every cell's type (None aside) makes the column that at once; None
    when the cells must be looked at one by one."""
    types = types - {type(None)}
    if types and all(issubclass(t, str) for t in types):
        return TEXT
    if not types or any(issubclass(t, bool | np.bool_) or not issubclass(t, int | float | np.integer | np.floating) for t in types):
        return None
    return FLOAT if any(issubclass(t, float | np.floating) for t in types) else INT


def column(values: Any):
    """One column: a NumPy array (NaN an empty cell), or a sequence of Python values — numbers, or
    anything else written as its ``str``; None and NaN are empty cells."""
    if isinstance(values, np.ndarray) and values.dtype.kind in "fiu":
        return _numbers(values, ~np.isnan(values) if values.dtype.kind == "f" else np.ones(len(values), bool))
    values = list(values)
    kind = _kind(set(map(type, values)))  # a column of one type, as most are: converted whole
    if kind == TEXT:
        return _texts(values)
    if kind == FLOAT:
        data = np.array(values, dtype=float)  # None becomes NaN: empty, as NaN is
        return _numbers(data, ~np.isnan(data))
    if kind == INT and None not in values:
        try:
            return _numbers(np.array(values, dtype=np.int64), np.ones(len(values), bool))
        except OverflowError:  # beyond int64: the cell-by-cell way says what it makes of them
            pass
    return by_cell(values)


def by_cell(values: list):
    """`column` of a list looked at cell by cell: the reference of its whole-column conversions."""
    present = [v for v in values if not _missing(v)]
    numeric = (int, float, np.integer, np.floating)
    if present and all(isinstance(v, numeric) and not isinstance(v, bool | np.bool_) for v in present):
        floats = any(isinstance(v, float | np.floating) for v in present)
        valid = np.array([not _missing(v) for v in values], dtype=bool)
        data = np.array([v if ok else 0 for v, ok in zip(values, valid, strict=True)], dtype=float if floats else np.int64)
        return _numbers(data, valid)
    return _texts([None if _missing(v) else str(v) for v in values])


def csv_bytes(names: Sequence[str], columns: Sequence[Any]) -> bytes:
    """The CSV text of the columns under a header row of their names, unquoted where no cell needs it."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    arrays = [column(c) for c in columns]
    quoted = any(a.type == pa.string() and _QUOTED.search(memoryview(a.buffers()[2] or b"")) for a in arrays)
    header = io.StringIO()
    csv.writer(header, lineterminator="\n").writerow(names)
    out = pa.BufferOutputStream()
    table = pa.Table.from_arrays(arrays, names=list(names))
    pacsv.write_csv(table, out, pacsv.WriteOptions(include_header=False, quoting_style="needed" if quoted else "none"))
    return header.getvalue().encode("utf-8") + out.getvalue().to_pybytes()


def _float_values(a) -> np.ndarray:
    """A float64 Array's values, NaN where a cell is empty."""
    out = np.frombuffer(a.buffers()[1], dtype=np.float64, count=len(a), offset=8 * a.offset).copy()
    if a.null_count:
        valid = np.unpackbits(np.frombuffer(a.buffers()[0], dtype=np.uint8), count=a.offset + len(a), bitorder="little")
        out[~valid[a.offset :].astype(bool)] = math.nan
    return out


def read_typed(path: Path, types: Mapping[str, str]) -> dict[str, np.ndarray | list] | None:
    """The named columns of a CSV, typed (FLOAT, INT, TEXT): floats (an empty cell NaN) and integers as
    NumPy arrays, text as a list of str; None when a cell does not convert or an integer is missing."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    options = pacsv.ConvertOptions(
        column_types={name: pa.type_for_alias(kind) for name, kind in types.items()}, include_columns=list(types), null_values=[""], strings_can_be_null=False
    )
    try:
        table = pacsv.read_csv(path, convert_options=options)
    except (pa.ArrowInvalid, pa.ArrowKeyError):
        return None
    out: dict[str, np.ndarray | list] = {}
    for name, kind in types.items():
        data = table.column(name).combine_chunks()
        if len(data) == 0:
            out[name] = [] if kind == TEXT else np.zeros(0, dtype=kind)
        elif kind == TEXT:
            out[name] = data.to_pylist()
        elif kind == INT:
            if data.null_count:
                return None
            out[name] = np.frombuffer(data.buffers()[1], dtype=np.int64, count=len(data), offset=8 * data.offset).copy()
        else:
            out[name] = _float_values(data)
    return out
