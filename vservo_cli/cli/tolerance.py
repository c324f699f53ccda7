"""`vservo tolerance`: which calibration to improve, and by how much, to reach a precision."""

import os
from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import emit_json, info, ticker
from vservo_cli.core.errors import InterruptError, VservoError


def tolerance(
    scenarios: list[str] = typer.Argument(
        None, metavar="SCENARIO...", help="Scenario files or built-in names."
    ),
    suite: str | None = typer.Option(None, help="Every scenario of a built-in suite instead (e.g. paper)."),
    samples: int = typer.Option(16, help="Saltelli base samples per task (runs: samples × (sources + 2))."),
    seed: int = typer.Option(0, help="Seed of the draws."),
    only: list[str] = typer.Option(
        [], help="Draw only these sources (repeat): camera, head, rig, arm, target, latency, plant."
    ),
    set_: list[str] = typer.Option(
        [], "--set", help="Override a field of every scenario, e.g. tolerances.camera.px=0.02."
    ),
    tolerances_from: tuple[Path, Path] | None = typer.Option(
        None,
        "--tolerances-from",
        metavar="CAMERA_FILE RIG_FILE",
        help="Draw the camera's and the rig's errors from these calibrations' covariances (their .meta.json; "
        "- for one keeps the scenario's tolerances).",
    ),
    target_mm: float = typer.Option(
        5.0, help="Precision to reach: the 95th percentile of the translation error (mm)."
    ),
    target_deg: float = typer.Option(1.0, help="... and of the rotation error (deg)."),
    workers: int = typer.Option(os.cpu_count() or 1, min=1, help="Parallel runs (default: the cores)."),
    executor: Literal["local", "dask"] = typer.Option("local", help="local processes, or Dask distributed."),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (default: a local cluster)."),
    out: Path = typer.Option(
        ..., help="Folder for results.csv, sensitivity.csv, budget.csv and tolerance.md/.html."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Draw the calibration errors from the tolerances, run each task, and say which calibration matters.

    Writes results.csv (a row per run: task, sample, the drawn errors, the outcome and its true
    error), sensitivity.csv (Sobol's S1 and ST per source), budget.csv (the scale of each source's
    tolerance that keeps the 95th-percentile error within --target-mm / --target-deg, the others at
    theirs) and tolerance.md / tolerance.html with the histograms and a reading in words. The
    tolerances are the scenario's `tolerances` (see `--set tolerances.…`). Interrupted, the same
    command again makes only the missing runs.

    \b
    Example:
      vservo tolerance paper-table1 paper-table2-trans --samples 16 --out tolerance/
    """
    from vservo_cli.experiment.scenario import suite as suite_names
    from vservo_cli.experiment.tolerance import SOURCES, from_files, make_task, study
    from vservo_cli.reporting.tolerance import write

    names = list(scenarios or [])
    if suite:  # a suite's velocity tasks have no final goal to miss: left out, saying so
        from vservo_cli.experiment.scenario import load_scenario

        for name in suite_names(suite):
            if load_scenario(name).task.kind == "velocity":
                info(f"{name}: a velocity task, left out of the study")
            else:
                names.append(name)
    if not names:
        raise VservoError("give SCENARIO... or --suite NAME")
    unknown = [s for s in only if s not in SOURCES]
    if unknown:
        raise VservoError(f"--only {unknown[0]}: not a source ({', '.join(SOURCES)})")
    if samples < 2:
        raise VservoError("--samples: at least 2")
    if executor == "local" and scheduler:
        raise VservoError("--scheduler goes with --executor dask")
    files = [None if str(f) == "-" else f for f in tolerances_from or ()]
    correlated = from_files(*files) if files else []
    for c in correlated:
        info(
            f"{c.source}: errors drawn from {c.origin} ({c.count} {'images' if c.source == 'camera' else 'poses'})"
        )
    tasks = [make_task(n, set_, samples, seed, tuple(only) or SOURCES, correlated) for n in names]
    target = (target_mm, target_deg)
    ticks = ticker(None, "tolerance")
    try:
        store, sens, budgets, floors = study(
            tasks, Path(out) / "results.csv", target, workers, executor, scheduler, lambda: next(ticks)
        )
    except KeyboardInterrupt:
        raise InterruptError(
            f"the finished runs are in {Path(out) / 'results.csv'}; the same command again makes the rest"
        ) from None
    finally:
        ticks.close()
    parameters = {
        "scenarios": names,
        "set": set_,
        "samples": samples,
        "seed": seed,
        "only": only,
        "target": target,
    }
    summary = write(out, tasks, store, sens, budgets, floors, target, parameters)
    if json_out:
        emit_json(summary)
    else:
        for line in summary["reading"]:
            info(f"- {line}")
        info(f"wrote {Path(out) / 'tolerance.md'} ({summary['runs']} runs)")
