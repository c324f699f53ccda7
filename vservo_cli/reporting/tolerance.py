"""The tolerance study written out — sensitivity.csv, budget.csv, the histograms and yield curves of
the true error, tolerance.md and tolerance.html — and the report's section: the decision in words,
every figure with its interval, a rank only where the intervals part."""

import math
from pathlib import Path

from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.tolerance import BOTTOM, OUTPUTS, TOP, Row, Study, Task, true_errors
from vservo_cli.io.atomic import write_meta, write_text
from vservo_cli.io.tables import write_csv
from vservo_cli.reporting.figures import plot_histograms, plot_yield
from vservo_cli.reporting.markdown import markdown_to_html
from vservo_cli.reporting.repeats import floor_check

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
    "water": [("the water's index", "errors.housing.medium_index", ""), ("its salinity", "errors.housing.salinity", "‰"),
              ("its temperature", "errors.housing.temperature", "°C")],
}



FLOOR_CAUSES = {  # what each floor row removes: how it ran, and the cause it takes away
    "floor-no-noise": ("without pixel noise", "the pixel noise"),
    "floor-ideal-plant": ("with an ideal plant (no gain error, dead band, lag, delay or noise)", "the plant"),
    "floor-strict-stop": ("with a stopping rule ten times tighter", "the stopping rule"),
}
SENSITIVITY_COLUMNS = ["task", "source", "output", "S1", "S1_conf", "ST", "ST_conf", "S1_lo", "S1_hi", "ST_lo", "ST_hi"]
BUDGET_COLUMNS = [
    "task", "kind", "source", "setting", "tolerance_scale", "p95_translation_mm", "p95_rotation_deg",
    "p95_translation_mm_lo", "p95_translation_mm_hi", "p95_rotation_deg_lo", "p95_rotation_deg_hi",
    "yield", "yield_lo", "yield_hi", "tolerance_scale_lo", "tolerance_scale_hi", "runs", "note",
]  # fmt: skip


def _quantity(sigma: float, unit: str) -> str:
    value = {"%": 100 * sigma, "mm": 1e3 * sigma, "deg": math.degrees(sigma), "ms": 1e3 * sigma}.get(unit, sigma)
    return f"{value:.3g}{' ' + unit if unit and unit != '%' else unit}"


def _p95(r: Row) -> str:
    (tl, th), (rl, rh) = r.interval
    return f"p95 {r.p95[0]:.1f} mm ({tl:.1f}–{th:.1f}) / {r.p95[1]:.2f}° ({rl:.2f}–{rh:.2f}), {r.runs} runs"


def _yield(y) -> str:
    return f"{100 * y.value:.0f} % ({100 * y.lo:.0f}–{100 * y.hi:.0f} %, {y.met} of {y.runs} runs)"


def _scale(k: float | None) -> str:
    """A scale factor: ×0.85, ≥ ×4 (the top of the range), < ×1/64 (its bottom), ? (not bracketed)."""
    return ("?" if k is None else f"≥ ×{TOP:g}" if k == math.inf else f"< ×1/{1 / BOTTOM:g}" if k == 0
            else f"×{k:.2g}")  # fmt: skip


def physical(task: Task, source: str, k: float) -> str:
    """A source's tolerances times ``k``, in their units: "the focal length within ±0.9 %"."""
    parts = [f"{what} within ±{_quantity(k * task.sigma(col), unit)}" for what, col, unit in SUMMARY[source]
             if task.sigma(col)]  # fmt: skip
    return ", ".join(parts) or source


def ranking(sens: list[dict], task: str, output: str, samples: int) -> str:
    """The sources by ST, a rank stated only where the intervals part, every pair compared: a source
    whose 95 % interval meets that of any source of an earlier tier joins that tier (and every tier
    between), so each ">" holds between every member of the tiers it separates."""
    rows = sorted((r for r in sens if r["task"] == task and r["output"] == output), key=lambda r: -r["ST"])
    tiers: list[list[dict]] = []
    for r in rows:
        lo, hi = _interval(r)
        meets = [i for i, tier in enumerate(tiers) if any(_interval(m)[0] <= hi and lo <= _interval(m)[1] for m in tier)]
        if meets:
            tiers[meets[0]:] = [[m for tier in tiers[meets[0]:] for m in tier] + [r]]
        else:
            tiers.append([r])
    words = []
    for tier in tiers:
        names = ", ".join(f"{r['source']} {r['ST']:.2f} ({_interval(r)[0]:.2f}–{_interval(r)[1]:.2f})" for r in tier)
        words.append(names if len(tier) == 1 else f"({names}: cannot be told apart at {samples} samples)")
    return " > ".join(words)


