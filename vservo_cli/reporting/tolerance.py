"""The tolerance study written out (sensitivity.csv, budget.csv, the histograms of the true error,
tolerance.md and tolerance.html, each budget in words), and the report's section on it."""

import math
from pathlib import Path

import numpy as np

from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.experiment.tolerance import (
    BISECTIONS,
    BOTTOM,
    NEGLIGIBLE,
    OUTPUTS,
    TOP,
    Budget,
    Task,
    true_errors,
)
from vservo_cli.io.atomic import write_meta, write_text
from vservo_cli.io.tables import write_csv
from vservo_cli.reporting.figures import plot_histograms
from vservo_cli.reporting.markdown import markdown_to_html

SUMMARY = {  # what a source's budget means, in words: the entries its scale factor applies to
    "camera": [("the focal length", "errors.camera.px", "%"), ("the aspect ratio", "errors.camera.aspect", "%"),
               ("u0, v0", "errors.camera.u0", "%"), ("k1", "errors.camera.distortion.0", "")],
    "head": [("the camera's mounting", "errors.head.tilt_M_c.thetau.0", "deg"), ("the encoders' zeros", "errors.head.pan_offset", "deg")],
    "rig": [("pt_M_m", "errors.rig.pt_M_m.t.0", "mm"), ("pt_M_m", "errors.rig.pt_M_m.thetau.0", "deg"),
            ("e_M_o", "errors.rig.e_M_o.t.0", "mm"), ("e_M_o", "errors.rig.e_M_o.thetau.0", "deg")],
    "arm": [("each joint's placement", "errors.arm.origins.0.t.0", "mm"), ("each joint's placement", "errors.arm.origins.0.thetau.0", "deg"),
            ("each joint's zero", "errors.arm.offsets.0", "")],
    "target": [("each dot", "errors.target.offsets.0.0", "mm"), ("the print's scale", "errors.target.scale", "%")],
    "latency": [("the latency", "errors.latency", "ms")],
    "plant": [("each joint's velocity gain", "plant.gains.0", "%")],
    "housing": [("the port's distance", "errors.housing.distance", "mm"), ("its tilt", "errors.housing.normal.0", "deg"),
                ("the dome's centre", "errors.housing.offset.0", "mm")],
    "water": [("the water's index", "errors.housing.medium_index", "")],
}


def _quantity(sigma: float, unit: str) -> str:
    value = {"%": 100 * sigma, "mm": 1e3 * sigma, "deg": math.degrees(sigma), "ms": 1e3 * sigma}.get(
        unit, sigma
    )
    return f"{value:.3g}{' ' + unit if unit and unit != '%' else unit}"


def scale_cell(b: Budget) -> str:
    """A budget's factor as a table cell: the factor, ``≥ TOP``, ``none``, or why none was searched."""
    if b.why:
        return {"floor": "none (the floor misses)", "negligible": "not searched"}[b.why]
    return (f"≥ {TOP:g}" if b.scale >= TOP else f"{b.scale:.2g}") if b.meets else "none"


def _p95_text(b: Budget) -> str:
    (tl, th), (rl, rh) = b.interval
    return f"p95 {b.p95[0]:.1f} mm ({tl:.1f}–{th:.1f}) / {b.p95[1]:.2f}° ({rl:.2f}–{rh:.2f})"


def floor_words(task: Task, floor_budget: Budget, target: tuple[float, float], noise_px: float) -> str:
    """Why a task has no budget: its floor misses the target, and what is left there."""
    return (
        f"no calibration's budget reaches {target[0]:g} mm / {target[1]:g}°: with every calibration perfect the "
        f"{_p95_text(floor_budget)} is already above it. What is left is no calibration's: the pixel noise "
        f"({noise_px:g} px), the plant's own imperfections, and the servo's stopping rule (its believed error "
        f"within {task.convergence.translation_mm:g} mm / {task.convergence.rotation_deg:g}°, averaged over "
        f"{task.convergence.iterations} iterations)"
    )


