"""`vservo report`: the paper's experiments run and laid out as its Tables 1-2, with plots."""

import os
from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import MAX_WORKERS, emit_json, info, note_workers, refuse_folder_outputs, ticker
from vservo_cli.core.errors import InterruptError, VservoError


def report(
    suite: str = typer.Option("paper", help="The suite of built-in scenarios to run."),
    out: Path | None = typer.Option(None, help="Folder for the report (default: reports/SUITE)."),
    workers: int = typer.Option(
        os.cpu_count() or 1, min=1, max=MAX_WORKERS, help="Parallel runs (default, and at most, the cores)."
    ),
    executor: Literal["local", "dask"] = typer.Option("local", help="local processes, or Dask distributed."),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (default: a local cluster)."),
    tolerance_samples: int = typer.Option(
        8, min=0, max=1024, help="Base samples of the tolerance study of paper-table1 and paper-table2-trans (0: none)."
    ),
    band_samples: int = typer.Option(
        64, min=0, max=4096, help="Rough calibrations per table row for the Monte Carlo band (0: none)."
    ),
    pipeline: Literal["images", "features"] = typer.Option(
        "images",
        help="How the tables' runs see the dots: rendered images and the real tracker, or projected dots.",
    ),
    repeats: int = typer.Option(
        20, min=0, max=1000, help="Runs a row of Table 1 (each its own noise) its verdict is judged over (0: the table's own run)."
    ),
    law_runs: int = typer.Option(
        20, min=0, max=1000, help="Runs a row and law of \"Which law?\": PBVS, IBVS and 2.5-D compared (0: no section)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Run the suite and write report.md, a self-contained report.html, the tables as CSV and plots.

    Table 1 (image to reach) and Table 2 (displacements in the initial object frame) are laid out as
    the paper's, its figures beside ours, each row run through the image pipeline; beside them, the
    Monte Carlo band of each row over rough calibrations, a sensitivity plot per task, Figs. 3-7,
    the peg-in-hole judged by its clearance, a tolerance budget, which servo law misses least, what
    was fitted and interpreted, and a reading of which findings of the paper hold.

    \b
    Example:
      vservo report
      vservo report --pipeline features --band-samples 0 --tolerance-samples 0 --repeats 0 --law-runs 0 --out /tmp/quick
    """

    from vservo_cli.reporting.report import build_report

    refuse_folder_outputs(out)
    note_workers(workers, executor, scheduler)
    if executor == "local" and scheduler:
        raise VservoError("--scheduler goes with --executor dask")
    out = Path(out or Path("reports") / suite)
    ticks = ticker(None, "report")
    try:
        summary = build_report(
            suite,
            out,
            workers,
            lambda: next(ticks),
            executor,
            scheduler,
            tolerance_samples,
            band_samples,
            pipeline,
            repeats,
            law_runs,
        )
    except KeyboardInterrupt:
        raise InterruptError(
            f"{out} is as it was; the finished runs are kept beside it and the same command again makes the rest"
        ) from None
    finally:
        ticks.close()
    if json_out:
        emit_json(summary)
    else:
        for f in summary["findings"]:
            info(f"- {f}")
        reused = f", {summary['reused']} reused from the report it replaces" if summary["reused"] else ""
        info(f"wrote {out / 'report.md'} and {out / 'report.html'}: {summary['runs']} runs in all "
             f"(tables, suite, band, repeats, tolerance study, laws and the underwater rounds), {summary['made']} made now{reused}")  # fmt: skip
