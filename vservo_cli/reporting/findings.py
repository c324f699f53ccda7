"""The report's reading: which of the paper's findings hold by its own criteria, the trends, the
band, and what differs from the paper's set-up; each finding a `Finding`, from which the report
writes both its table of findings and the longer text."""

from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest

from vservo_cli.core.names import CONVERGED, IMAGES
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.reporting.band import outside_band
from vservo_cli.reporting.fits import _named, fitted_paragraph, noise_fit_sentence
from vservo_cli.reporting.fits import rows as table_rows
from vservo_cli.reporting.paper import CALIBRATION_ROWS
from vservo_cli.reporting.tables import AXES


@dataclass(frozen=True)
class Finding:
    """One finding of the paper judged: its claim, our number, the verdict ("holds", "does not hold";
    "" where the reading states a number and judges none), the interval of a sampled figure ("" when
    it has none), and the longer text, a paragraph each, with a Markdown table's lines under it."""

    claim: str
    ours: str
    verdict: str
    interval: str
    detail: tuple[str, ...]
    table: tuple[str, ...] = ()

    def __str__(self) -> str:
        return " ".join(self.detail)


def paper_findings(t1, t2, sens, table1: dict[str, list]) -> list[Finding]:
    """The report's reading: each of the paper's findings judged by its own criteria, then ours;
    Table 1's over ``table1``, each row's runs (its label → Outcomes)."""
    out = _table1_finding(t1, table1) + _bias_finding(t2) + _trend_findings(t2) + _measured_q_finding(t2)
    return out + _sensitivity_finding(sens) + _band_findings(t1, t2)


CRITERION = (5.0, 1.0)  # the paper's precision for an image to reach: 5 mm, 1°


def _true(runs: list) -> np.ndarray:
    """(n, 2): each run's true error, mm and deg (NaN: never started)."""
    return np.array([(o.error_mm, o.error_deg) for o in runs], dtype=float).reshape(-1, 2)


def _met(true: np.ndarray) -> np.ndarray:
    """Which runs' (mm, deg) are within CRITERION; NaN (never started) is not."""
    return (true[:, 0] <= CRITERION[0]) & (true[:, 1] <= CRITERION[1])


def _met_by_odometry(runs: list) -> np.ndarray:
    """Which runs end within CRITERION as the paper measured it: each axis of the odometry's reading
    of achieved − desired."""
    read = np.array([np.subtract(o.achieved, o.desired) if o.achieved else np.full(6, np.nan) for o in runs])
    read = read.reshape(-1, 6)
    return (np.abs(read[:, :3]).max(axis=1) <= CRITERION[0]) & (np.abs(read[:, 3:]).max(axis=1) <= CRITERION[1])


