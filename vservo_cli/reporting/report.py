"""`vservo report`: the paper's suite run once, laid out as its Tables 1-2 with the figures, the Monte
Carlo band, the tolerance study and the findings, made in a sibling folder and moved into place whole."""

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

from vservo_cli.core.builtin import builtin_dir
from vservo_cli.core.errors import VservoError
from vservo_cli.core.interrupts import deferred
from vservo_cli.core.names import FEATURES, IMAGES
from vservo_cli.experiment.scenario import load_scenario, suite
from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.jobs import Job
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.io.atomic import locked, reproducible_sidecars, write_meta, write_text
from vservo_cli.reporting.band import BAND_SAMPLES, band_jobs, fill_band
from vservo_cli.reporting.figures import plot_band, plot_run, plot_sensitivity
from vservo_cli.reporting.findings import paper_findings
from vservo_cli.reporting.fits import fit_runs, fits, moved_rows
from vservo_cli.reporting.laws import LAW_RUNS, law_jobs, law_section
from vservo_cli.reporting.markdown import markdown_to_html, report_markdown
from vservo_cli.reporting.paper import (
    SENSITIVITY_ERRORS,
    SENSITIVITY_TASKS,
    TABLE1,
    TABLE2,
    paper_tables,
    row_params,
)
from vservo_cli.reporting.paper_figures import figures_section
from vservo_cli.reporting.repeats import FLOOR_RUNS, TABLE1_RUNS, floor_jobs, table1_jobs
from vservo_cli.reporting.tables import sensitivity_rows, table1_rows, table2_rows, write_tables
from vservo_cli.reporting.tags import tag_runs, tags_section
from vservo_cli.reporting.tolerance import TOLERANCE_TASKS, tolerance_section
from vservo_cli.reporting.underwater import (
    CAP,
    HOLDS,
    ROUND,
    first_round,
    next_round,
    underwater_runs,
    underwater_section,
)


def _jobs(suite_name: str, plots: Path, pipeline: str):
    """The report's runs, each once: rows that ask for the same scenario through the same pipeline
    (e.g. Table 1's "actual" and the suite's run of paper-table1) share a run. The tables' rows and
    the suite's runs go through ``pipeline``; the sensitivity sweep is feature-level. Returns the
    jobs, and the job of each (scenario, sets, pipeline)."""

    entries = [(s, sets, False, pipeline) for _, s, sets in TABLE1]
    entries += [(s, sets, False, pipeline) for s, rows in TABLE2.items() for _, sets in rows]
    entries += [(s, [], True, pipeline) for s in suite(suite_name)]
    entries += [
        (s, [f"camera_error={e}"], False, FEATURES) for s in SENSITIVITY_TASKS for e in SENSITIVITY_ERRORS
    ]
    entries += [(s, sets, False, how) for s, sets, how in fit_runs()]
    if pipeline == IMAGES:
        entries += [(s, sets, False, how) for s, sets, how in [*tag_runs(), *underwater_runs()]]
    unique: dict[str, Job] = {}
    which: dict[tuple, str] = {}
    for s, sets, figures, how in entries:
        scenario = load_scenario(s, sets).model_dump(mode="json")
        identity = json.dumps([scenario, how], sort_keys=True)
        params = row_params(sets)
        job = unique.setdefault(identity, Job(s, params, images=how == IMAGES))
        if figures:
            unique[identity] = dataclasses.replace(job, figures=str(plots), plot=plot_run)
        which[(s, tuple(sets), how)] = identity
    return list(unique.values()), {key: unique[identity] for key, identity in which.items()}


def build_report(
    suite_name: str,
    out: Path,
    workers: int,
    progress=None,
    executor: str = "local",
    scheduler: str | None = None,
    tolerance_samples: int = 8,
    band_samples: int = BAND_SAMPLES,
    pipeline: str = IMAGES,
    repeats: int = TABLE1_RUNS,
    law_runs: int = LAW_RUNS,
) -> dict:
    """Run the suite and write report.md, report.html, the tables as CSV and the plots into ``out``,
    with a tolerance study of TOLERANCE_TASKS (``tolerance_samples`` base samples; 0: none) in
    ``out/tolerance/`` and the Monte Carlo band of the tables' rows (``band_samples`` rough
    calibrations; 0: none) in ``out/band/``. The tables' rows and the suite's runs go through
    ``pipeline`` (IMAGES: rendered frames, the real tracker and pose; FEATURES: projected dots).
    Table 1's verdict is judged over ``repeats`` runs a row through it (0: the table's own runs), and
    through the image pipeline the tolerance study's floor is checked on FLOOR_RUNS image runs a
    task; both in ``out/repeats/``. "Which law?" runs each of its rows ``law_runs`` times a law
    (0: no section), in ``out/laws/``.

    Everything is made in a sibling folder and moved into place only when complete, so that a
    failed or interrupted report leaves the previous one whole; run again, it resumes there (its
    runs.csv) and makes only the runs that are missing.
    """
    if suite_name != "paper":
        suite(suite_name)  # an unknown suite is an error naming it
        raise VservoError(f"--suite {suite_name}: only the paper suite has tables to lay out (run its scenarios with "
                          "vservo sweep or vservo tolerance --suite)")
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not (out / "report.md").exists():
        raise VservoError(f"--out {out}: exists and holds no report; give a new or a report's folder")
    # a second report on this folder would make every run again, and race the move; the folder is
    # kept under version control, so its sidecars are the same whenever the same report is made
    with locked(out), reproducible_sidecars():
        return _build(suite_name, out, workers, progress, executor, scheduler, tolerance_samples, band_samples, pipeline,
                      repeats, law_runs)  # fmt: skip


