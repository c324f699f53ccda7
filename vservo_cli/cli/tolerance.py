"""`vservo tolerance`: which calibration to improve, and by how much, to reach a precision."""

import os
from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import (
    MAX_WORKERS,
    emit_json,
    finite,
    info,
    note_workers,
    refuse_folder_outputs,
    ticker,
)
from vservo_cli.core import interrupts
from vservo_cli.core.errors import InterruptError, VservoError

MAX_SAMPLES = 16_384  # Saltelli base samples: 16 384 × (sources + 2) runs a task, a day on a laptop


def tolerance(
    scenarios: list[str] = typer.Argument(
        None, metavar="SCENARIO...", help="Scenario files or built-in names."
    ),
    suite: str | None = typer.Option(None, help="Every scenario of a built-in suite instead (e.g. paper)."),
    samples: int = typer.Option(
        16, min=2, max=MAX_SAMPLES, help="Saltelli base samples per task to start from (runs: samples × (sources + 2))."
    ),
    max_samples: int = typer.Option(
        1024, min=2, max=MAX_SAMPLES, help="Double the samples while an ST's 95 % interval is wider than ±0.1, up to this."
    ),
    budget_runs: int = typer.Option(200, min=20, max=100_000, help="Runs behind each budget's 95th percentile."),
    seed: int = typer.Option(0, min=0, help="Seed of the draws."),
    only: list[str] = typer.Option(
        [], help="Draw only these sources (repeat): camera, head, rig, arm, target, latency, plant, and under "
        "water (a refractive belief) housing, water."
    ),
    set_: list[str] = typer.Option(
        [], "--set", help="Override a field of every scenario, e.g. tolerances.camera.px=0.02."
    ),
    tolerances_from: tuple[Path, Path] | None = typer.Option(
        None,
        "--tolerances-from",
        metavar="CAMERA_FILE RIG_FILE",
        help="Draw the camera's and the rig's errors from these calibrations' covariances (their .meta.json; "
        "- for one keeps the scenario's tolerances); a camera file `calibrate intrinsics --housing` wrote gives "
        "the believed housing's errors (a refractive belief's).",
    ),
    target_mm: float = typer.Option(
        5.0, callback=finite, help="Precision to reach: the 95th percentile of the translation error (mm)."
    ),
    target_deg: float = typer.Option(1.0, callback=finite, help="... and of the rotation error (deg)."),
    yield_target: float = typer.Option(
        0.95, "--yield", callback=finite, help="The allocation's yield: the fraction of rough systems within the target it must reach."
    ),
    compensate: list[str] = typer.Option(
        [], help="What may be adjusted besides the calibration, searched where the floor misses: KEY=LO:HI "
        "(repeat), keys as --set writes them, e.g. --compensate servo.filter_frames=1:30; adds to the "
        "scenario's `compensators:`."
    ),
    cost: list[str] = typer.Option(
        [], help="Relative cost of halving a source's σ, SOURCE=C (repeat; default 1 each), e.g. --cost rig=3."
    ),
    workers: int = typer.Option(
        os.cpu_count() or 1, min=1, max=MAX_WORKERS, help="Parallel runs (default, and at most, the cores)."
    ),
    executor: Literal["local", "dask"] = typer.Option("local", help="local processes, or Dask distributed."),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (default: a local cluster)."),
    out: Path = typer.Option(
        ..., help="Folder for results.csv, sensitivity.csv, budget.csv and tolerance.md/.html."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Draw the calibration errors from the tolerances, run each task, and say which calibration matters.

    Writes results.csv (a row per run: task, sample, the drawn errors and seed, the outcome and its
    true error), sensitivity.csv (Sobol's S1 and ST per source, the noise one of them, each with its
    95 % percentile-bootstrap interval), budget.csv (the floor with every calibration perfect, and
    with the pixel noise, the plant's imperfections or the stopping rule's looseness removed in turn;
    the yield at the tolerances; each source's inverse sensitivity — the scale of its tolerance at
    which, alone, the 95th percentile reaches --target-mm / --target-deg; an allocation of scales
    meeting --yield at the least --cost, confirmed by fresh runs; each p95 with its 95 % interval, each
    yield with its exact one), and tolerance.md / tolerance.html with the plots and the decision in
    words. Each run draws its own noise. The design grows from --samples while an ST is known only
    within more than ±0.1, up to --max-samples (a rank is stated only where the intervals part). The
    tolerances are the scenario's `tolerances` (see `--set tolerances.…`). Interrupted, the same
    command again makes only the missing runs.

    \b
    Example:
      vservo tolerance paper-table1 paper-table2-trans --samples 16 --out tolerance/
    """
    from vservo_cli.experiment.tolerance import check_target, parse_compensate, parse_costs, plan_study, study

    if samples > max_samples:
        raise VservoError(f"--samples {samples}: more than --max-samples {max_samples}; the design grows from the one up to the other")
    refuse_folder_outputs(out)
    note_workers(workers, executor, scheduler)
    if executor == "local" and scheduler:
        raise VservoError("--scheduler goes with --executor dask")
    target = check_target(target_mm, target_deg)
    costs = parse_costs(cost, yield_target)
    ranges = parse_compensate(compensate)
    plan = plan_study(list(scenarios or []), suite, set_, samples, seed, tuple(only), list(tolerances_from or ()),
                      budget_runs, ranges)  # fmt: skip
    for note in plan.notes:
        info(note)
    tasks = plan.tasks
    from vservo_cli.reporting.tolerance import write  # scipy.stats: 1 s, not spent on a refused command

    ticks = ticker(None, "tolerance")
    try:
        found = study(tasks, Path(out) / "results.csv", target, workers, executor, scheduler, lambda: next(ticks),
                      max_samples, yield_target, costs)  # fmt: skip
    except KeyboardInterrupt:
        raise InterruptError(
            f"the finished runs are in {Path(out) / 'results.csv'}; the same command again makes the rest"
        ) from None
    finally:
        ticks.close()
    parameters = {"scenarios": plan.names, "set": set_, "samples": samples, "max_samples": max_samples,
                  "budget_runs": budget_runs, "seed": seed, "only": only, "target": target, "yield": yield_target,
                  "cost": costs, "compensate": compensate}  # fmt: skip
    summary = write(out, tasks, found, parameters)
    interrupts.finished()
    if json_out:
        emit_json(summary)
    else:
        for line in summary["reading"]:
            info(f"- {line}")
        info(f"wrote {Path(out) / 'tolerance.md'} ({summary['runs']} runs)")
