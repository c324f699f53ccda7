"""Tables, plots and reports: the paper's Figs. 6 and 7 for a run, and the suite's report."""

import math
from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.core.names import CONVERGED, FEATURES, IMAGES, UNREACHABLE
from vservo_cli.io.atomic import write_bytes

AXES = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")


def _figure(rows: int, cols: int, size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(rows, cols, figsize=size, constrained_layout=True)


def _save(plt, fig, path: Path) -> None:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


def plot_fig6(result, path: Path, title: str = "") -> None:
    """Fig. 6's four panels over time: (a) the error P − P_d, (b) the control law (V, Ω), (c) the
    translation achieved (mm) and (d) the rotation achieved (deg), with the desired values dashed."""
    plt, fig, ax = _figure(2, 2, (10, 6.5))
    series = result.series
    t, e, v = np.array(series.t), np.array(series.error), np.array(series.twist)
    labels = ("x", "y", "z")
    for i in range(3):
        ax[0, 0].plot(t, 1e3 * e[:, i], label=f"T{labels[i]} (mm)")
        ax[0, 0].plot(t, np.degrees(e[:, 3 + i]), "--", label=f"θu{labels[i]} (deg)")
        ax[0, 1].plot(t, 1e3 * v[:, i], label=f"V{labels[i]} (mm/s)")
        ax[0, 1].plot(t, np.degrees(v[:, 3 + i]), "--", label=f"Ω{labels[i]} (deg/s)")
    progress = np.array(result.progress)
    for i in range(3):
        ax[1, 0].plot(t, progress[:, i], label=labels[i])
        ax[1, 1].plot(t, progress[:, 3 + i], label=labels[i])
        if result.desired is not None:
            ax[1, 0].axhline(result.desired[i], color=f"C{i}", ls=":", lw=1)
            ax[1, 1].axhline(result.desired[3 + i], color=f"C{i}", ls=":", lw=1)
    for a, name in zip(
        ax.ravel(),
        (
            "(a) error P − P_d",
            "(b) control law",
            "(c) translation achieved (mm)",
            "(d) rotation achieved (deg)",
        ),
        strict=True,
    ):
        a.set_title(name, fontsize=10)
        a.set_xlabel("time (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    fig.suptitle(title or "closed loop", fontsize=11)
    _save(plt, fig, path)


def plot_fig7(result, path: Path, title: str = "") -> None:
    """Fig. 7: the target's position in the reference frame, (a) seen from above (x-y) and (b) in
    3-D, achieved (the robot's odometry) and the trajectory of(t) the law followed; (c) the velocity
    sent to the robot and (d) the velocity measured, the odometry's positions differentiated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 8.5), constrained_layout=True)
    ax = [fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2, projection="3d"),
          fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4)]  # fmt: skip
    achieved = 1e3 * np.array([M[:3, 3] for M in result.trajectory])
    reference = 1e3 * np.array([M[:3, 3] for M in result.reference])
    achieved -= achieved[0]
    reference -= reference[0]
    for a in ax[:2]:
        points = [
            (achieved, "-", "achieved (robot odometry)"),
            (reference, "--", "trajectory of(t) (as believed)"),
        ]
        for p, style, label in points:
            a.plot(*(p[:, :2].T if a is ax[0] else p.T), style, label=label)
    ax[0].set(xlabel="x (mm)", ylabel="y (mm)", title="(a) position, x-y view")
    ax[0].axis("equal")
    ax[1].set(xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm)", title="(b) position, x-y-z view")
    t, v = np.array(result.series.t), np.array(result.series.twist)
    progress = np.array(result.progress)  # mm and deg from the start, in the reference frame
    measured = np.gradient(progress, t, axis=0) if len(t) > 1 else np.zeros_like(progress)
    for i, n in enumerate("xyz"):
        ax[2].plot(t, 1e3 * v[:, i], label=f"V{n} (mm/s)")
        ax[2].plot(t, np.degrees(v[:, 3 + i]), "--", label=f"Ω{n} (deg/s)")
        ax[3].plot(t, measured[:, i], label=f"V{n} (mm/s)")
        ax[3].plot(t, measured[:, 3 + i], "--", label=f"Ω{n} (deg/s, of θu)")
    ax[2].set(xlabel="time (s)", title="(c) velocity sent to the robot")
    ax[3].set(xlabel="time (s)", title="(d) velocity measured (odometry)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(title or "velocity control", fontsize=11)
    _save(plt, fig, path)


# ---------------------------------------------------------------------------------------------
# The suite's report: the paper's Tables 1-2 side by side with ours, sensitivity, figures, reading

# Each row: (label as the paper writes it, scenario, overrides). Table 2's rows run without the head's
# control unless marked (PT), as the paper's do.
NO_PT = ["pantilt_control=false"]
TABLE1 = [
    ("actual", "paper-table1", []),
    ("actual (calibration -20%)", "paper-table1", ["camera_error=-0.2"]),
    ("actual (calibration +20%)", "paper-table1", ["camera_error=0.2"]),
    ("actual (calibration +40%)", "paper-table1", ["camera_error=0.4"]),
]
SIMPLE_ROWS = [  # the rows of Table 2's rotation and translation blocks
    ("actual", NO_PT),
    ("actual with measured q", [*NO_PT, "measured_q=true"]),
    ("actual (calibration +20%)", [*NO_PT, "camera_error=0.2"]),
    ("actual (calibration +40%)", [*NO_PT, "camera_error=0.4"]),
    ("actual (calibration -20%)", [*NO_PT, "camera_error=-0.2"]),
]
TABLE2 = {
    "paper-table2-rot": SIMPLE_ROWS,
    "paper-table2-trans": SIMPLE_ROWS,
    "paper-table2-full": [
        ("actual", NO_PT),
        ("actual with measured q", [*NO_PT, "measured_q=true"]),
        ("actual (calibration +20%)", [*NO_PT, "camera_error=0.2"]),
        ("actual (calibration -20%)", [*NO_PT, "camera_error=-0.2"]),
        ("actual (PT)", []),
        ("actual (calibration +20%) (PT)", ["camera_error=0.2"]),
        ("actual (calibration -20%) (PT)", ["camera_error=-0.2"]),
    ],
}
SENSITIVITY_TASKS = ("paper-table1", "paper-table2-rot", "paper-table2-trans", "paper-table2-full")
SENSITIVITY_ERRORS = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4)
CALIBRATION_ROWS = {"actual": 0.0, "actual (calibration +20%)": 0.2, "actual (calibration +40%)": 0.4,
                    "actual (calibration -20%)": -0.2}  # Table 2's rows by their calibration error  # fmt: skip
BAND_SAMPLES = 16  # rough calibrations per row of the Monte Carlo band


def plot_run(result, sc, folder: Path, suffix: str = "", title: str = "") -> None:
    """A run's Fig. 6, and Fig. 7 for velocity control, as fig6SUFFIX.png (fig7SUFFIX.png) in ``folder``,
    titled by `run_title`."""
    if result.iterations:
        title = run_title(result, title or sc.name)
        plot_fig6(result, Path(folder) / f"fig6{suffix}.png", title)
        if sc.task.kind == "velocity":
            plot_fig7(result, Path(folder) / f"fig7{suffix}.png", title)


def run_title(result, name: str) -> str:
    """A plot's title: the run's name, and how it ended when it failed or steered on iterations
    without an inverse-model solution, so that no plot of a failed run passes for a good one."""
    if result.converged and not result.unreachable_iterations:
        return name
    return f"{name} — {'' if result.converged else 'FAILED: '}{_status(result)}"


def write_run(result, sc, out: Path, parameters: dict) -> dict:
    """A run's folder: timeseries.csv, summary.json and its plots; returns the summary."""
    import json

    from vservo_cli.io.atomic import write_text
    from vservo_cli.io.tables import write_csv

    out = Path(out)
    write_csv(out / "timeseries.csv", result.series.columns, result.series.rows(), [], parameters)
    summary = {
        "scenario": sc.name,
        "set": list(parameters.get("set", [])),
        "desired": None
        if result.desired is None
        else dict(zip(AXES, map(float, result.desired), strict=True)),
        "achieved": dict(zip(AXES, map(float, result.achieved), strict=True)),
        "converged": result.converged,
        "iterations": result.iterations,
        "status": result.status,
        "unreachable_iterations": result.unreachable_iterations,
    }
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    plot_run(result, sc, out, title=f"{sc.name} {' '.join(parameters.get('set', []))}")
    return summary


def _paper_tables() -> dict:
    import yaml

    from vservo_cli.core.builtin import builtin_dir

    return yaml.safe_load((builtin_dir(".") / "paper_tables.yaml").read_text(encoding="utf-8"))


def _jobs(suite_name: str, plots: Path, pipeline: str):
    """The report's runs, each once: rows that ask for the same scenario through the same pipeline
    (e.g. Table 1's "actual" and the suite's run of paper-table1) share a run. The tables' rows and
    the suite's runs go through ``pipeline``; the sensitivity sweep is feature-level. Returns the
    jobs, and the job of each (scenario, sets, pipeline)."""
    import dataclasses
    import json

    from vservo_cli.experiment.scenario import load_scenario, suite
    from vservo_cli.experiment.sweep import Job

    entries = [(s, sets, False, pipeline) for _, s, sets in TABLE1]
    entries += [(s, sets, False, pipeline) for s, rows in TABLE2.items() for _, sets in rows]
    entries += [(s, [], True, pipeline) for s in suite(suite_name)]
    entries += [
        (s, [f"camera_error={e}"], False, FEATURES) for s in SENSITIVITY_TASKS for e in SENSITIVITY_ERRORS
    ]
    unique: dict[str, Job] = {}
    which: dict[tuple, str] = {}
    for s, sets, figures, how in entries:
        scenario = load_scenario(s, sets).model_dump(mode="json")
        identity = json.dumps([scenario, how], sort_keys=True)
        params = {k: _value(v) for k, v in (x.split("=", 1) for x in sets)}
        job = unique.setdefault(identity, Job(s, params, images=how == IMAGES))
        if figures:
            unique[identity] = dataclasses.replace(job, figures=str(plots))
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
) -> dict:
    """Run the suite and write report.md, report.html, the tables as CSV and the plots into ``out``,
    with a tolerance study of TOLERANCE_TASKS (``tolerance_samples`` base samples; 0: none) in
    ``out/tolerance/`` and the Monte Carlo band of the tables' rows (``band_samples`` rough
    calibrations; 0: none) in ``out/band/``. The tables' rows and the suite's runs go through
    ``pipeline`` (IMAGES: rendered frames, the real tracker and pose; FEATURES: projected dots).

    Everything is made in a sibling folder and moved into place only when complete, so that a
    failed or interrupted report leaves the previous one whole; run again, it resumes there (its
    runs.csv) and makes only the runs that are missing.
    """
    from vservo_cli.experiment.scenario import load_scenario, suite
    from vservo_cli.experiment.sweep import ResultStore, execute
    from vservo_cli.io.atomic import write_meta, write_text

    if suite_name != "paper":
        suite(suite_name)  # an unknown suite is an error naming it
        raise ValueError("only the paper suite has tables to lay out")
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not (out / "report.md").exists():
        raise VservoError(f"--out {out}: exists and holds no report; give a new or a report's folder")
    staging = out.with_name(f".{out.name}.partial")
    jobs, job_of = _jobs(suite_name, staging / "plots", pipeline)
    store = ResultStore(staging / "runs.csv", ["scenario", "set", "pipeline"], jobs)
    tick = progress and (lambda job, outcome: progress())
    made = execute(store, workers, executor, scheduler, tick)
    write_meta(store.path, [], {"suite": suite_name, "executor": executor, "workers": workers})
    results = {key: store.outcome(job) for key, job in job_of.items()}
    paper = _paper_tables()
    t1 = _table1(results, paper, pipeline)
    t2 = _table2(results, paper, pipeline)
    if band_samples:
        band_jobs = _band_jobs(band_samples)
        band_store = ResultStore(
            staging / "band" / "results.csv",
            ["block", "row", "sample"],
            [j for js in band_jobs.values() for j in js],
        )
        made += execute(band_store, workers, executor, scheduler, tick)
        write_meta(band_store.path, [], {"samples": band_samples, "seed": 0, "pipeline": FEATURES})
        _band(t1, t2, {key: [band_store.outcome(j) for j in js] for key, js in band_jobs.items()})
        _plot_band(t1, t2, staging / "plots")
    sens = _sensitivity(results)
    _plot_sensitivity(sens, staging / "plots" / "sensitivity.png")
    runs = [
        (name, load_scenario(name).task.kind, results[(name, (), pipeline)]) for name in suite(suite_name)
    ]
    findings = _findings(t1, t2, sens)
    _write_tables(staging, t1, t2, sens, {"suite": suite_name}, pipeline)
    budget = _tolerance(staging / "tolerance", tolerance_samples, workers, executor, scheduler, progress)
    images = _image_figures(staging / "plots", pipeline)
    md = _markdown(t1, t2, findings, runs, staging, budget + images, pipeline)
    write_text(staging / "report.md", md)
    write_text(staging / "report.html", markdown_to_html(md, staging))
    _replace_folder(staging, out)
    return {"runs": len(jobs), "made": made, "findings": findings}


def _band_jobs(samples: int, seed: int = 0) -> dict[tuple[str, str], list]:
    """The Monte Carlo band's runs: for each row of Tables 1-2, ``samples`` rough calibrations drawn
    from the default tolerances (every source: camera, head, rig, arm, target, latency, plant),
    replacing the scenario's written and fitted errors; the row's own settings (its calibration
    error E, measured q, the head fixed) on top. A task's rows share their draws (common random
    numbers: two rows differ by what the rows say, not by luck). Feature level."""
    from vservo_cli.experiment import tolerance as tol
    from vservo_cli.experiment.scenario import load_scenario, truth
    from vservo_cli.experiment.sweep import Job

    out = {}
    for name, rows in [("paper-table1", [(label, sets) for label, _, sets in TABLE1]), *TABLE2.items()]:
        sc = load_scenario(name)
        world = truth(sc)
        n_joints, n_dots = world.robot.nq, len(world.target.ids)
        variables = tol.variables(sc, n_joints, n_dots)
        z = np.random.default_rng([seed, 12]).standard_normal((samples, len(variables)))
        for label, sets in rows:
            own = {k: _value(v) for k, v in (x.split("=", 1) for x in sets)}
            out[(name, label)] = [
                Job(name, {**tol.params({v.column: float(x * v.sigma) for v, x in zip(variables, zi, strict=True)},
                                        n_joints, n_dots), **own},
                    labels={"block": name, "row": label, "sample": i})
                for i, zi in enumerate(z)
            ]  # fmt: skip
    return out


def _band(t1, t2, outcomes: dict[tuple[str, str], list]) -> None:
    """Each table row's band: the 1st and 99th percentiles, per axis, of the achieved values over
    the rough calibrations, and the percentile at which the paper's value falls. Runs that did
    not converge, or steered on iterations without an inverse-model solution, are counted and
    left out of the band."""
    for block, rows in [("paper-table1", t1), *t2.items()]:
        for r in rows[1:]:
            runs = outcomes[(block, r["label"])]
            good = [o for o in runs if o.status == CONVERGED and not o.unreachable_iterations]
            a = np.array([o.achieved for o in good]).reshape(-1, 6)
            band = {"n": len(runs), "failed": len(runs) - len(good)}
            if len(a):
                band["lo"], band["hi"] = np.percentile(a, 1, axis=0), np.percentile(a, 99, axis=0)
                band["median"] = np.median(a, axis=0)
                band["draws"] = a
                if r["paper"] is not None:
                    p = np.array(r["paper"])
                    band["percentile"] = 100 * ((a < p).sum(axis=0) + 0.5 * (a == p).sum(axis=0)) / len(a)
            r["band"] = band


def _outside(r) -> list[int]:
    """The axes on which the paper's value falls outside the row's 1-99 % band."""
    b = r.get("band", {})
    if r["paper"] is None or "lo" not in b:
        return []
    p = np.array(r["paper"])
    return [i for i in range(6) if p[i] < b["lo"][i] or p[i] > b["hi"][i]]


def _plot_band(t1, t2, plots: Path) -> None:
    """Per task, per axis: the draws of each row (dots), ours (black bar) and the paper's (red ×)."""
    for block, rows in [("paper-table1", t1), *t2.items()]:
        rows = [r for r in rows[1:] if "draws" in r.get("band", {})]
        if not rows:
            continue
        plt, fig, ax = _figure(2, 3, (14, 7))
        for i, a in enumerate(ax.flat):
            for k, r in enumerate(rows):
                d = r["band"]["draws"][:, i]
                a.plot(np.full(len(d), k) + np.linspace(-0.15, 0.15, len(d)), d, ".", color="C0", alpha=0.6)
                a.plot([k - 0.25, k + 0.25], [r["ours"][i]] * 2, "k-", lw=2)
                if r["paper"] is not None:
                    a.plot(k, r["paper"][i], "x", color="red", ms=9, mew=2)
            labels = [_short(r["label"]) + (f" ({r['band']['failed']} left out)" if r["band"]["failed"] else "")
                      for r in rows]  # fmt: skip
            a.set_xticks(range(len(rows)), labels, rotation=30, fontsize=7)
            a.set_title(AXES[i], fontsize=9)
            a.grid(alpha=0.3)
        fig.suptitle(
            f"{block}: rough calibrations drawn from the tolerances (dots, feature level), "
            "our table's row (bar), the paper's (red ×)",
            fontsize=10,
        )
        _save(plt, fig, plots / f"band-{block}.png")


def _short(label: str) -> str:
    return (
        label.replace("actual", "").replace("calibration ", "").replace("with measured q", "meas. q").strip()
        or "actual"
    )


def _band_md(t1, t2) -> list[str]:
    """The band's section: per task, each row's 1-99 % band per axis and the paper's percentile."""
    blocks = [("paper-table1", t1), *t2.items()]
    if not any("band" in r for _, rows in blocks for r in rows):
        return []
    n = next(r["band"]["n"] for _, rows in blocks for r in rows if "band" in r)
    md = [
        "## Monte Carlo band: where the paper's rows fall among rough calibrations",
        "",
        f"For each row, {n} rough calibrations drawn from the default tolerances (every source: camera, "
        "head, rig, arm, target, latency, plant; `vservo tolerance`'s draws), in place of the scenario's "
        "written and fitted errors, with the row's own settings on top (its calibration error E, measured "
        "q, the head fixed); a task's rows share their draws. Feature level (projected dots), unlike the "
        f"tables above. Each cell: the 1–99 % band of our achieved value, and in brackets the percentile "
        f"at which the paper's value falls among the draws (with {n} draws the band is about their range, "
        "and a percentile moves in steps of "
        f"{100 / n:.0f} %). **Bold**: the paper's value is outside the band. Runs that did not converge or "
        "steered without an inverse-model solution are counted in the last column and left out of the band.",
        "",
    ]
    for block, rows in blocks:
        md += [f"### {block}", "", "| | " + " | ".join(AXES) + " | left out |", "|---" * 8 + "|"]
        for r in rows[1:]:
            b = r.get("band", {})
            out = _outside(r)
            cells = []
            for i in range(6):
                if "lo" not in b:
                    cells.append("—")
                    continue
                cell = f"{b['lo'][i]:.1f} … {b['hi'][i]:.1f}"
                if "percentile" in b:
                    cell += f" ({b['percentile'][i]:.0f} %)"
                cells.append(f"**{cell}**" if i in out else cell)
            md.append(
                f"| {r['label']} | " + " | ".join(cells) + f" | {b.get('failed', 0)} of {b.get('n', 0)} |"
            )
        md += ["", f"![band {block}](plots/band-{block}.png)", ""]
    return md


TOLERANCE_TASKS = ("paper-table1", "paper-table2-trans")
TOLERANCE_TARGET = (5.0, 1.0)  # the precision the paper reports for an image to reach: 5 mm, 1°


def _tolerance(folder: Path, samples: int, workers: int, executor: str, scheduler, progress) -> list[str]:
    """The tolerance study of TOLERANCE_TASKS into ``folder``; returns the report's section."""
    if not samples:
        return []
    from vservo_cli.experiment import tolerance as tol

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
    summary = tol.write(folder, tasks, store, sens, budgets, floors, TOLERANCE_TARGET, parameters)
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


def _image_figures(plots: Path, pipeline: str) -> list[str]:
    """Figs. 3-5 and the peg-in-hole into ``plots``; returns the report's sections. Figs. 3-4 are
    images of a run, so a feature-level report leaves them out, and runs the peg feature-level."""
    from vservo_cli.reporting import figures

    images = pipeline == IMAGES
    shifts = figures.plot_fig5(plots)
    fig5 = (
        "Fig. 5: the desired position of a -500 mm move along the optical axis, planned from the pose that a "
        "camera believed with the calibration error computes (E scales px, py, u0 and v0): it lies "
        + ", ".join(f"{d:.0f} px" for e, d in shifts if e)
        + f" (for E = {', '.join(f'{100 * e:+.0f} %' for e, _ in shifts if e)}) from where the believed "
        "calibration puts it, on average over the dots."
    )
    if images:
        fig34 = figures.plot_fig3_4(plots)
        text = (
            f"Fig. 3: {figures.FIG3_SCENARIO} through the image pipeline ({fig34['status']} after "
            f"{fig34['iterations']} iterations): each rendered frame with the dots the tracker measured (green), "
            "the target frame from their pose, and the desired position the controller computes (eq. (10), red "
            "+, projected through the believed camera and target), linked to the dots. Fig. 4: the desired "
            "position in the first frame is where it would stay with the head fixed; with the head's control it "
            f"moved {fig34['moved_px']:.0f} px in the image by the end. " + fig5
        )
        shown = ["![fig3](plots/fig3.png)", "", "![fig4](plots/fig4.png)", ""]
    else:
        text = "Figs. 3-4 show a run's rendered frames: left out of a feature-level report. " + fig5
        shown = []
    status, peg = figures.plot_insertion(plots, images=images)
    how = "through the image pipeline" if images else "feature level"
    return [
        "## The image: Figs. 3-5",
        "",
        text,
        "",
        *shown,
        "![fig5](plots/fig5.png)",
        "",
        "## Peg-in-hole (section 3.3, Fig. 8)",
        "",
        "As the paper does it: `paper-peg-in-hole` reaches the learnt image of the peg (the end effector's "
        "cylinder, 5 cm radius) aligned over a second cylinder (4 cm), then slides over it under velocity "
        f"control along the target's z, {how}. The post is where the true target was when the image was "
        "learnt. Judged truly, by the paper's clearance (10 mm), from the start of the velocity-controlled "
        "insertion (the approach is not judged): while over the post, the peg's axis offset "
        "plus the overlap times the sine of its tilt must stay within it. "
        f"The run ended {status}; the peg went {peg.depth_mm:.1f} mm over the post (at least "
        f"{peg.required_mm:g} mm asked) using at most {peg.worst_mm:.1f} mm of the {peg.clearance_mm:g} mm: "
        f"**{'inserted' if peg.inserted else 'not inserted'}**.",
        "",
        "![insertion](plots/insertion.png)",
        "",
    ]


def _replace_folder(new: Path, old: Path) -> None:
    """Put the folder ``new`` where ``old`` is, the old one removed only once the new is in place."""
    import shutil

    from vservo_cli.core.interrupts import deferred

    previous = old.with_name(f".{old.name}.previous")
    shutil.rmtree(previous, ignore_errors=True)
    with deferred():  # never a moment without a report at ``old``
        if old.exists():
            old.rename(previous)
        new.rename(old)
    shutil.rmtree(previous, ignore_errors=True)


def _value(text: str):
    import yaml

    return yaml.safe_load(text)


def _achieved(o) -> list[float]:
    return list(o.achieved or [math.nan] * 6)


def _desired(o) -> list[float]:
    return list(o.desired or [math.nan] * 6)


def _status(o) -> str:
    """The run's status, with the iterations it steered on without an inverse-model solution."""
    if o.unreachable_iterations and o.status != UNREACHABLE:
        return f"{o.status} ({o.unreachable_iterations} iterations unreachable, held)"
    return o.status


def _table1(results, paper, pipeline: str) -> list[dict]:
    rows = []
    paper_rows = {r["label"]: r["values"] for r in paper["table1"]["rows"]}
    first = results[("paper-table1", (), pipeline)]
    rows.append({"label": "desired", "ours": _desired(first), "paper": paper_rows["desired"], "status": ""})
    for label, s, sets in TABLE1:
        o = results[(s, tuple(sets), pipeline)]
        rows.append(_row(label, o, paper_rows.get(label)))
    return rows


def _row(label: str, o, paper) -> dict:
    """A table row: our achieved displacement (the odometry's, as the paper measures it), the paper's,
    the run's status, and how far the arm truly ended from its goal (true arm, true e_M_o)."""
    return {"label": label, "ours": _achieved(o), "paper": paper, "status": _status(o),
            "true": (o.error_mm, o.error_deg)}  # fmt: skip


def _table2(results, paper, pipeline: str) -> dict:
    blocks = {}
    for (s, rows), block in zip(TABLE2.items(), paper["table2"]["blocks"], strict=True):
        paper_rows = {r["label"]: r["values"] for r in block["rows"]}
        first = results[(s, tuple(rows[0][1]), pipeline)]
        out = [{"label": "desired", "ours": _desired(first), "paper": block["desired"], "status": ""}]
        for label, sets in rows:
            out.append(_row(label, results[(s, tuple(sets), pipeline)], paper_rows.get(label)))
        blocks[s] = out
    return blocks


def _sensitivity(results) -> dict:
    sens = {}
    for s in SENSITIVITY_TASKS:
        pts = []
        for e in SENSITIVITY_ERRORS:
            o = results[(s, (f"camera_error={e}",), FEATURES)]
            d, a = np.array(_desired(o)), np.array(_achieved(o))
            pts.append(
                (e, float(np.linalg.norm(a[:3] - d[:3])), float(np.linalg.norm(a[3:] - d[3:])), _status(o))
            )
        sens[s] = pts
    return sens


def _plot_sensitivity(sens: dict, path: Path) -> None:
    plt, fig, ax = _figure(1, 2, (11, 4))
    for s, pts in sens.items():
        ok = [p for p in pts if p[3] == CONVERGED]
        failed = [p for p in pts if p[3] != CONVERGED]
        for a, col in zip(ax, (1, 2), strict=True):
            a.plot([100 * p[0] for p in ok], [p[col] for p in ok], "o-", label=s)
            if failed:
                a.plot([100 * p[0] for p in failed], [p[col] for p in failed], "x", color="red", ms=10, mew=2,
                       label=f"{s}: not converged")  # fmt: skip
    ax[0].set_ylabel("translation error (mm)")
    ax[1].set_ylabel("rotation error (deg)")
    for a in ax:
        a.set_xlabel("calibration error of px, py, u0, v0 (%)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("how wrong the calibration may be: achieved minus desired, by task", fontsize=11)
    _save(plt, fig, path)


def _findings(t1, t2, sens) -> list[str]:
    out = []
    desired = np.array(t1[0]["ours"])
    rows = [np.array(r["ours"]) for r in t1[1:] if r["status"] == CONVERGED]
    if rows:
        worst_t = max(np.abs(r[:3] - desired[:3]).max() for r in rows)
        worst_r = max(np.abs(r[3:] - desired[3:]).max() for r in rows)
        # independence of the calibration: how far the miscalibrated runs land from the calibrated one
        spread_t = max(np.abs(r[:3] - rows[0][:3]).max() for r in rows)
        spread_r = max(np.abs(r[3:] - rows[0][3:]).max() for r in rows)
        true_t = max(r["true"][0] for r in t1[1:] if r["status"] == CONVERGED)
        true_r = max(r["true"][1] for r in t1[1:] if r["status"] == CONVERGED)
        holds = worst_t <= 5 and worst_r <= 1
        out.append(
            f"Image to reach (Table 1), by the paper's criterion (each axis within 5 mm and 1° of the desired "
            f"position, whatever the calibration error from -20 % to +40 %): "
            f"{'holds' if holds else 'does not hold here'} — our worst axis is {worst_t:.1f} mm and "
            f"{worst_r:.2f}° from the desired position (the arm truly ends up to {true_t:.1f} mm and "
            f"{true_r:.2f}° from it); the paper's own table reaches 8 mm and 3.7°. Separately, the "
            f"miscalibrated runs end within {spread_t:.1f} mm and {spread_r:.2f}° of the calibrated one: the "
            f"end point hardly depends on the calibration, the other half of the paper's claim."
        )
    trans = {r["label"]: r["ours"][0] for r in t2["paper-table2-trans"]}
    pts = [(e, trans[k]) for k, e in CALIBRATION_ROWS.items() if k in trans]
    if len(pts) >= 3:
        e, tx = np.array(pts).T
        corr = float(np.corrcoef(e, tx)[0, 1])
        ratio = ", ".join(
            f"{100 * ee:+.0f} %: {t:.1f} mm (300/(1+E) = {300 / (1 + ee):.1f})" for ee, t in pts
        )
        out.append(
            f"Bias and calibration (Table 2, 300 mm along x): the move comes out as {ratio}; the "
            f"correlation of the achieved length with the calibration error is {corr:.3f}, so the bias "
            f"{'follows' if corr < -0.9 else 'does not follow'} the calibration error as in the paper."
        )
    out += _trend_findings(t2)
    gaps = []
    for rows in t2.values():
        by = {r["label"]: np.array(r["ours"]) for r in rows}
        if "actual" in by and "actual with measured q" in by:
            g = by["actual"] - by["actual with measured q"]
            gaps.append((np.abs(g[:3]).max(), np.abs(g[3:]).max()))
    if gaps:
        gt, gr = max(g[0] for g in gaps), max(g[1] for g in gaps)
        out.append(
            f"Estimated q as good as measured q (Table 2): over the three displacements the two differ by "
            f"at most {gt:.1f} mm and {gr:.2f}° — the joints estimated from vision "
            f"{'do as well as' if gt <= 5 else 'do worse than'} the robot's own odometry."
        )
    worst = {
        s: max(p[1] for p in pts if p[3] == CONVERGED)
        for s, pts in sens.items()
        if any(p[3] == CONVERGED for p in pts)
    }
    failed = [
        f"{s} at {100 * p[0]:+.0f} % ({p[3]})" for s, pts in sens.items() for p in pts if p[3] != CONVERGED
    ]
    if worst:
        out.append(
            "Sensitivity (calibration error -30 % to +40 %, feature level): largest translation error "
            + ", ".join(f"{s}: {v:.1f} mm" for s, v in worst.items())
            + (f"; not converged, so left out: {', '.join(failed)}" if failed else "")
            + "."
        )
    out += _band_findings(t1, t2)
    return out


def _trend_findings(t2) -> list[str]:
    """Two more of the paper's Table 2 patterns, judged from the numbers: in the rotation block, tx
    rises with the calibration error (-3.5, -8.8, +0.9, +3.7 mm at -20, 0, +20, +40 %); in the full
    block, the rows with the head turning (PT) differ from the fixed-head ones."""
    out = []
    rot = {r["label"]: r for r in t2["paper-table2-rot"]}
    pts = sorted((e, rot[k]["ours"][0], rot[k]["paper"][0]) for k, e in CALIBRATION_ROWS.items() if k in rot)
    if len(pts) >= 3:
        e, ours, paper = np.array(pts).T
        slope, paper_slope = np.polyfit(e, ours, 1)[0], np.polyfit(e, paper, 1)[0]
        same = np.sign(slope) == np.sign(paper_slope) and abs(slope) >= 0.25 * abs(paper_slope)
        out.append(
            "Calibration and the rotation (Table 2, 30° about z): the paper's tx goes "
            + ", ".join(f"{p:+.1f}" for p in paper)
            + f" mm at E = {', '.join(f'{100 * x:+.0f} %' for x in e)} (a slope of {paper_slope / 10:+.1f} mm per "
            f"10 %); ours goes {', '.join(f'{o:+.1f}' for o in ours)} mm ({slope / 10:+.1f} mm per 10 %): "
            + ("the trend holds here." if same else "the trend does not hold here.")
        )
    full = {r["label"]: r for r in t2["paper-table2-full"]}
    pairs = [(k, f"{k} (PT)") for k in ("actual", "actual (calibration +20%)", "actual (calibration -20%)")]
    pairs = [(a, b) for a, b in pairs if a in full and b in full]
    if pairs:
        ours = max(np.abs(np.array(full[b]["ours"][:3]) - full[a]["ours"][:3]).max() for a, b in pairs)
        paper = max(np.abs(np.array(full[b]["paper"][:3]) - full[a]["paper"][:3]).max() for a, b in pairs)
        out.append(
            f"The head's control (Table 2, full block): with the head turning, the paper's rows move by up to "
            f"{paper:.1f} mm from the fixed-head ones, ours by up to {ours:.1f} mm (the head believed with "
            f"one draw of its tolerances), {ours / paper:.2f} of the paper's."
        )
    return out


def _band_findings(t1, t2) -> list[str]:
    """The reading of the band: per table and axis, how many of the paper's rows fall outside it,
    and the likely reason, told apart by whether our table's own row (the scenario's written and
    fitted errors) matches the paper's there."""
    blocks = [("Table 1", t1), *((f"Table 2 {b}", rows) for b, rows in t2.items())]
    banded = [r for _, rows in blocks for r in rows[1:] if "lo" in r.get("band", {}) and r["paper"]]
    if not banded:
        return []
    parts, total = [], 0
    for name, rows in blocks:
        rows = [r for r in rows[1:] if "lo" in r.get("band", {}) and r["paper"]]
        axes = []
        for i in range(6):
            out = [r for r in rows if i in _outside(r)]
            if not out:
                continue
            total += len(out)
            matched = sum(abs(r["ours"][i] - r["paper"][i]) <= (5 if i < 3 else 2) for r in out)
            lo = min(r["band"]["lo"][i] for r in out)
            hi = max(r["band"]["hi"][i] for r in out)
            paper = [r["paper"][i] for r in out]
            which = "" if len(out) == len(rows) else " in " + ", ".join(f"`{r['label']}`" for r in out)
            axes.append(
                f"{AXES[i]} {len(out)}/{len(rows)}{which} (paper {min(paper):.1f} … {max(paper):.1f}, bands "
                f"{lo:.1f} … {hi:.1f}, our row matches {matched})"
            )
        if axes:
            parts.append(f"{name}: " + ", ".join(axes))
    cells = 6 * len(banded)
    text = (
        f"Monte Carlo band (feature level, {banded[0]['band']['n']} rough calibrations a row): "
        f"{cells - total} of the paper's {cells} values fall within the 1-99 % band of our achieved values"
    )
    if parts:
        text += (
            ". Outside it — " + "; ".join(parts) + ". Where our table's row matches the paper's but the band "
            "does not, the likely reason is that the paper's rig was further off than the default tolerances "
            'allow, as the scenario\'s written and fitted errors are (see "Fitted"); where neither does, '
            "an effect this model lacks, or an error larger than any tolerance here"
        )
    return [text + "."]


def _disclosures(t1, t2, pipeline: str) -> list[str]:
    """What was fitted, what was interpreted, how the rows were measured, and where they differ from
    the paper's: computed from the tables and the scenarios, so that nothing is hidden."""
    from vservo_cli.experiment.scenario import load_scenario

    yaw = math.degrees(load_scenario("paper-table2-trans").rig_error.e_M_o.thetau[2])
    trans = {r["label"]: r for r in t2["paper-table2-trans"]}["actual"]
    out = [
        f"**Fitted.** The error of the believed e_M_o (`rig_error.e_M_o` of `_paper-common.yaml`: a yaw of "
        f"{yaw:.1f}°, and its translation, moved in the same change from (10, 5, -10) to (4, 17, -10) mm) was "
        "chosen in the first session so that the 300 mm move along x shows the paper's y of about 49 mm: it "
        "is fitted on one number, the ty of Table 2's translation block (row `actual`). The other errors of "
        "the rig were written when the scenarios were made, before their rows were compared with the "
        "paper's. The achieved displacements are "
        "measured as in the paper, by the odometry through the believed e_M_o, so that error enters every "
        f"Table 2 row: there the table reads ty = {trans['ours'][1]:.1f} mm while the arm truly ends "
        f"{trans['true'][0]:.1f} mm and {trans['true'][1]:.2f}° from its goal (last column). Every other "
        "number is a prediction of this model, not fitted.",
        "**Interpreted.** The paper's θx θy θz are read as θu; Table 1's rows as displacements from the "
        "start in R_Fm; a calibration error E scales px, py, u0 and v0 together by 1 + E; the scene (the "
        "head 1.3 m from the base, the cylinder of 5 cm radius with three rings of dots, the rig's errors) "
        "is ours, as the paper gives no numbers for it (`_paper-common.yaml` says why each value). The "
        "scenarios of the figures were written from the paper's text, none fitted to a figure: "
        "`paper-fig6` takes Fig. 6's caption as given; `paper-velocity-rectangle` is a 100 mm square at "
        "50 mm/s in the reference frame's x-y plane, then 20° about the object's axis, twice (the paper "
        "gives the plane, not the sizes); `paper-peg-in-hole` takes the paper's radii (5 and 4 cm), "
        "and the insertion (60 mm at 20 mm/s, 50 mm asked) and the learnt posture are ours.",
        "**Measured how.** "
        + (
            "Every row of Tables 1-2 and every run's plot goes through the image pipeline: each frame rendered "
            "with the true camera (the discs of the dots projected, anti-aliased, on a textured scene, with "
            "grey-level noise), the dots followed by the model-based tracker of section 3.1 believing the "
            "believed camera, and the pose computed from them; the image to reach is learnt from a rendered "
            "frame the same way. The tracker starts from the first frame's true dot centroids, as an operator "
            "clicks them; centring the head before the start uses the projected dots, as the operator does. "
            if pipeline == IMAGES
            else "Every row of Tables 1-2 is the feature-level closed loop (`--pipeline features`): the dots "
            "projected with 0.3 px of Gaussian noise and known correspondence; the tracker is in none of them. "
        )
        + "The sensitivity sweep, and the Monte Carlo band and the tolerance study where the report has them, "
        "are feature-level: the dots projected with 0.3 px of Gaussian noise and known correspondence.",
    ]
    apart = []
    for name, rows in [("Table 1", t1), *((f"Table 2 {b}", rows) for b, rows in t2.items())]:
        for r in rows[1:]:
            if r["paper"] is None:
                continue
            d = np.abs(np.array(r["ours"]) - np.array(r["paper"]))
            far = [f"{a} {o:.1f} vs {p:.1f}" for a, o, p, x, lim in zip(
                AXES, r["ours"], r["paper"], d, (5, 5, 5, 2, 2, 2), strict=True) if x > lim]  # fmt: skip
            if far:
                apart.append(f"{name} `{r['label']}`: " + ", ".join(far))
    out.append(
        "**Where we differ from the paper** by more than 5 mm or 2° on an axis (ours vs the paper's): "
        + ("; ".join(apart) if apart else "nowhere")
        + "."
    )
    return out


def _fmt(values) -> str:
    return " | ".join("—" if values is None else f"{v:.1f}" for v in (values or [None] * 6))


def _table_md(rows) -> str:
    head = (
        "| | " + " | ".join(AXES) + " | paper: " + " | ".join(a.split("_")[0] for a in AXES)
        + " | status | true error mm, ° |\n"
    )  # fmt: skip
    head += "|---" * 15 + "|\n"
    body = ""
    for r in rows:
        paper = " | ".join("—" for _ in AXES) if r["paper"] is None else _fmt(r["paper"])
        true = f"{r['true'][0]:.1f}, {r['true'][1]:.2f}" if "true" in r else ""
        body += f"| {r['label']} | {_fmt(r['ours'])} | {paper} | {r['status']} | {true} |\n"
    return head + body


def _markdown(t1, t2, findings, runs, folder: Path, budget: list[str], pipeline: str) -> str:
    md = [
        "# vservo — the paper's experiments, reproduced",
        "",
        "Marchand, Chaumette, Spindler, Perrier, *Controlling an uninstrumented manipulator by visual servoing*, "
        "IJRR 21(7), 2002. Our rows come from the closed loop against the kinematic plant "
        + (
            "(`vservo replay --images`: rendered frames, the real tracker and pose)"
            if pipeline == IMAGES
            else "(`vservo replay`, feature level)"
        )
        + ", the achieved displacement measured by the plant's odometry; the paper's figures stand beside them. "
        "Translations in mm, rotations as θu in degrees. Regenerate with `vservo report`. "
        "The controller believes the pan/tilt head with errors (`errors.head` of `_paper-common.yaml`): one "
        "draw from the default head tolerances (numpy seed 2002), written down, not fitted to any row; it is "
        "why the (PT) rows differ from the fixed-head ones.",
        "",
        "## What the tables say",
        "",
        *[f"- {f}" for f in findings],
        "",
        "## How these numbers were obtained",
        "",
        *[f"- {line}" for line in _disclosures(t1, t2, pipeline)],
        "",
        "## Table 1 — displacement specified as an image to reach (in R_Fm)",
        "",
        _table_md(t1),
        "## Table 2 — displacements in the initial object frame R_oi",
        "",
    ]
    for name, rows in t2.items():
        md += [f"### {name}", "", _table_md(rows)]
    md += [
        "## Sensitivity to the calibration error",
        "",
        "Feature level (projected dots). A run that did not converge is drawn as a red × and left out of "
        "the reading's figures.",
        "",
        "![sensitivity](plots/sensitivity.png)",
        "",
        *_band_md(t1, t2),
        *budget,
        "## Runs (Fig. 6, and Fig. 7 for velocity control)",
        "",
    ]
    for name, _, o in runs:
        md.append(f"- **{name}**: {_status(o)} after {o.iterations} iterations")
    md.append("")
    for name, kind, _ in runs:
        if (folder / "plots" / f"fig6-{name}.png").exists():
            md.append(f"![{name}](plots/fig6-{name}.png)")
            if kind == "velocity":
                md.append(f"![{name} trajectory](plots/fig7-{name}.png)")
    return "\n".join(md) + "\n"


def _write_tables(out: Path, t1, t2, sens, parameters: dict, pipeline: str) -> None:
    import csv
    import io

    from vservo_cli.io.atomic import write_meta, write_text

    def table(rows, block=None):
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            (["block"] if block else [])
            + ["row", *AXES, *(f"paper_{a}" for a in AXES), "status", "true_error_mm", "true_error_deg"]
        )
        for b, r in rows:
            paper = r["paper"] or [""] * 6
            true = [f"{r['true'][0]:.2f}", f"{r['true'][1]:.3f}"] if "true" in r else ["", ""]
            w.writerow(
                ([b] if block else [])
                + [r["label"], *(f"{v:.2f}" for v in r["ours"]), *paper, r["status"], *true]
            )
        return buf.getvalue()

    write_text(out / "table1.csv", table([(None, r) for r in t1]))
    write_text(out / "table2.csv", table([(b, r) for b, rows in t2.items() for r in rows], block=True))
    lines = ["task,camera_error,translation_error_mm,rotation_error_deg,status"]
    lines += [f"{s},{e},{t:.3f},{r:.4f},{st}" for s, pts in sens.items() for e, t, r, st in pts]
    write_text(out / "sensitivity.csv", "\n".join(lines) + "\n")
    for name, how in (("table1.csv", pipeline), ("table2.csv", pipeline), ("sensitivity.csv", FEATURES)):
        write_meta(out / name, [], {**parameters, "pipeline": how})


def markdown_to_html(md: str, folder: Path, title: str = "vservo report") -> str:
    """The Markdown as a self-contained page (markdown-it-py, tables on; the plots inlined)."""
    import base64
    import html
    import re

    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark").enable("table").render(md)

    def inline(m: re.Match) -> str:
        data = base64.b64encode((Path(folder) / html.unescape(m.group(1))).read_bytes()).decode()
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', inline, body)
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 6px;text-align:right}td:first-child{text-align:left}img{max-width:100%}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>{body}</body></html>\n"
    )


def plot_histograms(errors: dict[str, np.ndarray], target: tuple[float, float], path: Path) -> None:
    """Per task, the distribution of the true translation and rotation errors, the target dashed."""
    plt, fig, ax = _figure(1, 2, (11, 4))
    for name, e in errors.items():
        finite = e[np.all(np.isfinite(e), axis=1)]
        for a, col in zip(ax, (0, 1), strict=True):
            a.hist(finite[:, col], bins=20, alpha=0.5, label=name)
    for a, limit, label in zip(ax, target, ("translation error (mm)", "rotation error (deg)"), strict=True):
        a.axvline(limit, color="k", ls="--", lw=1)
        a.set_xlabel(label)
        a.set_ylabel("runs")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("true error at the end, calibrations drawn from the tolerances", fontsize=11)
    _save(plt, fig, path)