def _interval(r: dict) -> tuple[float, float]:
    return (r["ST_lo"], r["ST_hi"]) if "ST_lo" in r else (r["ST"] - r["ST_conf"], r["ST"] + r["ST_conf"])


def reading(t: Task, s: Study) -> list[str]:
    """The decision for a task, in sentences computed from the numbers: the floor and what limits it,
    the yield at the tolerances, each source's budget, the allocation and its confirmation."""
    goal = f"{s.target[0]:g} mm / {s.target[1]:g}°"
    floor = s.of(t.name, "floor")
    meets = s.floor_meets[t.name]
    out = [f"with every calibration perfect (the floor) the {_p95(floor)}: {goal} "
           + ("holds" if meets else "**does not hold**; no calibration can reach it")]  # fmt: skip
    removed = [(kind, s.of(t.name, kind)) for kind in FLOOR_CAUSES]
    lower = [k for k, r in removed if r.interval[0][1] < floor.interval[0][0] or r.interval[1][1] < floor.interval[1][0]]
    out.append("what limits the floor: " + (f"{' and '.join(FLOOR_CAUSES[k][1] for k in lower)} (removed, the floor "
               "falls below its interval; the table below)" if lower else
               f"no one cause (none removed takes the floor below its interval at {floor.runs} runs)"))  # fmt: skip
    y = s.of(t.name, "yield", "all")
    out.append(f"at today's tolerances {_yield(y.yield_)} of rough systems are within {goal} ({_p95(y)})")
    compensated = s.of(t.name, "compensated-floor")
    if compensated is not None:
        searched = ", ".join(f"{k} {lo:g}–{hi:g}" for k, (lo, hi, _) in t.compensators.items())
        if s.floor_meets[t.name]:
            under = next(r for r in s.rows if r.task == t.name and r.kind == "yield" and r.setting)
            out.append(f"with the compensators searched ({searched}), the setting {compensated.setting} brings the "
                       f"floor within {goal}: {_p95(compensated)} ({compensated.note}); the budgets below hold "
                       f"under it, and at today's tolerances under it {_yield(under.yield_)} are within {goal}")  # fmt: skip
        else:
            out.append(f"with the compensators searched ({searched}), no setting brings the floor within {goal}: "
                       f"the lowest, {_p95(compensated)}, with {compensated.setting}")  # fmt: skip
    elif not meets:
        out.append("no compensator is declared (a scenario's `compensators:`, or --compensate KEY=LO:HI) to search")
    if any(r.task == t.name and r.kind == "source" for r in s.rows):
        out.append(f"each source's budget, alone (the others perfect), is in the table below: the scale of its "
                   f"tolerance at which the p95 reaches {goal}, with the scales where the p95's interval does, in "
                   "its physical units")  # fmt: skip
    alloc = [r for r in s.rows if r.task == t.name and r.kind == "allocation"]
    confirm = next((r for r in alloc if r.source == "all"), None)
    if confirm is not None and confirm.yield_ is not None:
        verdict = "met" if confirm.note == "met" else "**does not hold**"
        out.append(f"the allocation for a yield of {100 * s.yield_target:g} % (its scales in the table below), "
                   f"confirmed by {confirm.runs} fresh runs: yield {_yield(confirm.yield_)}, the yield target "
                   f"{verdict}")  # fmt: skip
    elif alloc:
        out.append(f"no allocation: {alloc[0].note}")
    return out


def decision_table(t: Task, s: Study) -> list[str]:
    """budget.csv's rows of a task as a table: the floors, the yields, each source's budget and the
    allocation, each scale with its physical units and each figure with its interval."""
    md = ["| row | scale of the tolerance (95 %) | in its units | p95 mm (95 %) | p95 ° (95 %) | yield (95 %) |",
          "|---|---|---|---|---|---|"]  # fmt: skip
    words = {"floor": "floor: every calibration perfect", "yield": "today's tolerances",
             "compensated-floor": "floor, compensated", **{k: f"floor {v[0]}" for k, v in FLOOR_CAUSES.items()}}
    for r in (r for r in s.rows if r.task == t.name):
        what = words.get(r.kind, f"{r.kind}: {r.source or 'none, ' + r.note}") + (f" ({r.setting})" if r.setting else "")
        lo, hi = r.scale_interval
        scale = "" if r.scale is None or r.kind.startswith("floor") or r.kind == "compensated-floor" else (
            _scale(r.scale) + (f" ({_scale(lo)} – {_scale(hi)})" if r.kind == "source" else ""))
        units = ("tighter than " if r.scale == 0 else "") + physical(t, r.source, min(max(r.scale, BOTTOM), TOP)) \
            if r.kind in ("source", "allocation") and r.source in SUMMARY and r.scale is not None else ""  # fmt: skip
        (tl, th), (rl, rh) = r.interval
        p = (f"{r.p95[0]:.1f} ({tl:.1f}–{th:.1f}) | {r.p95[1]:.2f} ({rl:.2f}–{rh:.2f})" if r.runs else " | ")
        md.append(f"| {what} | {scale} | {units} | {p} | {_yield(r.yield_) if r.yield_ else ''} |")
    return [*md, ""]