def in_words(task: Task, b: Budget, target: tuple[float, float]) -> str:
    """One budget as a sentence a team can act on, its 95th percentiles with their intervals."""
    sigma = {col: task.sigma(col) for _, col, _ in SUMMARY[b.source] if task.sigma(col)}
    parts = [
        f"{what} within {_quantity(b.scale * sigma[col], unit)}"
        for what, col, unit in SUMMARY[b.source]
        if col in sigma
    ]
    source = task.correlated.get(b.source)
    if source and source.count and b.meets and 0 < b.scale < 1:  # σ shrinks as 1/√n
        parts.append(
            f"about {math.ceil(source.count / b.scale**2)} {'images' if b.source == 'camera' else 'poses'} instead of {source.count}"
        )
    goal = f"{target[0]:g} mm / {target[1]:g}°"
    if b.why == "negligible":
        verdict = "reach" if b.meets else "do not reach"
        return (f"{b.source}: not what limits it (its ST stays below {NEGLIGIBLE:g}; not searched); at the "
                f"tolerances the runs {verdict} {goal} ({_p95_text(b)})")
    if not b.meets:
        return (
            f"{b.source}: even a perfect calibration of it does not reach {goal} with the others at their "
            f"tolerances ({_p95_text(b)})"
        )
    if b.scale >= TOP:
        return f"{b.source}: {TOP:g}× its tolerance still reaches {goal} ({', '.join(parts)} is enough; {_p95_text(b)})"
    if b.scale == 0.0:
        finer = [
            f"{what} within {_quantity(BOTTOM * sigma[col], unit)}"
            for what, col, unit in SUMMARY[b.source]
            if col in sigma
        ]
        return (
            f"{b.source}: to reach {goal} it must be known better than ×{BOTTOM:g} of its tolerance "
            f"({', '.join(finer)} is not enough; a perfect one gives {_p95_text(b)})"
        )
    return f"{b.source}: to reach {goal}, {', '.join(parts)} (×{b.scale:.2g} of its tolerance; {_p95_text(b)})"


def ranking(sens: list[dict], task: str, output: str, samples: int) -> str:
    """The sources by ST, a rank stated only where the intervals part: each tier holds the sources
    whose 95 % intervals overlap the tier's first, which cannot be told apart at these samples."""
    rows = sorted((r for r in sens if r["task"] == task and r["output"] == output), key=lambda r: -r["ST"])
    tiers: list[list[dict]] = []
    for r in rows:
        if tiers and r["ST"] + r["ST_conf"] >= tiers[-1][0]["ST"] - tiers[-1][0]["ST_conf"]:
            tiers[-1].append(r)
        else:
            tiers.append([r])
    words = []
    for tier in tiers:
        names = ", ".join(f"{r['source']} {r['ST']:.2f} ± {r['ST_conf']:.2f}" for r in tier)
        words.append(names if len(tier) == 1 else f"({names}: cannot be told apart at {samples} samples)")
    return " > ".join(words)


def write(
    out, tasks: list[Task], store: ResultStore, sens, budgets: list[Budget], floors, target, parameters: dict
) -> dict:
    """sensitivity.csv, budget.csv, the histograms, tolerance.md and tolerance.html; returns the summary."""

    out = Path(out)
    write_meta(store.path, [], parameters)
    write_csv(
        out / "sensitivity.csv",
        ["task", "source", "output", "S1", "S1_conf", "ST", "ST_conf"],
        [[r[k] for k in ("task", "source", "output", "S1", "S1_conf", "ST", "ST_conf")] for r in sens],
        [],
        parameters,
    )
    write_csv(out / "budget.csv", ["task", "source", "tolerance_scale", "p95_translation_mm", "p95_rotation_deg",
                                   "p95_translation_mm_lo", "p95_translation_mm_hi", "p95_rotation_deg_lo",
                                   "p95_rotation_deg_hi", "not_searched"],
              [[b.task, b.source, b.scale if b.meets else None, *b.p95, *b.interval[0], *b.interval[1], b.why or None]
               for b in budgets], [], parameters)
    errors = {t.name: true_errors([store.outcome(j) for j in t.sobol_jobs()]) for t in tasks}
    plot_histograms(errors, target, out / "plots" / "errors.png")
    md = _markdown(tasks, errors, sens, budgets, floors, target, parameters)
    write_text(out / "tolerance.md", md)
    write_text(out / "tolerance.html", markdown_to_html(md, out, "vservo tolerance"))
    failed = {t.name: sum(not store.outcome(j).converged for j in t.sobol_jobs()) for t in tasks}
    return {
        "tasks": [t.name for t in tasks],
        "runs": len(store.jobs),
        "p95": {name: [float(np.percentile(e[:, 0], 95)), float(np.percentile(e[:, 1], 95))] for name, e in errors.items()},
        "not_converged": failed,
        "floor": {name: list(f[0]) for name, f in floors.items()},
        "samples": {t.name: t.samples for t in tasks},
        "reading": [f"{t.name}: {line}" for t in tasks for line in reading(t, budgets, target)],
    }


def reading(t: Task, budgets: list[Budget], target) -> list[str]:
    """A task's budgets in words: one sentence when its floor misses the target, else one a source."""
    own = [b for b in budgets if b.task == t.name]
    if own and all(b.why == "floor" for b in own):
        return [floor_words(t, own[0], target, load_scenario(t.scenario, t.sets).pixel_noise)]
    return [in_words(t, b, target) for b in own]


