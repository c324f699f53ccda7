"""Tables 1-2 and the sensitivity sweep as rows, from the runs' outcomes, and as CSV."""

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from vservo_cli.core.names import FEATURES, UNREACHABLE
from vservo_cli.io.atomic import write_meta, write_text
from vservo_cli.reporting.paper import SENSITIVITY_ERRORS, SENSITIVITY_TASKS, TABLE1, TABLE2

AXES = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")


@dataclass
class Band:
    """A row's Monte Carlo band: its draws (rough calibrations), how many failed and were left out,
    and over the others, per axis, the 1st and 99th percentiles, the median, the values themselves
    and the percentile at which the paper's value falls (None without a paper value). Where the
    desired position moves with the draws (Table 1's image to reach), the band is on achieved −
    desired, and our row and the paper's are taken relative to their own desired rows."""

    n: int
    failed: int
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    median: np.ndarray | None = None
    draws: np.ndarray | None = None
    percentile: np.ndarray | None = None
    true: np.ndarray | None = None  # every draw's true final error (mm, deg; NaN: the run never started)
    ours: np.ndarray | None = None  # our table's row, in the band's terms
    paper: np.ndarray | None = None  # the paper's row, in the band's terms (None: the paper has none)
    relative: bool = False  # the band's terms: achieved − desired (Table 1), else the achieved values


@dataclass
class TableRow:
    """A row of Table 1 or 2: our achieved displacement (the odometry's, as the paper measures it,
    tx_mm … rz_deg), the paper's (None where it has none), the run's status, how far the arm truly
    ended from its goal (true arm, true e_M_o: mm, deg; None for the desired row) and its band."""

    label: str
    ours: list[float]
    paper: list[float] | None
    status: str
    true: tuple[float, float] | None = None
    band: Band | None = None


class SensitivityPoint(NamedTuple):
    """One run of the sensitivity sweep: the calibration error, how far the arm truly ended from its
    goal (true arm, true e_M_o: mm, deg), how far the odometry reads it (achieved minus desired
    through the believed e_M_o, as the paper measures: mm, deg), and the run's status."""

    error: float
    true_mm: float
    true_deg: float
    read_mm: float
    read_deg: float
    status: str


def achieved_of(o) -> list[float]:
    return list(o.achieved or [math.nan] * 6)


def desired_of(o) -> list[float]:
    return list(o.desired or [math.nan] * 6)


def status_of(o) -> str:
    """The run's status, with the iterations it steered on without an inverse-model solution."""
    if o.unreachable_iterations and o.status != UNREACHABLE:
        return f"{o.status} ({o.unreachable_iterations} iterations unreachable, held)"
    return o.status


def table1_rows(results, paper, pipeline: str) -> list[TableRow]:
    rows = []
    paper_rows = {r["label"]: r["values"] for r in paper["table1"]["rows"]}
    first = results[("paper-table1", (), pipeline)]
    rows.append(TableRow("desired", desired_of(first), paper_rows["desired"], ""))
    for label, s, sets in TABLE1:
        o = results[(s, tuple(sets), pipeline)]
        rows.append(_row(label, o, paper_rows.get(label)))
    return rows


def _row(label: str, o, paper) -> TableRow:
    return TableRow(label, achieved_of(o), paper, status_of(o), (o.error_mm, o.error_deg))


def table2_rows(results, paper, pipeline: str) -> dict[str, list[TableRow]]:
    blocks = {}
    for (s, rows), block in zip(TABLE2.items(), paper["table2"]["blocks"], strict=True):
        paper_rows = {r["label"]: r["values"] for r in block["rows"]}
        first = results[(s, tuple(rows[0][1]), pipeline)]
        out = [TableRow("desired", desired_of(first), block["desired"], "")]
        for label, sets in rows:
            out.append(_row(label, results[(s, tuple(sets), pipeline)], paper_rows.get(label)))
        blocks[s] = out
    return blocks


def sensitivity_rows(results) -> dict[str, list[SensitivityPoint]]:
    sens = {}
    for s in SENSITIVITY_TASKS:
        pts = []
        for e in SENSITIVITY_ERRORS:
            o = results[(s, (f"camera_error={e}",), FEATURES)]
            d, a = np.array(desired_of(o)), np.array(achieved_of(o))
            t, r = float(np.linalg.norm(a[:3] - d[:3])), float(np.linalg.norm(a[3:] - d[3:]))
            pts.append(SensitivityPoint(e, float(o.error_mm), float(o.error_deg), t, r, status_of(o)))
        sens[s] = pts
    return sens


def write_tables(out: Path, t1, t2, sens, parameters: dict, pipeline: str) -> None:

    def table(rows, block=None):
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            (["block"] if block else [])
            + ["row", *AXES, *(f"paper_{a}" for a in AXES), "status", "true_error_mm", "true_error_deg"]
        )
        for b, r in rows:
            paper = r.paper or [""] * 6
            true = [f"{r.true[0]:.2f}", f"{r.true[1]:.3f}"] if r.true is not None else ["", ""]
            w.writerow(
                ([b] if block else [])
                + [r.label, *(f"{v:.2f}" for v in r.ours), *paper, r.status, *true]
            )
        return buf.getvalue()

    write_text(out / "table1.csv", table([(None, r) for r in t1]))
    write_text(out / "table2.csv", table([(b, r) for b, rows in t2.items() for r in rows], block=True))
    lines = ["task,camera_error,true_error_mm,true_error_deg,read_error_mm,read_error_deg,status"]
    lines += [f"{s},{p.error},{p.true_mm:.3f},{p.true_deg:.4f},{p.read_mm:.3f},{p.read_deg:.4f},{p.status}"
              for s, pts in sens.items() for p in pts]  # fmt: skip
    write_text(out / "sensitivity.csv", "\n".join(lines) + "\n")
    for name, how in (("table1.csv", pipeline), ("table2.csv", pipeline), ("sensitivity.csv", FEATURES)):
        write_meta(out / name, [], {**parameters, "pipeline": how})