def write(out, tasks: list[Task], s: Study, parameters: dict) -> dict:
    """sensitivity.csv, budget.csv, the histograms, the yield curves, tolerance.md and tolerance.html;
    returns the summary."""
    out = Path(out)
    write_meta(s.store.path, [], parameters)
    write_csv(out / "sensitivity.csv", SENSITIVITY_COLUMNS, [[r[k] for k in SENSITIVITY_COLUMNS] for r in s.sensitivity],
              [], parameters)  # fmt: skip
    write_csv(out / "budget.csv", BUDGET_COLUMNS, [_budget_cells(r) for r in s.rows], [], parameters)
    errors = {t.name: true_errors([s.store.outcome(j) for j in t.draws("tolerances", dict.fromkeys(t.calibrations, 1.0))])
              for t in tasks}  # fmt: skip
    plot_histograms(errors, s.target, out / "plots" / "errors.png")
    for t in tasks:
        curves = {"today's tolerances": errors[t.name]}
        if t.name in s.confirmations:
            curves["the allocation"] = true_errors([s.store.outcome(j) for j in s.confirmations[t.name]])
        plot_yield(curves, s.target, f"{t.name}: the true error's distribution", out / "plots" / f"yield-{t.name}.png")
    md = _markdown(tasks, s, parameters)
    write_text(out / "tolerance.md", md)
    write_text(out / "tolerance.html", markdown_to_html(md, out, "vservo tolerance"))
    return {
        "tasks": [t.name for t in tasks],
        "runs": len(s.store.jobs),
        "floor": {t.name: list(s.of(t.name, "floor").p95) for t in tasks},
        "yield": {t.name: s.of(t.name, "yield", "all").yield_.value for t in tasks},
        "samples": {t.name: t.samples for t in tasks},
        "reading": [f"{t.name}: {line}" for t in tasks for line in reading(t, s)],
    }


def _budget_cells(r: Row) -> list:
    y = r.yield_
    return [r.task, r.kind, r.source, r.setting, r.scale, *r.p95, *r.interval[0], *r.interval[1],
            *((y.value, y.lo, y.hi) if y else (None,) * 3), *r.scale_interval, r.runs, r.note]  # fmt: skip


def _origin(task: Task, source: str) -> str:
    c = task.correlated.get(source)
    return f" (from {c.origin}, correlated)" if c else " (the scenario's tolerances)"


def _markdown(tasks: list[Task], s: Study, parameters: dict) -> str:
    target = s.target
    md = [
        "# vservo tolerance — how rough may the calibration be?",
        "",
        "Each run draws every error from the scenario's tolerances (normal, σ as below) and its own noise, and runs "
        "the task in closed loop at feature level (projected dots, not the image pipeline); its error is the true "
        f"one at the end (true arm, true e_M_o), not the odometry's. Saltelli base samples per task: "
        f"{', '.join(f'{t.name} {t.samples}' for t in tasks)} (seed {parameters['seed']}; from {parameters['samples']}, "
        f"doubled while an ST's 95 % interval was wider than ±{tol.HALF_WIDTH:g}, up to "
        f"{parameters.get('max_samples') or parameters['samples']}); the noise (each run's pixel and plant noise) "
        "is a source of the design like the calibrations. Each index carries its 95 % percentile-bootstrap "
        "interval, a rank is stated only where the intervals part. The floor (every calibration perfect), "
        "the floor with one cause removed, and the tolerances' yield each come from draws of their own "
        f"({tasks[0].runs} runs, each its own noise); each p95 with its distribution-free 95 % interval, each "
        "yield with its exact one. A source's budget is its inverse sensitivity: the scale of its tolerance at "
        f"which, alone (the others perfect), the p95 reaches {target[0]:g} mm / {target[1]:g}°. The allocation "
        "shares what the floor leaves among the sources by their costs and is confirmed by "
        f"{tol.CONFIRMATION_RUNS} fresh runs.",
        "",
    ]
    for t in tasks:
        md += [f"## {t.name}", "", f"![yield](plots/yield-{t.name}.png)", ""]
        md += [f"- {line}." for line in reading(t, s)]
        md += ["", *[f"- Ranking by ST ({o.replace('_', ' ')}): {ranking(s.sensitivity, t.name, o, t.samples)}." for o in OUTPUTS], ""]
        md += ["| source | S1 translation | ST translation | S1 rotation | ST rotation |", "|---|---|---|---|---|"]
        rows = {(r["source"], r["output"]): r for r in s.sensitivity if r["task"] == t.name}
        for src in sorted(t.groups, key=lambda x: -rows[(x, "translation_mm")]["ST"]):
            cells = [f"{rows[(src, o)][k]:.2f} ({rows[(src, o)][k + '_lo']:.2f}–{rows[(src, o)][k + '_hi']:.2f})"
                     for o in OUTPUTS for k in ("S1", "ST")]  # fmt: skip
            md.append(f"| {src} | {' | '.join(cells)} |")
        md += ["", *decision_table(t, s)]
    md += ["## Tolerances used (σ)", ""]
    for t in tasks:
        md.append(f"- **{t.name}**: " + "; ".join(
            f"{src}{_origin(t, src)}: " + ", ".join(f"{what} {_quantity(t.sigma(col), unit)}" for what, col, unit in SUMMARY[src]
                                              if t.sigma(col)) for src in t.calibrations))  # fmt: skip
    if any(t.correlated for t in tasks):
        md += [
            "",
            "A calibration's covariance holds its random error only (the scatter of repeated calibrations: "
            "benchmarks/bench_rig_calibration.py). An error all its frames share, such as a bias of the pose "
            "estimates or an error of the intrinsics it was made with, is not in it and not drawn here.",
        ]
    return "\n".join(md) + "\n"


