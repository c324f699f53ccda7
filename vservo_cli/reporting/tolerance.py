"""The tolerance study written out (sensitivity.csv, budget.csv, the histograms of the true error,
tolerance.md and tolerance.html, each budget in words), and the report's section on it."""

import math
from pathlib import Path

import numpy as np

from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.experiment.tolerance import BISECTIONS, BOTTOM, OUTPUTS, TOP, Budget, Task, true_errors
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
}  # fmt: skip


def _quantity(sigma: float, unit: str) -> str:
    value = {"%": 100 * sigma, "mm": 1e3 * sigma, "deg": math.degrees(sigma), "ms": 1e3 * sigma}.get(
        unit, sigma
    )
    return f"{value:.3g}{' ' + unit if unit and unit != '%' else unit}"


def in_words(task: Task, b: Budget, target: tuple[float, float]) -> str:
    """One budget as a sentence a team can act on."""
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
    if not b.meets:
        return (
            f"{b.source}: even a perfect calibration of it does not reach {goal} with the others at their "
            f"tolerances (p95 {b.p95[0]:.1f} mm / {b.p95[1]:.2f}°)"
        )
    if b.scale >= TOP:
        return f"{b.source}: {TOP:g}× its tolerance still reaches {goal} ({', '.join(parts)} is enough)"
    if b.scale == 0.0:
        finer = [
            f"{what} within {_quantity(BOTTOM * sigma[col], unit)}"
            for what, col, unit in SUMMARY[b.source]
            if col in sigma
        ]
        return (
            f"{b.source}: to reach {goal} it must be known better than ×{BOTTOM:g} of its tolerance "
            f"({', '.join(finer)} is not enough; a perfect one gives p95 {b.p95[0]:.1f} mm / {b.p95[1]:.2f}°)"
        )
    return f"{b.source}: to reach {goal}, {', '.join(parts)} (×{b.scale:.2g} of its tolerance)"  # fmt: skip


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
    write_csv(out / "budget.csv", ["task", "source", "tolerance_scale", "p95_translation_mm", "p95_rotation_deg"],
              [[b.task, b.source, b.scale if b.meets else None, *b.p95] for b in budgets], [], parameters)  # fmt: skip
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
        "floor": floors,
        "reading": [f"{t.name}: {in_words(t, b, target)}" for t in tasks for b in budgets if b.task == t.name],
    }  # fmt: skip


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
        f"{parameters['samples']} Saltelli base samples per task (seed {parameters['seed']}), Sobol indices "
        f"grouped by source; the budget keeps the 95th percentile within {target[0]:g} mm and {target[1]:g}° with "
        f"the other sources at their tolerances ({parameters['samples']} runs per point, common random numbers, "
        f"{BISECTIONS} bisections in a factor from {BOTTOM:g} to {TOP:g}).",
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
                                            if t.sigma(col)) for s in t.groups))  # fmt: skip
    if any(t.correlated for t in tasks):
        md += [
            "",
            "A calibration's covariance holds its random error only (the scatter of repeated calibrations: "
            "benchmarks/bench_rig_calibration.py). An error all its frames share, such as a bias of the pose "
            "estimates or an error of the intrinsics it was made with, is not in it and not drawn here.",
        ]
    return "\n".join(md) + "\n"