def _origin(task: Task, source: str) -> str:
    c = task.correlated.get(source)
    return f" (from {c.origin}, correlated)" if c else " (the scenario's tolerances)"


def _markdown(tasks, errors, sens, budgets, floors, target, parameters) -> str:
    md = [
        "# vservo tolerance — how rough may the calibration be?",
        "",
        f"Each run draws every error from the scenario's tolerances (normal, σ as below) and runs the task in "
        f"closed loop, feature level (projected dots with the scenario's pixel noise, not the image pipeline); "
        f"its error is the true one at the end (true arm, true e_M_o), not the odometry's. "
        f"Saltelli base samples per task: {', '.join(f'{t.name} {t.samples}' for t in tasks)} (seed "
        f"{parameters['seed']}; from {parameters['samples']}, doubled while an ST's 95 % interval was wider than "
        f"±{tol.HALF_WIDTH:g}, up to {parameters.get('max_samples') or parameters['samples']}); Sobol indices grouped "
        f"by source, each ± its 95 % bootstrap interval, a rank stated only where the intervals part. The budget "
        f"keeps the 95th percentile within {target[0]:g} mm and {target[1]:g}° with the other sources at their "
        f"tolerances ({parameters.get('budget_runs', tol.BUDGET_RUNS)} runs per point, common random numbers, each p95 with its 95 % interval "
        f"from the order statistics; {BISECTIONS} bisections in a factor from {BOTTOM:g} to {TOP:g}); the floor, "
        "every calibration perfect, first: when it misses the target no budget can reach it, and none is "
        f"searched; nor for a source whose ST interval stays below {tol.NEGLIGIBLE:g}.",
        "",
        "![errors](plots/errors.png)",
        "",
    ]
    for t in tasks:
        md += _task_section(t, errors[t.name], sens, budgets, floors[t.name], target)
    md += ["## Tolerances used (σ)", ""]
    for t in tasks:
        md.append(f"- **{t.name}**: " + "; ".join(
            f"{s}{_origin(t, s)}: " + ", ".join(f"{what} {_quantity(t.sigma(col), unit)}" for what, col, unit in SUMMARY[s]
                                            if t.sigma(col)) for s in t.groups))
    if any(t.correlated for t in tasks):
        md += [
            "",
            "A calibration's covariance holds its random error only (the scatter of repeated calibrations: "
            "benchmarks/bench_rig_calibration.py). An error all its frames share, such as a bias of the pose "
            "estimates or an error of the intrinsics it was made with, is not in it and not drawn here.",
        ]
    return "\n".join(md) + "\n"