def _table1_finding(t1, table1: dict[str, list]) -> list[Finding]:
    """Table 1 judged by the paper's criterion over each row's runs (``table1``: the rows' outcomes,
    the same seeds row for row): on the true error, and as the paper measured it (the odometry, each
    axis within 5 mm / 1° of the desired position), each as a count with its exact interval, the
    stopping rule beside the verdict; then over the Monte Carlo band's rough calibrations."""
    runs = [o for os_ in table1.values() for o in os_]
    if not runs:
        return []
    true = _true(runs)
    n, met, met_read = len(runs), int(_met(true).sum()), int(_met_by_odometry(runs).sum())
    per_row = len(next(iter(table1.values())))
    worst_t, worst_r = np.nanmax(true[:, 0]), np.nanmax(true[:, 1])

    def verdict(k: int) -> str:
        return "holds" if k == n else f"does not hold in {n - k} of {n} runs"

    def share(k: int) -> str:
        ci = binomtest(k, n).proportion_ci(0.95, method="exact")
        return f"{100 * k / n:.0f} %, 95 % interval {100 * ci.low:.0f}–{100 * ci.high:.0f} %"

    # independence of the calibration: how far each miscalibrated run lands from the calibrated one of its seed
    base, *others = [np.array([o.achieved or (np.nan,) * 6 for o in os_]) for os_ in table1.values()]
    gaps = np.abs(np.concatenate([a - base for a in others])) if others else np.zeros((0, 6))
    stop = load_scenario("paper-table1").convergence
    rides = (
        f" The worst true error is nearer the criterion than the servo's stopping rule ({stop.translation_mm:g} mm / "
        f"{stop.rotation_deg:g}° of believed error, averaged over {stop.iterations} iterations): the verdict "
        "rides on where the run stopped."
        if CRITERION[0] - worst_t < stop.translation_mm or CRITERION[1] - worst_r < stop.rotation_deg
        else ""
    )
    runs_said = f"{per_row} runs a row, each its own noise" if per_row > 1 else "one run a row"
    detail = [
        f"Image to reach (Table 1), by the paper's criterion (within 5 mm and 1° of the desired position, "
        f"whatever the calibration error from -20 % to +40 %), over {runs_said}: on the true error (the true arm "
        f"and e_M_o) it **{verdict(met)}**: {met} of {n} runs meet it ({share(met)}), the worst ending {worst_t:.2f} mm and "
        f"{worst_r:.2f}° from its goal (margins {CRITERION[0] - worst_t:.2f} mm and {CRITERION[1] - worst_r:.2f}°); "
        f"as the paper measured it, each axis of the odometry's reading, it {verdict(met_read)} ({met_read} of {n} runs, {share(met_read)}); "
        f"the paper's own table reaches 8 mm and 3.7°.{rides}",
    ]
    if len(gaps):
        detail.append(
            f"The miscalibrated runs end within {np.nanmax(gaps[:, :3]):.1f} mm and {np.nanmax(gaps[:, 3:]):.2f}° of "
            "the calibrated run with the same noise: the end point hardly depends on the calibration, the other "
            "half of the paper's claim."
        )
    table = ["| row | runs | within 5 mm / 1° (true error) | worst true error | within by the odometry |",
             "|---|---|---|---|---|"]  # fmt: skip
    for label, os_ in table1.items():
        e = _true(os_)
        table.append(f"| `{label}` | {len(os_)} | {int(_met(e).sum())} | {np.nanmax(e[:, 0]):.2f} mm, "
                     f"{np.nanmax(e[:, 1]):.2f}° | {int(_met_by_odometry(os_).sum())} |")  # fmt: skip
    ci = binomtest(met, n).proportion_ci(0.95, method="exact")
    out = [
        Finding(
            "Image to reach (Table 1): within 5 mm / 1° of the desired position whatever the calibration "
            "error, -20 % to +40 %",
            f"{met} of {n} runs on the true error (worst {worst_t:.2f} mm, {worst_r:.2f}°); {met_read} of {n} by the "
            "odometry",
            f"{verdict(met)} on the true error; {verdict(met_read)} by the odometry",
            f"{100 * ci.low:.0f}–{100 * ci.high:.0f} % (95 %, {n} runs)",
            tuple(detail),
            tuple(table) if per_row > 1 else (),
        )
    ]
    banded = [r.band.true for r in t1[1:] if r.band is not None and r.band.true is not None]
    if banded:
        e = np.concatenate(banded)
        met = int(_met(e).sum())
        ci = binomtest(met, len(e)).proportion_ci(0.95, method="exact")
        out.append(Finding(
            "Image to reach over rough calibrations (the band's draws of Table 1's rows): within 5 mm / 1°",
            f"{met} of {len(e)} runs, {100 * met / len(e):.0f} %",
            "",
            f"{100 * ci.low:.0f}–{100 * ci.high:.0f} % (95 %, {len(e)} runs)",
            (f"Image to reach over rough calibrations (the Monte Carlo band's draws of Table 1's rows, every "
             f"tolerance drawn): {met} of {len(e)} meet 5 mm / 1° on the true error, "
             f"{100 * met / len(e):.0f} % (95 % interval {100 * ci.low:.0f}–{100 * ci.high:.0f} %).",),
        ))  # fmt: skip
    return out