TOLERANCE_TASKS = ("paper-table1", "paper-table2-trans")
TOLERANCE_TARGET = (5.0, 1.0)  # the precision the paper reports for an image to reach: 5 mm, 1°
TOLERANCE_CAP = 1024  # the report's largest design, which the compiled loop makes affordable (say the N)


def tolerance_section(
    folder: Path, samples: int, workers: int, executor: str, scheduler, progress, images: dict | None = None
) -> list[str]:
    """The tolerance study of TOLERANCE_TASKS into ``folder`` (from ``samples`` base samples, grown
    up to TOLERANCE_CAP while an ST interval is wider than ±HALF_WIDTH); returns the report's
    section: the decision for each task, led by its plot, with the study's sizes, and its floor
    checked against ``images``, each task's image-pipeline runs with every calibration perfect."""
    if not samples:
        return []
    tasks = [tol.make_task(name, [], samples, 0, tol.SOURCES) for name in TOLERANCE_TASKS]
    cap = max(samples, TOLERANCE_CAP)
    s = tol.study(tasks, folder / "results.csv", TOLERANCE_TARGET, workers, executor, scheduler, progress, cap)
    parameters = {"scenarios": list(TOLERANCE_TASKS), "samples": samples, "max_samples": cap, "seed": 0,
                  "target": TOLERANCE_TARGET}  # fmt: skip
    write(folder, tasks, s, parameters)
    widest = max(r["ST_conf"] for r in s.sensitivity)
    md = [
        "## Tolerance budget: how rough may the calibration be?",
        "",
        "Not in the paper: every calibration error drawn from the default tolerances (`vservo tolerance`, feature "
        "level: projected dots, not the image pipeline, with the centroid noise fitted to its tracker (see "
        "\"Fitted\")), each run its own noise, the true error at the end; "
        + ", ".join(f"{t.name} {t.samples} Saltelli base samples" for t in tasks)
        + f", each Monte Carlo figure from {tasks[0].runs} runs of its own ({len(s.store.jobs)} runs in all). "
        + (f"Every ST is known within ±{tol.HALF_WIDTH:g} (95 %)." if widest <= tol.HALF_WIDTH else
           f"At this size (the report's cap, {cap}) the widest ST interval is ±{widest:.2f}, wider than the "
           f"±{tol.HALF_WIDTH:g} asked: a rank is stated only between sources whose intervals part.")
        + " Details in [tolerance/tolerance.md](tolerance/tolerance.md).",
        "",
    ]  # fmt: skip
    for t in tasks:
        md += [f"### {t.name}", "", f"![yield](tolerance/plots/yield-{t.name}.png)", ""]
        md += [f"- {line}." for line in reading(t, s)]
        md += [f"- {line}." for line in (floor_check(images[t.name], s.of(t.name, "floor")) if images else [])]
        md += [f"- Ranking by ST ({o.replace('_', ' ')}): {ranking(s.sensitivity, t.name, o, t.samples)}." for o in OUTPUTS]
        md += ["", *decision_table(t, s)]
    return md