RESULTS = ("runs.csv", "band/results.csv", "repeats/results.csv", "tolerance/results.csv", "laws/results.csv",
           "underwater/results.csv")  # the report's runs, one row each
CONTENT = ".content"  # the content digest of the runs a staging folder holds


def content_digest(parameters: dict) -> str:
    """What the report's runs are made of: vservo's code, its data (scenarios, targets, robots, the
    paper's tables) and the report's parameters. A report of the same content reuses the runs of
    the one it replaces; any change to these makes them all again."""
    h = hashlib.sha256(json.dumps(parameters, sort_keys=True).encode())
    data = builtin_dir(".").resolve()  # installed, it lies inside the package: hashed once, as data
    for root in (Path(__file__).resolve().parents[1], data):
        for path in sorted(root.rglob("*")):
            if root != data and data in path.parents:
                continue
            if path.suffix in (".py", ".c", ".h", ".yaml", ".urdf", ".csv") and "__pycache__" not in path.parts:
                h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _prepare(staging: Path, out: Path, content: str) -> None:
    """The staging folder to build in: one left by an interrupted report of the same content
    (resumed), else a copy of the report in ``out`` when it was made of the same content (its runs
    reused), else an empty one."""
    marker = staging / CONTENT
    if marker.exists() and marker.read_text() == content:
        return
    shutil.rmtree(staging, ignore_errors=True)
    meta = out / "runs.meta.json"
    try:
        same = json.loads(meta.read_text()).get("content") == content
    except (OSError, ValueError, AttributeError):
        same = False
    if same:
        shutil.copytree(out, staging)
    staging.mkdir(parents=True, exist_ok=True)
    marker.write_text(content)


def _rows(folder: Path) -> int:
    """How many runs the result tables in ``folder`` hold."""
    return sum(max(len((folder / f).read_text().splitlines()) - 1, 0) for f in RESULTS if (folder / f).exists())


def _build(suite_name, out, workers, progress, executor, scheduler, tolerance_samples, band_samples, pipeline,
           repeats, law_runs):  # fmt: skip
    staging = out.with_name(f".{out.name}.partial")
    parameters = {"suite": suite_name, "tolerance_samples": tolerance_samples, "band_samples": band_samples,
                  "pipeline": pipeline, "repeats": repeats, "law_runs": law_runs}  # fmt: skip
    content = content_digest(parameters)
    _prepare(staging, out, content)
    reused = _rows(staging)
    jobs, job_of = _jobs(suite_name, staging / "plots", pipeline)
    store = ResultStore(staging / "runs.csv", ["scenario", "set", "pipeline"], jobs)
    tick = progress and (lambda job, outcome: progress())
    execute(store, workers, executor, scheduler, tick)
    write_meta(store.path, [], parameters, content=content)
    results = {key: store.outcome(job) for key, job in job_of.items()}
    paper = paper_tables()
    t1 = table1_rows(results, paper, pipeline)
    t2 = table2_rows(results, paper, pipeline)
    if band_samples:
        _band(t1, t2, band_samples, staging, workers, executor, scheduler, tick)
    table1, floors = _repeats(repeats, pipeline, tolerance_samples, staging, workers, executor, scheduler, tick)
    table1 = table1 or {label: [results[(s, tuple(sets), pipeline)]] for label, s, sets in TABLE1}  # its own runs
    sens = sensitivity_rows(results)
    plot_sensitivity(sens, staging / "plots" / "sensitivity.png")
    runs = [
        (name, load_scenario(name).task.kind, results[(name, (), pipeline)]) for name in suite(suite_name)
    ]
    findings = paper_findings(t1, t2, sens, table1)
    write_tables(staging, t1, t2, sens, {"suite": suite_name}, pipeline)
    budget = tolerance_section(staging / "tolerance", tolerance_samples, workers, executor, scheduler, progress, floors)
    if law_runs:
        budget += _laws(law_runs, pipeline, tolerance_samples > 0, staging, workers, executor, scheduler, tick)
    images = figures_section(staging / "plots", pipeline)
    tags = []
    if pipeline == IMAGES:
        conditions = _underwater(first_round(results), staging, workers, executor, scheduler, tick)
        tags = [*tags_section(results), *underwater_section(results, conditions, staging / "plots")]
    fitted = (fits(), moved_rows(results))  # the declared fits and the rows each moves
    md = report_markdown(t1, t2, findings, runs, staging, budget + tags + images, pipeline, fitted)
    write_text(staging / "report.md", md)
    write_text(staging / "report.html", markdown_to_html(md, staging))
    runs = _rows(staging)
    (staging / CONTENT).unlink()
    _replace_folder(staging, out)
    return {"runs": runs, "made": runs - reused, "reused": reused, "findings": [str(f) for f in findings]}


