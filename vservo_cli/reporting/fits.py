"""What the paper scenarios declare as fitted (`fitted:`), and which rows of Tables 1-2 each fit
moves: every row is run feature-level with the fitted value and with the value before it, and a row
whose displacement moves by more than MOVED_MM or MOVED_DEG on an axis is the fit's, not a prediction."""

from dataclasses import dataclass

import numpy as np

from vservo_cli.core.builtin import builtin_dir
from vservo_cli.core.names import FEATURES
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.io.schema import load_yaml
from vservo_cli.reporting.paper import TABLE1, TABLE2

MOVED_MM, MOVED_DEG = 0.5, 0.1  # a fit moves a row when an axis moves by more than this


@dataclass(frozen=True)
class Row:
    """A row of Tables 1-2: where it is and what it runs."""

    table: str  # "Table 1", "Table 2"
    block: str  # the scenario
    label: str
    sets: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.table} {self.block} `{self.label}`" if self.table != "Table 1" else f"Table 1 `{self.label}`"


def rows() -> list[Row]:
    out = [Row("Table 1", s, label, tuple(sets)) for label, s, sets in TABLE1]
    return out + [Row("Table 2", s, label, tuple(sets)) for s, block in TABLE2.items() for label, sets in block]


def fits() -> list:
    """The fits the paper scenarios declare, each once (they share `_paper-common.yaml`)."""
    seen: dict[str, object] = {}
    for r in rows():
        for f in load_scenario(r.block).fitted:
            seen.setdefault(f.key, f)
    return list(seen.values())


def _before(fit) -> str:
    return f"{fit.key}={fit.before}"


def fit_runs() -> list[tuple[str, list[str], str]]:
    """(scenario, sets, pipeline) of the runs that tell which rows each fit moves."""
    out = []
    for fit in fits():
        for r in rows():
            out += [(r.block, list(r.sets), FEATURES), (r.block, [*r.sets, _before(fit)], FEATURES)]
    return out


def moved_rows(results: dict) -> dict[str, list[Row]]:
    """Each fit's key → the rows it moves, from the runs of `fit_runs` (by (scenario, sets, pipeline))."""
    out: dict[str, list[Row]] = {}
    for fit in fits():
        moved = []
        for r in rows():
            with_fit = results[(r.block, r.sets, FEATURES)].achieved
            without = results[(r.block, (*r.sets, _before(fit)), FEATURES)].achieved
            if with_fit is None or without is None:
                moved.append(r)  # one of them never started: the fit decides whether the row exists
                continue
            d = np.abs(np.array(with_fit) - np.array(without))
            if d[:3].max() > MOVED_MM or d[3:].max() > MOVED_DEG:
                moved.append(r)
        out[fit.key] = moved
    return out


def _named(moved: list[Row]) -> str:
    """The rows, a block whose rows all moved named once."""
    out, every = [], rows()
    for table, block in dict.fromkeys((r.table, r.block) for r in every):
        all_rows = [r for r in every if (r.table, r.block) == (table, block)]
        hit = [r for r in all_rows if r in moved]
        where = "Table 1" if table == "Table 1" else f"Table 2 {block}"
        if hit and len(hit) == len(all_rows):
            out.append(f"{where}: all {len(hit)} rows")
        elif hit:
            out.append(f"{where}: " + ", ".join(f"`{r.label}`" for r in hit))
    return "; ".join(out)


def fitted_paragraph(declared: list, moved: dict[str, list[Row]]) -> str:
    """The report's "Fitted", made from the scenarios' `fitted:` blocks (``declared``, `fits`) and
    the rows each fit moves (`moved_rows`)."""
    if not declared:
        return "**Fitted.** Nothing: no paper scenario declares a fitted value; every number is a prediction."
    parts = []
    for fit in declared:
        rows_moved = moved.get(fit.key, [])
        parts.append(
            f"`{fit.key}` = {fit.value} (was {fit.before}{f'; commit {fit.commit}' if fit.commit else ''}), fitted on "
            + ", ".join(f"`{x}`" for x in fit.fitted_on)
            + f": {fit.why}. Run feature-level with the value before it, it moves {len(rows_moved)} of the "
            f"{len(rows())} rows of Tables 1-2 by more than {MOVED_MM:g} mm or {MOVED_DEG:g}° on an axis"
            + (f" ({_named(rows_moved)}): those rows are not predictions" if rows_moved else "")
        )
    return (
        "**Fitted**, as the paper scenarios declare it (`fitted:` in `_paper-common.yaml`): "
        + "; ".join(parts)
        + ". Every other value of the scenarios was written before its rows were compared with the paper's; "
        "the rows no fit moves are predictions of this model."
    )


def noise_fit_sentence(pipeline: str) -> str:
    """The feature-level observer's noise, fitted too (the `fitted:` block of
    datasets/noise/centroid.yaml), named with the figures it bears on under ``pipeline``."""
    fit = load_yaml((builtin_dir("noise") / "centroid.yaml").read_text(encoding="utf-8"))["fitted"][0]
    bears = ("every figure of this report (its tables run at feature level too)" if pipeline == FEATURES else
             "no row of Tables 1-2 (they run through the images) but every feature-level figure, the Monte Carlo "
             "band and the tolerance study among them")  # fmt: skip
    return (f"The feature-level observer's noise is fitted as well: the centroid model of `datasets/noise/centroid.yaml`"
            f", fitted on {', '.join(f'`{x}`' for x in fit['fitted_on'])} by `{fit['command']}` ({fit['date']}): "
            f"{fit['why']}. It bears on {bears}.")  # fmt: skip
