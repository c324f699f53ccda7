"""The report's "Which law?": the paper's PBVS, IBVS and 2½-D on the paper's tasks at the paper's
calibration errors, by the true error and the path measures, and each law's yield at the default
tolerances; a reading that ranks laws only where the intervals part."""

import statistics

from vservo_cli.core.names import LAWS, PBVS
from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.jobs import Job, Outcome
from vservo_cli.experiment.tolerance.statistics import OUTPUTS, Yield, sensitivity, yield_of
from vservo_cli.reporting.markdown import LAWS_HEADING
from vservo_cli.reporting.paper import CALIBRATION_ROWS, TABLE1, TABLE2, row_params
from vservo_cli.reporting.tolerance import TOLERANCE_TARGET, TOLERANCE_TASKS, ranking

LAW_SAMPLES = 64  # the laws' Saltelli designs, fixed (the tolerance study's grow until every ST is resolved; these do not)
LAW_RUNS = 20  # feature-level runs a row and law, by default: its count within the target has an interval
LAW_SEEDS = 30_000  # their seeds: shared by the laws and the rows run for run (common random numbers),
# none shared with another block of the report


def law_rows() -> list[tuple[str, str, list[str]]]:
    """(task, row, settings): Table 1's rows and the calibration rows of Table 2's three tasks (the
    head still, as the paper's are)."""
    rows = [(name, label, sets) for label, name, sets in TABLE1]
    return rows + [(name, label, sets) for name, block in TABLE2.items() for label, sets in block
                   if label in CALIBRATION_ROWS]  # fmt: skip


def study_task(name: str, law: str) -> tol.Task:
    """The tolerance study of a task under ``law``: the report's draws, seeds and all, at LAW_SAMPLES
    base samples, with the law set."""
    return tol.make_task(name, [f"law={law}"], LAW_SAMPLES, 0, tol.SOURCES)


def law_jobs(runs: int, images: bool, yields: bool) -> dict[tuple[str, str, str], list[Job]]:
    """The section's runs by (task, row, law): each row ``runs`` times at feature level; with
    ``images`` the calibrated row ("actual") once through the image pipeline, row "images"; with
    ``yields`` each tolerance task's draws at its default tolerances (row "yield") and, for the laws
    other than the paper's (the tolerance study has its), its Saltelli design (row "sobol"): the
    study's own draws, seeds and all, with the law set."""
    jobs = {}
    for law in LAWS:
        for name, label, sets in law_rows():
            params = {**row_params(sets), "law": law}
            jobs[(name, label, law)] = [
                Job(name, {**params, "seed": LAW_SEEDS + i}, labels={"block": "laws", "task": name, "row": label,
                                                                     "law": law, "run": i})
                for i in range(runs)
            ]  # fmt: skip
            if images and label == "actual":
                jobs[(name, "images", law)] = [Job(name, params, images=True, labels={
                    "block": "laws", "task": name, "row": "actual", "law": law, "run": 0})]  # fmt: skip
        for name in TOLERANCE_TASKS if yields else ():
            t = study_task(name, law)
            draws = {"yield": t.draws("tolerances", dict.fromkeys(t.calibrations, 1.0))}
            if law != PBVS:
                draws["sobol"] = t.sobol_jobs()
            for block, js in draws.items():
                jobs[(name, block, law)] = [
                    Job(name, j.params, labels={"block": block, "task": name, "row": block, "law": law, "run": i})
                    for i, j in enumerate(js)
                ]  # fmt: skip
    return jobs


def _median(outcomes: list[Outcome], field: str) -> float:
    return statistics.median(getattr(o.path, field) for o in outcomes)


def _range(outcomes: list[Outcome], field: str) -> tuple[float, float]:
    values = [getattr(o.path, field) for o in outcomes]
    return min(values), max(values)


def median_interval(values: list[float]) -> tuple[float, float]:
    """The 95 % interval of a median, distribution-free: the order statistics between which it lies
    with at least 95 % probability (the binomial count of values below it)."""
    from scipy.stats import binom

    v, n = sorted(values), len(values)
    k = max(int(binom.ppf(0.025, n, 0.5)) - 1, 0)  # P(count ≤ k) ≤ 2.5 %: the (k+1)-th smallest bounds it
    return v[k], v[n - 1 - k]