def _band(t1, t2, samples: int, staging: Path, workers: int, executor: str, scheduler, tick) -> None:
    """The Monte Carlo band's runs into staging/band/results.csv, the tables' rows given their band
    and its plots."""
    drawn = band_jobs(samples)
    store = ResultStore(
        staging / "band" / "results.csv", ["block", "row", "sample"], [j for js in drawn.values() for j in js]
    )
    execute(store, workers, executor, scheduler, tick)
    write_meta(store.path, [], {"samples": samples, "seed": 0, "pipeline": FEATURES})
    fill_band(t1, t2, {key: [store.outcome(j) for j in js] for key, js in drawn.items()})
    plot_band(t1, t2, staging / "plots")


def _repeats(runs: int, pipeline: str, tolerance_samples: int, staging: Path, workers: int, executor: str, scheduler,
             tick) -> tuple[dict, dict | None]:  # fmt: skip
    """The repeated runs into staging/repeats/results.csv: Table 1's rows ``runs`` times each through
    ``pipeline`` ({} when 0) and, through the image pipeline with a tolerance study, each tolerance
    task's floor (None otherwise); their outcomes, by row and by task."""
    table1 = table1_jobs(runs, pipeline == IMAGES) if runs else {}
    floors = floor_jobs(TOLERANCE_TASKS) if pipeline == IMAGES and tolerance_samples else {}
    jobs = [j for js in [*table1.values(), *floors.values()] for j in js]
    if not jobs:
        return {}, None
    store = ResultStore(staging / "repeats" / "results.csv", ["block", "row", "run", "seed", "pipeline"], jobs)
    execute(store, workers, executor, scheduler, tick)
    write_meta(store.path, [], {"table1_runs": runs, "floor_runs": FLOOR_RUNS if floors else 0, "pipeline": pipeline})
    outcomes = {key: [store.outcome(j) for j in js] for key, js in table1.items()}
    return outcomes, {key: [store.outcome(j) for j in js] for key, js in floors.items()} or None


def _laws(runs: int, pipeline: str, yields: bool, staging: Path, workers: int, executor: str, scheduler,
          tick) -> list[str]:  # fmt: skip
    """"Which law?": its runs into staging/laws/results.csv (the calibrated rows through ``pipeline``
    too, the yields with a tolerance study), and its lines."""
    jobs = law_jobs(runs, pipeline == IMAGES, yields)
    store = ResultStore(staging / "laws" / "results.csv", ["block", "task", "row", "law", "run", "pipeline"],
                        [j for js in jobs.values() for j in js])  # fmt: skip
    execute(store, workers, executor, scheduler, tick)
    write_meta(store.path, [], {"runs": runs, "pipeline": pipeline, "yields": yields})
    return law_section({key: [store.outcome(j) for j in js] for key, js in jobs.items()})


def _underwater(conditions: dict, staging: Path, workers: int, executor: str, scheduler, tick) -> dict:
    """The underwater conditions' runs beyond their first round, into staging/underwater/results.csv:
    a round at a time where the runs made leave a verdict open (`next_round`); every condition's runs."""
    conditions = {key: list(runs) for key, runs in conditions.items()}
    path, jobs = staging / "underwater" / "results.csv", []
    while more := next_round(conditions):
        jobs += [j for js in more.values() for j in js]
        store = ResultStore(path, ["scenario", "set", "pipeline"], jobs)
        execute(store, workers, executor, scheduler, tick)
        for key, js in more.items():
            conditions[key] += [store.outcome(j) for j in js]
    if jobs:
        write_meta(path, [], {"pipeline": IMAGES, "round": ROUND, "cap": CAP, "holds": HOLDS})
    return conditions


def _replace_folder(new: Path, old: Path) -> None:
    """Put the folder ``new`` where ``old`` is, the old one removed only once the new is in place."""

    previous = old.with_name(f".{old.name}.previous")
    shutil.rmtree(previous, ignore_errors=True)
    with deferred():  # never a moment without a report at ``old``
        if old.exists():
            old.rename(previous)
        new.rename(old)
    shutil.rmtree(previous, ignore_errors=True)
