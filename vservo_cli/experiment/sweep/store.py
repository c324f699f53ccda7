"""results.csv: one row per finished run, rewritten atomically as runs finish, read back to resume."""

import contextlib
import csv
import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.sweep.grid import _is_number
from vservo_cli.experiment.sweep.jobs import OUTCOME, SINCE_LATER, Job, Outcome
from vservo_cli.io.atomic import write_text

FLUSH_S = 1.0  # results.csv is rewritten at most this often while runs finish (a kill loses less)



@dataclass
class ResultStore:
    """results.csv: one row per finished run, rewritten atomically after each, read back to resume.

    ``keys`` are the columns that say which run a row is (see `Job.cell`); a row read back is
    matched to its run by value (1e-05, 0.00001 and 1.0e-5 are one run). Rows stay in the order of
    ``jobs`` whatever order they finish in, so that a sweep resumed after an interruption writes the
    same file as one that ran straight through. A row that does not read back whole (a last line cut
    short, a missing cell) is run again; a file that is not a results table is refused.
    """

    path: Path
    keys: list[str]
    jobs: list[Job]
    extra: list[str] = field(default_factory=list)  # columns after the keys that do not identify a run

    def __post_init__(self):
        self.rows: dict[tuple[str, ...], Outcome] = {}
        self.read_cells: dict[tuple[str, ...], list[str]] = {}  # a row's key and extra cells, as read
        self.lines: dict[tuple[str, ...], str] = {}  # a row's line of results.csv, made once
        self.written, self.write_s = -math.inf, 0.0  # when results.csv was last rewritten, and how long it took
        self._order: dict[tuple[str, ...], int] = {}  # a run's place in jobs
        self._ids: dict[int, tuple[Job, tuple[str, ...]]] = {}  # the jobs' ids, by identity: worked out once
        for i, j in enumerate(self.jobs):
            self._register(i, j)
        if self.path.exists():
            self._read()

    def _register(self, i: int, job: Job) -> None:
        key = _canonical([job.cell(k) for k in self.keys])
        self._order[key] = i
        self.lines.pop(key, None)  # a row read with no run of its own: its cells are now this job's
        self._ids[id(job)] = (job, key)  # the job is held by jobs, so its identity is never reused

    def _read(self) -> None:
        try:
            text = self.path.read_text(encoding="utf-8")
            lines = text.splitlines(keepends=True)
            if lines and not lines[-1].endswith("\n"):  # cut short while written by another tool
                lines.pop()
            reader = csv.DictReader(lines)
            header = reader.fieldnames or []
            rows = list(reader)
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise VservoError(
                f"{self.path}: not a results table ({e}); move it away or use another --out"
            ) from None
        if header[: len(self.keys)] != self.keys:
            raise VservoError(
                f"{self.path}: made by a sweep over {header[: len(self.keys)]}, not {self.keys}; use another --out"
            )
        missing = set(OUTCOME) - set(SINCE_LATER) - set(header)
        if missing:
            raise VservoError(f"{self.path}: not a results table (no {', '.join(sorted(missing))} column)")
        for r in rows:
            if None in r or None in r.values():  # too many or too few cells
                continue
            with contextlib.suppress(ValueError, TypeError, KeyError):
                cells = [r[k] for k in self.keys]
                self.rows[_canonical(cells)] = Outcome.from_cells(r)
                self.read_cells[_canonical(cells)] = [*cells, *(r.get(c) or "" for c in self.extra)]

    def extend(self, jobs: list[Job]) -> None:
        """More runs to make (those it has already are not added twice)."""
        for j in jobs:
            if self._id(j) not in self._order:
                self.jobs.append(j)
                self._register(len(self.jobs) - 1, j)

    def _id(self, job: Job) -> tuple[str, ...]:
        known = self._ids.get(id(job))
        if known is not None and known[0] is job:
            return known[1]
        return _canonical([job.cell(k) for k in self.keys])

    def done(self, job: Job) -> bool:
        return self._id(job) in self.rows

    def outcome(self, job: Job) -> Outcome:
        return self.rows[self._id(job)]

    def add(self, job: Job, outcome: Outcome) -> None:
        """Keep a run's outcome; the file is rewritten at most every FLUSH_S seconds, and at most a
        tenth of the time (a long table is rewritten less often), and by flush."""
        key = self._id(job)
        self.rows[key] = outcome
        self.lines.pop(key, None)
        if time.monotonic() - self.written >= max(FLUSH_S, 10 * self.write_s):
            self.flush()

    def flush(self) -> None:
        start = time.monotonic()
        self._write()
        self.written = time.monotonic()
        self.write_s = self.written - start

    def _write(self) -> None:
        last = len(self.jobs)
        order = sorted(self.rows, key=lambda key: self._order.get(key, last))
        header = _line([*self.keys, *self.extra, *OUTCOME])
        write_text(self.path, header + "".join(self._row_line(key) for key in order))

    def _row_line(self, key: tuple[str, ...]) -> str:
        """A row's line: its run's cells (as read, for a row of no run of this sweep), its outcome's."""
        line = self.lines.get(key)
        if line is None:
            cells = self.rows[key].cells()
            i = self._order.get(key)
            if i is not None:
                job = self.jobs[i]
                head = [job.cell(k) for k in self.keys]
                head += [job.cell(c) if c in job.labels or c in job.params else "" for c in self.extra]
            else:
                head = self.read_cells[key]
            line = self.lines[key] = _line([*head, *(cells[k] for k in OUTCOME)])
        return line


def _line(cells: list[str]) -> str:
    """One line of CSV."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def _canonical(cells: list[str]) -> tuple[str, ...]:
    """Cells as values: numbers as floats (1, 1.0 and 1e0 are one value), JSON re-written sorted."""

    def as_floats(v):
        if isinstance(v, list):
            return [as_floats(x) for x in v]
        if isinstance(v, dict):
            return {k: as_floats(x) for k, x in v.items()}
        return float(v) if _is_number(v) else v

    out = []
    for c in cells:
        try:
            out.append(json.dumps(as_floats(json.loads(c)), sort_keys=True))
        except ValueError:
            out.append(c)
    return tuple(out)