def _nearest(outcomes: dict[str, list[Outcome]], field: str, unit: str, digits: int) -> str | None:
    """The law whose median true error (``field``) lies below every other law's, by the medians'
    intervals; None when no law's does."""
    spans = {law: median_interval([getattr(o, field) for o in runs]) for law, runs in outcomes.items()}
    best = min(spans, key=lambda law: spans[law][1])
    if all(spans[best][1] < spans[law][0] for law in spans if law != best):
        lo, hi = spans[best]
        median = statistics.median(getattr(o, field) for o in outcomes[best])
        floor = min(spans[law][0] for law in spans if law != best)
        return (f"{best.upper()} ends nearest, median {median:.{digits}f}{unit} ({lo:.{digits}f}–{hi:.{digits}f}), "
                f"the other laws' medians at least {floor:.{digits}f}{unit} (lower ends of their intervals)")  # fmt: skip
    return None


def _count(y: Yield) -> str:
    return f"{y.met}/{y.runs} ({100 * y.lo:.0f}–{100 * y.hi:.0f} %)"


def _apart(ys: dict[str, Yield]) -> list[str]:
    """Pairs of laws whose yields' intervals do not overlap, the better first."""
    out = []
    for a in LAWS:
        for b in LAWS:
            if ys[a].lo > ys[b].hi:
                out.append(f"{a.upper()} {_count(ys[a])} over {b.upper()} {_count(ys[b])}")
    return out


