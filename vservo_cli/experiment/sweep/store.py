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
        self.written = -math.inf
        if self.path.exists():
            self._read()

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
        known = {self._id(j) for j in self.jobs}
        for j in jobs:
            if self._id(j) not in known:
                known.add(self._id(j))
                self.jobs.append(j)

    def _id(self, job: Job) -> tuple[str, ...]:
        return _canonical([job.cell(k) for k in self.keys])

    def done(self, job: Job) -> bool:
        return self._id(job) in self.rows

    def outcome(self, job: Job) -> Outcome:
        return self.rows[self._id(job)]

    def add(self, job: Job, outcome: Outcome) -> None:
        """Keep a run's outcome; the file is rewritten at most every FLUSH_S seconds (and by flush)."""
        self.rows[self._id(job)] = outcome
        if time.monotonic() - self.written >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        self._write()
        self.written = time.monotonic()

    def _write(self) -> None:
        order = {self._id(j): i for i, j in enumerate(self.jobs)}
        jobs = {self._id(j): j for j in self.jobs}
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([*self.keys, *self.extra, *OUTCOME])
        for key, outcome in sorted(self.rows.items(), key=lambda kv: order.get(kv[0], len(order))):
            cells, job = outcome.cells(), jobs.get(key)
            if job is not None:
                head = [job.cell(k) for k in self.keys]
                head += [job.cell(c) if c in job.labels or c in job.params else "" for c in self.extra]
            else:
                head = self.read_cells[key]
            w.writerow([*head, *(cells[k] for k in OUTCOME)])
        write_text(self.path, buf.getvalue())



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