def _task_section(t: Task, e: np.ndarray, sens, budgets: list[Budget], floor, target) -> list[str]:
    """A task's section of tolerance.md: the floor first, its errors at the tolerances, the indices
    with their intervals and the ranking they support, and the budgets."""
    (fp, (ft, fr)) = floor
    floor_meets = tol.within(fp, target)
    hold = tol.within((np.percentile(e[:, 0], 95), np.percentile(e[:, 1], 95)), target)
    md = [
        f"## {t.name}",
        "",
        f"The floor, every calibration perfect: p95 {fp[0]:.1f} mm ({ft[0]:.1f}–{ft[1]:.1f}) / {fp[1]:.2f}° "
        f"({fr[0]:.2f}–{fr[1]:.2f}) — the target {target[0]:g} mm / {target[1]:g}° "
        f"{'is within reach' if floor_meets else '**is out of reach of any calibration**'}. The servo stops once "
        f"its own error, averaged over {t.convergence.iterations} iterations, is within "
        f"{t.convergence.translation_mm:g} mm / {t.convergence.rotation_deg:g}° (the scenario's convergence); "
        "that stopping rule, the pixel noise and the plant are what the floor holds.",
        "",
        f"At the tolerances ({t.samples} base samples): median {np.median(e[:, 0]):.1f} mm / "
        f"{np.median(e[:, 1]):.2f}°, 95th percentile {np.percentile(e[:, 0], 95):.1f} mm / "
        f"{np.percentile(e[:, 1], 95):.2f}° — the target {'holds' if hold else 'does not hold'}.",
        "",
        *[f"- Ranking by ST ({o.replace('_', ' ')}): {ranking(sens, t.name, o, t.samples)}." for o in OUTPUTS],
        "",
        "| source | S1 translation | ST translation | S1 rotation | ST rotation | tolerance scale for the target | p95 there (mm, °) |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = {(r["source"], r["output"]): r for r in sens if r["task"] == t.name}
    ranked = sorted(t.groups, key=lambda s: -rows[(s, "translation_mm")]["ST"])
    for s in ranked:
        b = next(b for b in budgets if b.task == t.name and b.source == s)
        cells = [
            f"{rows[(s, o)][k]:.2f} ± {rows[(s, o)][k + '_conf']:.2f}"
            for o in OUTPUTS
            for k in ("S1", "ST")
        ]
        md.append(f"| {s} | {' | '.join(cells)} | {scale_cell(b)} | {b.p95[0]:.1f}, {b.p95[1]:.2f} |")
    md += ["", *[f"- {line}." for line in reading(t, budgets, target)], ""]
    return md


TOLERANCE_TASKS = ("paper-table1", "paper-table2-trans")


TOLERANCE_TARGET = (5.0, 1.0)  # the precision the paper reports for an image to reach: 5 mm, 1°


TOLERANCE_CAP = 64  # the report's largest design: its runs fit the report's few minutes (say the N)


def tolerance_section(folder: Path, samples: int, workers: int, executor: str, scheduler, progress) -> list[str]:
    """The tolerance study of TOLERANCE_TASKS into ``folder`` (from ``samples`` base samples, grown
    up to TOLERANCE_CAP while an ST interval is wider than ±HALF_WIDTH); returns the report's section."""
    if not samples:
        return []

    tasks = [tol.make_task(name, [], samples, 0, tol.SOURCES) for name in TOLERANCE_TASKS]
    cap = max(samples, TOLERANCE_CAP)
    store, sens, budgets, floors = tol.study(
        tasks, folder / "results.csv", TOLERANCE_TARGET, workers, executor, scheduler, progress, cap
    )
    parameters = {
        "scenarios": list(TOLERANCE_TASKS),
        "samples": samples,
        "max_samples": cap,
        "seed": 0,
        "target": TOLERANCE_TARGET,
    }
    summary = write(folder, tasks, store, sens, budgets, floors, TOLERANCE_TARGET, parameters)
    widest = max(r["ST_conf"] for r in sens)
    resolved = widest <= tol.HALF_WIDTH
    md = [
        "## Tolerance budget: how rough may the calibration be?",
        "",
        "Not in the paper: every calibration error drawn from the default tolerances (`vservo tolerance`, "
        "feature level: projected dots, not the image pipeline), the true error at the end; "
        + ", ".join(f"{t.name} {t.samples} Saltelli base samples" for t in tasks)
        + f" ({len(store.jobs)} runs in all). "
        + (f"Every ST is known within ±{tol.HALF_WIDTH:g} (95 %)." if resolved else
           f"At this size (the report's cap, {cap}) the widest ST interval is ±{widest:.2f}, wider than the "
           f"±{tol.HALF_WIDTH:g} asked: a rank is stated only between sources whose intervals part, and "
           "`vservo tolerance --max-samples` grows the design further.")
        + " Details in [tolerance/tolerance.md](tolerance/tolerance.md). The floor first, every calibration "
        "perfect: "
        + ", ".join(f"{name}: p95 {f[0][0]:.1f} mm ({f[1][0][0]:.1f}–{f[1][0][1]:.1f}) / {f[0][1]:.2f}° "
                    f"({f[1][1][0]:.2f}–{f[1][1][1]:.2f})" for name, f in floors.items())
        + f" — what the servo's stopping rule ({tasks[0].convergence.translation_mm:g} mm / "
        f"{tasks[0].convergence.rotation_deg:g}°, averaged), the pixel noise and the plant leave.",
        "",
        *[f"- {t.name}, ranking by ST ({o.replace('_', ' ')}): {ranking(sens, t.name, o, t.samples)}."
          for t in tasks for o in OUTPUTS],
        "",
        "| task | p95 at the tolerances (mm, °) | source | ST translation | ST rotation | tolerance scale for 5 mm / 1° |",
        "|---|---|---|---|---|---|",
    ]
    rows = {(r["task"], r["source"], r["output"]): r for r in sens}
    for t in tasks:
        p = summary["p95"][t.name]
        for b in sorted(
            (b for b in budgets if b.task == t.name),
            key=lambda b: -rows[(t.name, b.source, "translation_mm")]["ST"],
        ):
            st = [rows[(t.name, b.source, o)] for o in OUTPUTS]
            md.append(f"| {t.name} | {p[0]:.1f}, {p[1]:.2f} | {b.source} | {st[0]['ST']:.2f} ± {st[0]['ST_conf']:.2f} | "
                      f"{st[1]['ST']:.2f} ± {st[1]['ST_conf']:.2f} | {scale_cell(b)} |")
    md += ["", *[f"- {line}." for line in summary["reading"]], ""]
    return md