def law_section(outcomes: dict[tuple[str, str, str], list[Outcome]]) -> list[str]:
    """The section's lines: the rows' table, the image runs and the yields where they were made, and
    the reading."""
    target, runs_a_row = TOLERANCE_TARGET, len(outcomes[(TABLE1[0][1], TABLE1[0][0], LAWS[0])])
    md = [LAWS_HEADING, "",
          f"The paper's position-based law (PBVS, eq. (5)) beside image-based servoing (IBVS: the dots' image "
          f"coordinates, the interaction matrix of points at the current depths) and 2½-D servoing (Malis, Chaumette "
          f"and Boudet 1999: a reference point's image coordinates and log depth, and θu), each closed through the "
          f"head, the rig and the estimated joints by eq. (9) with the same gains and stopping rule. Each row: "
          f"{runs_a_row} feature-level runs, each its own noise, the laws and rows sharing the seeds run for run; "
          f"within: the runs whose true error is within {target[0]:g} mm / {target[1]:g}°, with its exact 95 % "
          f"interval; then medians over the runs of the true error and of the path measures (the target's path "
          f"beyond the straight line, its retreat from the camera, the smallest margin of a dot to the image border).",
          "", "| task | row | law | within | true error mm / ° | excess path mm | retreat mm | border px | iterations |",
          "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    yields = {}
    for name, label, _ in law_rows():
        for law in LAWS:
            runs = outcomes[(name, label, law)]
            y = yields[(name, label, law)] = yield_of(runs, target)
            md.append(
                f"| {name} | {label} | {law} | {_count(y)} | {statistics.median(o.error_mm for o in runs):.2f} / "
                f"{statistics.median(o.error_deg for o in runs):.3f} | {_median(runs, 'excess_path_mm'):.1f} | "
                f"{_median(runs, 'retreat_mm'):.1f} | {_median(runs, 'border_px'):.0f} | "
                f"{statistics.median(o.iterations for o in runs):.0f} |")  # fmt: skip
    md.append("")
    if (TABLE1[0][1], "images", LAWS[0]) in outcomes:
        md += ["Through the image pipeline (rendered frames, the real tracker and pose), the calibrated row once a law:",
               "", "| task | law | status | true error mm / ° | excess path mm | retreat mm |", "|---|---|---|---|---|---|"]  # fmt: skip
        for name in dict.fromkeys(n for n, _, _ in law_rows()):
            for law in LAWS:
                (o,) = outcomes[(name, "images", law)]
                md.append(f"| {name} | {law} | {o.status} | {o.error_mm:.2f} / {o.error_deg:.3f} | "
                          f"{o.path.excess_path_mm:.1f} | {o.path.retreat_mm:.1f} |")  # fmt: skip
        md.append("")
    tasks = [name for name in TOLERANCE_TASKS if (name, "yield", LAWS[0]) in outcomes]
    if tasks:
        md += [f"Each law's yield at the default tolerances (the tolerance study's own draws of every calibration "
               f"error, {len(outcomes[(tasks[0], 'yield', LAWS[0])])} runs a task); below, for IBVS and 2½-D, the "
               f"sources ranked by Sobol's total index over the study's Saltelli design with the law set "
               f"({LAW_SAMPLES} base samples), a rank only where the intervals part:", "",
               "| task | " + " | ".join(LAWS) + " |", "|---|" + "---|" * len(LAWS)]  # fmt: skip
    for name in tasks:
        ys = {law: yield_of(outcomes[(name, "yield", law)], target) for law in LAWS}
        yields[(name, "yield")] = ys
        md.append(f"| {name} | " + " | ".join(_count(ys[law]) for law in LAWS) + " |")
    md += ["", *_reading(outcomes, yields, tasks), ""]
    return md


def _reading(outcomes, yields, tasks: list[str]) -> list[str]:
    """What the numbers support: a law ahead of another only where the intervals part."""
    lines = []
    for name in tasks:
        apart = _apart(yields[(name, "yield")])
        lines.append(f"- {name}, at the default tolerances: " + ("; ".join(apart) if apart else
                     "the laws' yields cannot be told apart (their intervals overlap)") + ".")  # fmt: skip
    for name, label, _ in law_rows():
        apart = _apart({law: yields[(name, label, law)] for law in LAWS})
        if apart:
            lines.append(f"- {name}, {label}: " + "; ".join(apart) + ".")
    parted = len(lines) - len(tasks)
    lines.append(f"- At the paper's calibration errors, {parted} of {len(law_rows())} rows part two laws' counts within "
                 "the target; on the others the counts cannot be told apart at this many runs.")  # fmt: skip
    c = load_scenario(TABLE1[0][1]).convergence
    lines.append(f"- Where the laws end: each run stops once its believed error, averaged over {c.iterations} iterations, "
                 f"is within {c.translation_mm:g} mm / {c.rotation_deg:g}°, so a law that approaches the goal otherwise "
                 "stops at another point inside that: the medians below compare where the laws stop, not how near "
                 "each could come.")  # fmt: skip
    for output, field, unit, digits in (("translation", "error_mm", " mm", 2), ("rotation", "error_deg", "°", 3)):
        told = []
        for name, label, _ in law_rows():
            nearest = _nearest({law: outcomes[(name, label, law)] for law in LAWS}, field, unit, digits)
            if nearest:
                told.append(f"- {name}, {label}, by the true {output} error: {nearest}.")
        lines.append(f"- By the true {output} error (medians with their distribution-free 95 % intervals), one law ends "
                     f"nearest on {len(told)} of {len(law_rows())} rows" + ("." if told else "; on none do the intervals part."))  # fmt: skip
        lines += told
    for name in dict.fromkeys(n for n, _, _ in law_rows()):
        spans = {law: _range(outcomes[(name, "actual", law)], "retreat_mm") for law in LAWS}
        worst = max(LAWS, key=lambda law: spans[law][0])
        others = max(spans[law][1] for law in LAWS if law != worst)
        if spans[worst][0] > others:
            lines.append(f"- {name}, calibrated: {worst.upper()} pulls the target back from the camera by "
                         f"{spans[worst][0]:.1f}–{spans[worst][1]:.1f} mm over its runs, the other laws by at most "
                         f"{others:.1f} mm (the camera retreat of image-based laws, Chaumette 1998).")  # fmt: skip
    for name in tasks:
        for law in (law for law in LAWS if (name, "sobol", law) in outcomes):
            t = study_task(name, law)
            sens = sensitivity(t, outcomes[(name, "sobol", law)], seed=1)
            widest = max(r["ST_conf"] for r in sens)
            for output in OUTPUTS:
                lines.append(f"- {name}, {law.upper()}, the sources by ST ({output.replace('_', ' ')}; {t.samples} base "
                             f"samples, the widest interval ±{widest:.2f}): {ranking(sens, name, output, t.samples)}; "
                             "PBVS's in the tolerance study above.")  # fmt: skip
    return lines