def _task_section(t: Task, e: np.ndarray, sens, budgets: list[Budget], floor, target) -> list[str]:
    """A task's section of tolerance.md: its errors at the tolerances, the floor, the indices and budgets."""
    hold = np.percentile(e[:, 0], 95) <= target[0] and np.percentile(e[:, 1], 95) <= target[1]
    md = [
        f"## {t.name}",
        "",
        f"At the tolerances: median {np.median(e[:, 0]):.1f} mm / {np.median(e[:, 1]):.2f}°, 95th percentile "
        f"{np.percentile(e[:, 0], 95):.1f} mm / {np.percentile(e[:, 1], 95):.2f}° — the target "
        f"{target[0]:g} mm / {target[1]:g}° {'holds' if hold else 'does not hold'}. The servo itself stops "
        f"once its own error, averaged over {t.convergence.iterations} iterations, is within "
        f"{t.convergence.translation_mm:g} mm / {t.convergence.rotation_deg:g}° (the scenario's convergence). "
        f"With every calibration perfect the 95th percentile is {floor[0]:.1f} mm / "
        f"{floor[1]:.2f}° (that stopping rule, the pixel noise and the plant): the floor under every "
        "budget below.",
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
        scale = (f"≥ {TOP:g}" if b.scale >= TOP else f"{b.scale:.2g}") if b.meets else "none"
        md.append(f"| {s} | {' | '.join(cells)} | {scale} | {b.p95[0]:.1f}, {b.p95[1]:.2f} |")
    md += [
        "",
        *[
            f"- {in_words(t, b, target)}."
            for s in ranked
            for b in budgets
            if b.task == t.name and b.source == s
        ],
        "",
    ]
    return md


TOLERANCE_TASKS = ("paper-table1", "paper-table2-trans")


TOLERANCE_TARGET = (5.0, 1.0)  # the precision the paper reports for an image to reach: 5 mm, 1°


def tolerance_section(folder: Path, samples: int, workers: int, executor: str, scheduler, progress) -> list[str]:
    """The tolerance study of TOLERANCE_TASKS into ``folder``; returns the report's section."""
    if not samples:
        return []

    tasks = [tol.make_task(name, [], samples, 0, tol.SOURCES) for name in TOLERANCE_TASKS]
    store, sens, budgets, floors = tol.study(
        tasks, folder / "results.csv", TOLERANCE_TARGET, workers, executor, scheduler, progress
    )
    parameters = {
        "scenarios": list(TOLERANCE_TASKS),
        "samples": samples,
        "seed": 0,
        "target": TOLERANCE_TARGET,
    }
    summary = write(folder, tasks, store, sens, budgets, floors, TOLERANCE_TARGET, parameters)
    md = [
        "## Tolerance budget: how rough may the calibration be?",
        "",
        f"Not in the paper: every calibration error drawn from the default tolerances (`vservo tolerance`, "
        f"feature level: projected dots, not the image pipeline; {samples} Saltelli base samples per task, "
        f"{len(store.jobs)} runs), the true error at the end. Few samples: the indices' confidence "
        "intervals are wide — read the ranking, not the decimals. Details in "
        "[tolerance/tolerance.md](tolerance/tolerance.md). With every calibration perfect the 95th percentile is "
        + ", ".join(f"{name}: {p[0]:.1f} mm / {p[1]:.2f}°" for name, p in floors.items())
        + f" — the paper scenarios' servo stops within its convergence thresholds ({tasks[0].convergence.translation_mm:g} mm"
        f" / {tasks[0].convergence.rotation_deg:g}°, averaged) and sees pixel noise: a floor under every budget.",
        "",
        "| task | p95 at the tolerances (mm, °) | source | ST translation | ST rotation | tolerance scale for 5 mm / 1° |",
        "|---|---|---|---|---|---|",
    ]
    rows = {(r["task"], r["source"], r["output"]): r["ST"] for r in sens}
    for t in tasks:
        p = summary["p95"][t.name]
        for b in sorted(
            (b for b in budgets if b.task == t.name),
            key=lambda b: -rows[(t.name, b.source, "translation_mm")],
        ):
            scale = (f"≥ {tol.TOP:g}" if b.scale >= tol.TOP else f"{b.scale:.2g}") if b.meets else "none"
            md.append(f"| {t.name} | {p[0]:.1f}, {p[1]:.2f} | {b.source} | {rows[(t.name, b.source, 'translation_mm')]:.2f} | "
                      f"{rows[(t.name, b.source, 'rotation_deg')]:.2f} | {scale} |")  # fmt: skip
    md += ["", *[f"- {line}." for line in summary["reading"]], ""]
    return md