def _bias_finding(t2) -> list[Finding]:
    trans = {r.label: r.ours[0] for r in t2["paper-table2-trans"]}
    pts = [(e, trans[k]) for k, e in CALIBRATION_ROWS.items() if k in trans]
    if len(pts) < 3:
        return []
    e, tx = np.array(pts).T
    corr = float(np.corrcoef(e, tx)[0, 1])
    ratio = ", ".join(f"{100 * ee:+.0f} %: {t:.1f} mm (300/(1+E) = {300 / (1 + ee):.1f})" for ee, t in pts)
    follows = corr < -0.9
    return [Finding(
        "Bias and calibration (Table 2, 300 mm along x): the move's length follows the calibration error, "
        "300/(1+E)",
        f"correlation {corr:.3f}",
        "holds" if follows else "does not hold",
        "",
        (f"Bias and calibration (Table 2, 300 mm along x): the move comes out as {ratio}; the "
         f"correlation of the achieved length with the calibration error is {corr:.3f}, so the bias "
         f"{'follows' if follows else 'does not follow'} the calibration error as in the paper.",),
    )]  # fmt: skip


def _measured_q_finding(t2) -> list[Finding]:
    gaps = []
    for rows in t2.values():
        by = {r.label: np.array(r.ours) for r in rows}
        if "actual" in by and "actual with measured q" in by:
            g = by["actual"] - by["actual with measured q"]
            gaps.append((np.abs(g[:3]).max(), np.abs(g[3:]).max()))
    if not gaps:
        return []
    gt, gr = max(g[0] for g in gaps), max(g[1] for g in gaps)
    return [Finding(
        "Estimated q as good as measured q (Table 2)",
        f"at most {gt:.1f} mm, {gr:.2f}° apart",
        "holds" if gt <= 5 else "does not hold",
        "",
        (f"Estimated q as good as measured q (Table 2): over the three displacements the two differ by "
         f"at most {gt:.1f} mm and {gr:.2f}° — the joints estimated from vision "
         f"{'do as well as' if gt <= 5 else 'do worse than'} the robot's own odometry.",),
    )]  # fmt: skip


def _sensitivity_finding(sens) -> list[Finding]:
    ok = {s: [p for p in pts if p.status == CONVERGED] for s, pts in sens.items()}
    worst = {s: max(pts, key=lambda p: p.true_mm) for s, pts in ok.items() if pts}
    failed = [
        f"{s} at {100 * p.error:+.0f} % ({p.status})" for s, pts in sens.items() for p in pts if p.status != CONVERGED
    ]
    if not worst:
        return []
    far = max(worst.items(), key=lambda sp: sp[1].true_mm)
    return [Finding(
        "Sensitivity to the calibration error, -30 % to +40 % (feature level)",
        f"up to {far[1].true_mm:.1f} mm truly ({far[0]} at {100 * far[1].error:+.0f} %)",
        "",
        "",
        ("Sensitivity (calibration error -30 % to +40 %, feature level): the arm truly ends at most "
         + ", ".join(f"{s}: {p.true_mm:.1f} mm / {p.true_deg:.2f}° (at {100 * p.error:+.0f} %)" for s, p in worst.items())
         + " from its goal; the odometry, reading through the believed e_M_o, says up to "
         + ", ".join(f"{s}: {max(q.read_mm for q in ok[s]):.1f} mm" for s in worst)
         + (f"; not converged, so left out: {', '.join(failed)}" if failed else "")
         + ".",),
    )]  # fmt: skip


def _trend_findings(t2) -> list[Finding]:
    """Two more of the paper's Table 2 patterns, judged from the numbers: in the rotation block, tx
    rises with the calibration error (-3.5, -8.8, +0.9, +3.7 mm at -20, 0, +20, +40 %); in the full
    block, the rows with the head turning (PT) differ from the fixed-head ones."""
    out = []
    rot = {r.label: r for r in t2["paper-table2-rot"]}
    pts = sorted((e, rot[k].ours[0], rot[k].paper[0]) for k, e in CALIBRATION_ROWS.items() if k in rot)
    if len(pts) >= 3:
        e, ours, paper = np.array(pts).T
        slope, paper_slope = np.polyfit(e, ours, 1)[0], np.polyfit(e, paper, 1)[0]
        same = np.sign(slope) == np.sign(paper_slope) and abs(slope) >= 0.25 * abs(paper_slope)
        out.append(Finding(
            "Calibration and the rotation (Table 2, 30° about z): tx rises with the calibration error",
            f"{slope / 10:+.1f} mm per 10 % (the paper's {paper_slope / 10:+.1f})",
            "holds" if same else "does not hold",
            "",
            ("Calibration and the rotation (Table 2, 30° about z): the paper's tx goes "
             + ", ".join(f"{p:+.1f}" for p in paper)
             + f" mm at E = {', '.join(f'{100 * x:+.0f} %' for x in e)} (a slope of {paper_slope / 10:+.1f} mm per "
             f"10 %); ours goes {', '.join(f'{o:+.1f}' for o in ours)} mm ({slope / 10:+.1f} mm per 10 %): "
             + ("the trend holds here." if same else "the trend does not hold here."),),
        ))  # fmt: skip
    full = {r.label: r for r in t2["paper-table2-full"]}
    pairs = [(k, f"{k} (PT)") for k in ("actual", "actual (calibration +20%)", "actual (calibration -20%)")]
    pairs = [(a, b) for a, b in pairs if a in full and b in full]
    if pairs:
        ours = max(np.abs(np.array(full[b].ours[:3]) - full[a].ours[:3]).max() for a, b in pairs)
        paper = max(np.abs(np.array(full[b].paper[:3]) - full[a].paper[:3]).max() for a, b in pairs)
        out.append(Finding(
            "The head's control (Table 2, full block): the rows with the head turning (PT) differ from the "
            "fixed-head ones",
            f"up to {ours:.1f} mm (the paper's {paper:.1f} mm), {ours / paper:.2f} of the paper's",
            "",
            "",
            (f"The head's control (Table 2, full block): with the head turning, the paper's rows move by up to "
             f"{paper:.1f} mm from the fixed-head ones, ours by up to {ours:.1f} mm (the head believed with "
             f"one draw of its tolerances), {ours / paper:.2f} of the paper's.",),
        ))  # fmt: skip
    return out


def _banded(r) -> bool:
    """A row with a band to place the paper's value in."""
    return r.band is not None and r.band.lo is not None and bool(r.paper)


def _band_findings(t1, t2) -> list[Finding]:
    """The reading of the band: per table and axis, how many of the paper's rows fall outside it,
    and the likely reason, told apart by whether our table's own row (the scenario's written and
    fitted errors) matches the paper's there; the values outside it as a table."""
    blocks = [("Table 1", t1), *((f"Table 2 {b}", rows) for b, rows in t2.items())]
    banded = [r for _, rows in blocks for r in rows[1:] if _banded(r)]
    if not banded:
        return []
    table, total = [], 0
    for name, rows in blocks:
        rows = [r for r in rows[1:] if _banded(r)]
        for i in range(6):
            out = [r for r in rows if i in outside_band(r)]
            if not out:
                continue
            total += len(out)
            matched = sum(abs(r.band.ours[i] - r.band.paper[i]) <= (5 if i < 3 else 2) for r in out)
            lo = min(r.band.lo[i] for r in out)
            hi = max(r.band.hi[i] for r in out)
            paper = [r.band.paper[i] for r in out]
            which = "all" if len(out) == len(rows) else ", ".join(f"`{r.label}`" for r in out)
            table.append(
                f"| {name} | {AXES[i]} | {len(out)}/{len(rows)} | {which} | {min(paper):.1f} … {max(paper):.1f} | "
                f"{lo:.1f} … {hi:.1f} | {matched} |"
            )
    cells = 6 * len(banded)
    n = banded[0].band.n
    detail = [
        f"Monte Carlo band (feature level, {n} rough calibrations a row): "
        f"{cells - total} of the paper's {cells} values fall within the 1-99 % band of our achieved values"
        + (", the others in the table below." if table else ".")
    ]
    if table:
        detail.append(
            "Where our table's row matches the paper's but the band does not, the likely reason is that the "
            "paper's rig was further off than the default tolerances allow, as the scenario's written and "
            'fitted errors are (see "Fitted"); where neither does, an effect this model lacks, or an error '
            "larger than any tolerance here."
        )
        table = [
            "| table | axis | outside | rows | paper | bands | our row matches |",
            "|---|---|---|---|---|---|---|",
            *table,
        ]
    return [Finding(
        "Monte Carlo band (feature level): the paper's values among our rough calibrations",
        f"{cells - total} of {cells} values within the 1-99 % band ({n} draws a row)",
        "",
        "",
        tuple(detail),
        tuple(table),
    )]  # fmt: skip


def disclosures(t1, t2, pipeline: str, fitted: tuple[list, dict]) -> list[str]:
    """What was fitted (``fitted``: the declared fits and the rows each moves, `fits.fits` and
    `fits.moved_rows`), what was interpreted, how the rows were measured, and where they differ from
    the paper's: computed from the tables and the scenarios, so that nothing is hidden. Returns
    Markdown blocks, paragraphs and tables."""
    declared, moved = fitted
    text = fitted_paragraph(declared, moved) + " " + noise_fit_sentence(pipeline)
    moved_table = []
    for fit in declared:
        hit = moved.get(fit.key, [])
        if hit:
            text = text.replace(f" ({_named(hit)})", " (the table below)")
        every = table_rows()
        for table, block in dict.fromkeys((r.table, r.block) for r in every):
            all_rows = [r for r in every if (r.table, r.block) == (table, block)]
            hit_here = [r for r in all_rows if r in hit]
            if hit_here:
                which = f"all {len(hit_here)}" if len(hit_here) == len(all_rows) else ", ".join(
                    f"`{r.label}`" for r in hit_here)  # fmt: skip
                where = "Table 1" if table == "Table 1" else f"Table 2 {block}"
                moved_table.append(f"| `{fit.key}` | {where} | {which} |")
    trans = {r.label: r for r in t2["paper-table2-trans"]}["actual"]
    out = [
        text
        + " The achieved displacements are measured as in the paper, by the odometry through the believed "
        f"e_M_o, so its errors enter every row: Table 2's translation block reads ty = {trans.ours[1]:.1f} mm "
        f"while the arm truly ends {trans.true[0]:.1f} mm and {trans.true[1]:.2f}° from its goal (last column).",
    ]
    if moved_table:
        out.append("\n".join(["| fit | table | rows it moves |", "|---|---|---|", *moved_table]))
    out += [
        "**Interpreted.** The paper's θx θy θz are read as θu; Table 1's rows as displacements from the "
        "start in R_Fm; a calibration error E scales px, py, u0 and v0 together by 1 + E; the scene (the "
        "head 1.3 m from the base, the cylinder of 5 cm radius with three rings of dots, the rig's errors) "
        "is ours, as the paper gives no numbers for it (`_paper-common.yaml` says why each value). The "
        "scenarios of the figures were written from the paper's text, none fitted to a figure: "
        "`paper-fig6` takes Fig. 6's caption as given; `paper-velocity-rectangle` is a 100 mm square at "
        "50 mm/s in the reference frame's x-y plane, then 20° about the object's axis, twice (the paper "
        "gives the plane, not the sizes); `paper-peg-in-hole` takes the paper's radii (5 and 4 cm), "
        "and the insertion (70 mm at 20 mm/s, 50 mm of it over the post) and the learnt posture (20 mm above "
        "the post's top, chosen so that the approach from q0 stays above the post, not to match a number of the "
        "paper, which gives none) are ours.",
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
            "projected with the centroid noise fitted to the tracker and known correspondence; the tracker is in "
            "none of them. "
        )
        + "The sensitivity sweep, and the Monte Carlo band and the tolerance study where the report has them, "
        "are feature-level: the dots projected with the centroid noise fitted to the tracker (above) and known "
        "correspondence, each run its own noise.",
    ]
    apart = []
    for name, block in [("Table 1", t1), *((f"Table 2 {b}", rows) for b, rows in t2.items())]:
        for r in block[1:]:
            if r.paper is None:
                continue
            d = np.abs(np.array(r.ours) - np.array(r.paper))
            apart += [f"| {name} | `{r.label}` | {a} | {o:.1f} | {p:.1f} |" for a, o, p, x, lim in zip(
                AXES, r.ours, r.paper, d, (5, 5, 5, 2, 2, 2), strict=True) if x > lim]  # fmt: skip
    lead = "**Where we differ from the paper** by more than 5 mm or 2° on an axis (ours vs the paper's): "
    if not apart:
        return [*out, lead + "nowhere."]
    table = ["| table | row | axis | ours | paper |", "|---|---|---|---|---|", *apart]
    return [*out, lead + f"{len(apart)} values, in the table below.", "\n".join(table)]
