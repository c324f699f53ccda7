"""`vservo report`: the paper's tables with both sets of figures, what was fitted, the band, the
tolerance budget, dots and tags, under water; made once per test run (see conftest.py) and read."""

import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import QUICK_REPORT as QUICK
from tests.helpers import read_csv, run_vservo


@pytest.mark.slow
def test_report_has_both_tables_with_both_sets_of_figures(whole_report):
    """`vservo report` writes the two tables with the paper's figures beside ours, the plots, the CSVs
    with their .meta.json and a self-contained HTML page; its reading states the three findings."""
    md = (whole_report / "report.md").read_text()
    assert "## Table 1" in md and "## Table 2" in md
    assert "| actual (calibration +40%) |" in md and "| 150.0 | 47.0 | -100.0 |" in md  # the paper's Table 1
    assert "291.7" in md and "220.4" in md and "| actual (PT) |" in md  # the paper's Table 2
    assert "Image to reach" in md and "correlation" in md and "measured q" in md
    rows = read_csv(whole_report / "table2.csv")
    trans = {r["row"]: float(r["tx_mm"]) for r in rows if r["block"] == "paper-table2-trans"}
    assert trans["actual (calibration +40%)"] < trans["actual"] < trans["actual (calibration -20%)"]
    for name in (
        "sensitivity.png",
        "fig6-paper-table2-full.png",
        "fig6-paper-fig6.png",
        "fig7-paper-velocity-rectangle.png",
    ):
        assert (whole_report / "plots" / name).stat().st_size > 10_000
    for name in ("table1", "table2", "sensitivity", "runs"):
        assert (whole_report / f"{name}.meta.json").exists(), name
    html = (whole_report / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 8 and "<table>" in html and "<em>Controlling" in html
    assert 'href="tolerance/tolerance.html"' in html and 'href="tolerance/tolerance.md"' not in html
    assert "## Tolerance budget" in md and (whole_report / "tolerance" / "budget.csv").exists()
    budget = read_csv(whole_report / "tolerance" / "budget.csv")
    assert {r["task"] for r in budget} == {"paper-table1", "paper-table2-trans"}
    for task in ("paper-table1", "paper-table2-trans"):
        kinds = [r["kind"] for r in budget if r["task"] == task]
        assert kinds[:5] == ["floor", "floor-no-noise", "floor-ideal-plant", "floor-strict-stop", "yield"]
        floor = next(r for r in budget if r["task"] == task and r["kind"] == "floor")
        meets = float(floor["p95_translation_mm"]) <= 5 and float(floor["p95_rotation_deg"]) <= 1
        assert ("source" in kinds) == meets and f"### {task}" in md


@pytest.mark.slow
def test_the_report_says_what_was_fitted_and_judges_by_the_papers_criteria(whole_report):
    """The reading names the fitted e_M_o error and the row it was fitted on, says how the rows were
    measured, lists where ours and the paper's differ, and judges Table 1 by the paper's own
    criterion (each axis within 5 mm / 1° of the desired position) and on the true error over 20
    runs a row, each its own seed, as counts computed here from repeats/results.csv; every row
    carries the arm's true final error."""
    md = (whole_report / "report.md").read_text()
    assert "**Fitted**, as the paper scenarios declare it" in md and "`rig_error.e_M_o.thetau.2` = -0.16" in md
    assert "fitted on `table2 paper-table2-trans actual ty_mm`" in md and "those rows are not predictions" in md
    assert "**Measured how.**" in md and "the first session" not in md
    assert "**Where we differ from the paper**" in md
    assert "The scenarios of the figures were written from the paper's text, none fitted to a figure" in md
    runs = [r for r in read_csv(whole_report / "repeats" / "results.csv") if r["block"] == "table1"]
    rows = read_csv(whole_report / "table1.csv")
    labels = [r["row"] for r in rows if r["row"] != "desired"]
    assert sorted(labels) == sorted({r["row"] for r in runs})
    assert all(sum(r["row"] == label for r in runs) >= 20 for label in labels)
    seeds = {label: [r["seed"] for r in runs if r["row"] == label] for label in labels}
    assert all(len(set(s)) == len(s) and s == seeds[labels[0]] for s in seeds.values())  # each its own; row for row
    axes = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
    read = [max(abs(float(r[a]) - float(r[f"desired_{a}"])) / (5.0 if a.endswith("_mm") else 1.0) for a in axes)
            for r in runs]  # fmt: skip
    truly = [float(r["error_mm"]) <= 5 and float(r["error_deg"]) <= 1 for r in runs]
    met, met_read, n = sum(truly), sum(x <= 1 for x in read), len(runs)
    said = "holds" if met == n else f"does not hold in {n - met} of {n} runs"
    assert f"on the true error (the true arm and e_M_o) it **{said}**: {met} of {n} runs meet it (" in md
    said = "holds" if met_read == n else f"does not hold in {n - met_read} of {n} runs"
    assert f"as the paper measured it, each axis of the odometry's reading, it {said} ({met_read} of {n} runs" in md
    worst_mm, worst_deg = max(float(r["error_mm"]) for r in runs), max(float(r["error_deg"]) for r in runs)
    assert f"the worst ending {worst_mm:.2f} mm and {worst_deg:.2f}° from its goal" in md
    assert "stopping rule (3 mm / 1° of believed error" in md or (5 - worst_mm >= 3 and 1 - worst_deg >= 1)
    assert all(float(r["true_error_mm"]) >= 0 for r in rows if r["row"] != "desired")
    assert all(r["true_error_mm"] for r in read_csv(whole_report / "table2.csv") if r["row"] != "desired")

    rot = {
        r["row"]: float(r["tx_mm"])
        for r in read_csv(whole_report / "table2.csv")
        if r["block"] == "paper-table2-rot"
    }
    e = [-0.2, 0.0, 0.2, 0.4]
    ours = [
        rot[k]
        for k in (
            "actual (calibration -20%)",
            "actual",
            "actual (calibration +20%)",
            "actual (calibration +40%)",
        )
    ]
    slope, paper = np.polyfit(e, ours, 1)[0], np.polyfit(e, [-3.5, -8.8, 0.9, 3.7], 1)[0]
    holds = np.sign(slope) == np.sign(paper) and abs(slope) >= 0.25 * abs(paper)
    assert f"the trend {'holds' if holds else 'does not hold'} here." in md


@pytest.mark.slow
def test_the_sensitivity_is_read_on_the_true_error(whole_report):
    """sensitivity.csv and its plot carry the true error (true arm, true e_M_o) beside what the
    odometry reads: at E = 0 the 300 mm move truly ends a few mm from its goal, where the odometry,
    through the fitted e_M_o, reads tens of mm."""
    rows = {(r["task"], float(r["camera_error"])): r for r in read_csv(whole_report / "sensitivity.csv")}
    trans = rows[("paper-table2-trans", 0.0)]
    assert float(trans["true_error_mm"]) < 10 < 40 < float(trans["read_error_mm"])
    runs = {(r["scenario"], r["set"], r["pipeline"]): r for r in read_csv(whole_report / "runs.csv")}
    run = runs[("paper-table2-trans", '{"camera_error": 0.0}', "features")]
    assert float(trans["true_error_mm"]) == pytest.approx(float(run["error_mm"]), abs=1e-3)
    md = (whole_report / "report.md").read_text()
    assert "Sensitivity (calibration error -30 % to +40 %, feature level): the arm truly ends at most" in md


@pytest.mark.slow
def test_table1_is_judged_over_rough_calibrations_with_an_interval(whole_report):
    """The second verdict: of the band's draws of Table 1's rows, how many truly end within 5 mm and
    1° of the goal, with the exact 95 % binomial interval (a run that never started meets nothing)."""
    from scipy.stats import binomtest

    draws = [r for r in read_csv(whole_report / "band" / "results.csv") if r["block"] == "paper-table1"]
    met = sum(float(r["error_mm"] or "nan") <= 5 and float(r["error_deg"] or "nan") <= 1 for r in draws)
    ci = binomtest(met, len(draws)).proportion_ci(0.95, method="exact")
    md = (whole_report / "report.md").read_text()
    assert f"{met} of {len(draws)} meet 5 mm / 1° on the true error, {100 * met / len(draws):.0f} % " in md
    assert f"(95 % interval {100 * ci.low:.0f}–{100 * ci.high:.0f} %)" in md


@pytest.mark.slow
def test_the_report_runs_each_scenario_once_and_marks_failures(whole_report, quick_report):
    """Rows that ask for the same scenario through the same pipeline share one run: 217 distinct when
    the tables, the suite's runs, the four tag variants and the twenty-four underwater conditions'
    five runs each go through the images (150 of them) and the sensitivity sweep and the fits' runs (each row with and without the
    fitted value) do not, 70 when everything is feature-level (no variant then). The run whose estimate left the joint
    ranges is listed as unreachable, not converged, and left out of the reading's figure."""
    runs = read_csv(whole_report / "runs.csv")
    assert len(runs) == 217 and len({(r["scenario"], r["set"], r["pipeline"]) for r in runs}) == 217
    assert sum(r["pipeline"] == "images" for r in runs) == 150
    assert len(read_csv(quick_report / "runs.csv")) == 70
    full = {
        r["camera_error"]: r["status"]
        for r in read_csv(whole_report / "sensitivity.csv")
        if r["task"] == "paper-table2-full"
    }
    assert full["-0.3"] == "unreachable"
    md = (whole_report / "report.md").read_text()
    assert "not converged, so left out: paper-table2-full at -30 % (unreachable)" in md


@pytest.mark.slow
def test_the_reports_tables_go_through_the_image_pipeline(whole_report, quick_report):
    """The tables' .meta.json say how their rows were measured (images by default, features on
    request); the sensitivity table is feature-level either way; the reading says which. The
    image-level rows are not the feature-level ones (the tracker is in them) but agree with them
    within the tracker's effect: 15 mm, 1.5° on every axis (the largest, the translation's −20 % row
    in rz, is 1.0° with NumPy's image noise and 1.1° with OpenCV's: that row's, not a draw's)."""
    meta = {
        n: json.loads((whole_report / f"{n}.meta.json").read_text())
        for n in ("table1", "table2", "sensitivity")
    }
    assert [meta[n]["parameters"]["pipeline"] for n in meta] == ["images", "images", "features"]
    quick = json.loads((quick_report / "table1.meta.json").read_text())
    assert quick["parameters"]["pipeline"] == "features"
    md = (whole_report / "report.md").read_text()
    assert "goes through the image pipeline" in md and "model-based tracker of section 3.1" in md
    quick_md = (quick_report / "report.md").read_text()
    assert "goes through the image pipeline" not in quick_md and "## Monte Carlo band" not in quick_md
    axes = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
    images = {(r["block"], r["row"]): r for r in read_csv(whole_report / "table2.csv")}
    features = {(r["block"], r["row"]): r for r in read_csv(quick_report / "table2.csv")}
    differ = 0
    for key, r in images.items():
        d = [abs(float(r[a]) - float(features[key][a])) for a in axes]
        assert max(d[:3]) < 15 and max(d[3:]) < 1.5, (key, d)
        differ += max(d) > 1e-6
    assert differ >= 10


@pytest.mark.slow
def test_the_monte_carlo_band_places_the_papers_rows(whole_report):
    """Each row's band holds its draws' 1-99 % percentiles and the paper's percentile among them,
    computed from band/results.csv; a paper value outside it is bold in the table and counted in the
    reading; the band's runs are feature-level, --band-samples of them per row."""

    axes = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
    runs = read_csv(whole_report / "band" / "results.csv")
    meta = json.loads((whole_report / "band" / "results.meta.json").read_text())
    n = meta["parameters"]["samples"]
    assert len(runs) == n * 21 and {r["sample"] for r in runs} == {str(i) for i in range(n)}
    assert meta["parameters"]["pipeline"] == "features"
    draws = np.array([[float(r[a]) for a in axes] for r in runs if r["block"] == "paper-table2-trans"
                      and r["row"] == "actual" and r["status"] == "converged"])  # fmt: skip
    assert draws.shape == (n, 6)
    lo, hi = np.percentile(draws, 1, axis=0), np.percentile(draws, 99, axis=0)
    paper = [291.7, 48.8, -1.0, 0.0, 0.3, 1.9]
    md = (whole_report / "report.md").read_text()
    section = md.split("## Monte Carlo band", 1)[1].split("\n## ", 1)[0]
    row = next(
        line
        for line in section.split("### paper-table2-trans", 1)[1].splitlines()
        if line.startswith("| actual |")
    )
    cells = [c.strip() for c in row.strip("|").split("|")][1:7]
    for i, cell in enumerate(cells):
        pct = 100 * (np.sum(draws[:, i] < paper[i]) + 0.5 * np.sum(draws[:, i] == paper[i])) / n
        text = f"{lo[i]:.1f} … {hi[i]:.1f} ({pct:.0f} %)"
        outside = not lo[i] <= paper[i] <= hi[i]
        assert cell == (f"**{text}**" if outside else text), (i, cell, text)
    assert (whole_report / "plots" / "band-paper-table2-trans.png").stat().st_size > 10_000
    assert f"Monte Carlo band (feature level, {n} rough calibrations a row):" in md


@pytest.mark.slow
def test_table1s_band_is_on_achieved_minus_desired(whole_report):
    """Table 1's desired position is learnt through each draw's rig and moves with the draws: its
    band is of achieved − desired, the paper's value taken from its own desired row."""

    axes = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
    runs = [r for r in read_csv(whole_report / "band" / "results.csv")
            if r["block"] == "paper-table1" and r["row"] == "actual" and r["status"] == "converged"]  # fmt: skip
    d = np.array([[float(r[a]) - float(r[f"desired_{a}"]) for a in axes] for r in runs])
    lo, hi = np.percentile(d, 1, axis=0), np.percentile(d, 99, axis=0)
    paper = np.array([150.0, 47.0, -100.0, 29.3, 6.1, 33.2]) - np.array([154.0, 44.0, -98.0, 29.3, 6.9, 33.6])
    md = (whole_report / "report.md").read_text()
    section = md.split("### paper-table1 — achieved − desired", 1)[1]
    row = next(line for line in section.splitlines() if line.startswith("| actual |"))
    cells = [c.strip().strip("*") for c in row.strip("|").split("|")][1:7]
    for i, cell in enumerate(cells):
        assert cell.startswith(f"{lo[i]:.1f} … {hi[i]:.1f} ("), (i, cell)
    n = len(runs)
    pct = 100 * (np.sum(d[:, 0] < paper[0]) + 0.5 * np.sum(d[:, 0] == paper[0])) / n
    assert cells[0].endswith(f"({pct:.0f} %)")


def tables(folder: Path) -> dict[str, str]:
    """The report's tables, and its text without the tolerance study (made only by the first)."""
    out = {n: (folder / n).read_text() for n in ("report.md", "table1.csv", "table2.csv", "sensitivity.csv")}
    md = out["report.md"]
    if "## Tolerance budget" in md:
        head, rest = md.split("## Tolerance budget", 1)
        out["report.md"] = head + "## " + rest.split("\n## ", 1)[1]
    return out


@pytest.mark.slow
def test_an_interrupted_report_leaves_the_last_one_and_resumes(quick_report, tmp_path):
    """`vservo report` interrupted half-way (Ctrl-C twice to its process group, two workers) exits
    130 within 5 s with one line and leaves the previous report whole; run again it makes only the
    missing runs, and its tables equal those of a report that ran straight through."""
    from tests.cli.test_interrupts import assert_interrupted, interrupt

    out = tmp_path / "paper"
    shutil.copytree(quick_report, out)
    (out / "report.md").write_text("the previous report\n")
    meta = json.loads((out / "runs.meta.json").read_text())
    (out / "runs.meta.json").write_text(json.dumps({**meta, "content": "of other code"}))  # none reused
    store = tmp_path / ".paper.partial" / "runs.csv"
    args = ["report", "--out", out, *QUICK]
    assert_interrupted(interrupt(args, lambda: store.exists() and len(read_csv(store)) >= 5, True, 0.0))
    kept = len(read_csv(store))
    assert 5 <= kept < 70 and (out / "report.md").read_text() == "the previous report\n"
    assert not list(tmp_path.rglob("*.tmp"))
    again = run_vservo("report", "--out", out, *QUICK, "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["made"] == 168 - kept  # 70 of the tables and the suite, 8 repeats, 90 laws
    assert tables(out) == tables(quick_report) and not store.parent.exists()


@pytest.mark.slow
def test_a_second_report_of_the_same_content_makes_no_run_and_the_same_files(quick_report, tmp_path):
    """Runs are cached by their content (the code, the data, the report's parameters): the same
    report again makes none and writes the same bytes — no time, no path of the machine in its
    sidecars, so a clone stays clean; other parameters make them all again."""
    out = tmp_path / "paper"
    shutil.copytree(quick_report, out)
    again = run_vservo("report", "--out", out, *QUICK, "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["made"] == 0 and json.loads(again.stdout)["reused"] == 168
    for path in sorted(quick_report.rglob("*")):
        copy = out / path.relative_to(quick_report)
        if path.suffix in (".csv", ".md"):
            assert copy.read_bytes() == path.read_bytes(), path
        elif path.suffix == ".json":  # the same but for the command line, whose --out differs
            assert {**json.loads(copy.read_text()), "command": 0} == {**json.loads(path.read_text()), "command": 0}
    meta = json.loads((out / "runs.meta.json").read_text())
    assert "time" not in meta and meta["command"][0] == "vservo" and len(meta["content"]) == 64
    fewer = ["--workers", "2", "--tolerance-samples", "0", "--band-samples", "1", "--pipeline", "features"]
    other = run_vservo("report", "--out", out, *fewer, "--json")
    assert other.returncode == 0 and json.loads(other.stdout)["reused"] == 0, other.stderr


@pytest.mark.slow
def test_the_report_sets_tags_beside_dots(whole_report):
    """The report's "Dots and tags" section: each table task's calibrated row with the dots and with
    the tag cylinder, through the image pipeline, each row's true error and verdict on 5 mm / 1° as
    runs.csv has the run (the verdict computed, `no` where it misses), and its missed frames."""
    md = (whole_report / "report.md").read_text()
    section = md.split("## Dots and tags", 1)[1].split("\n## ", 1)[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines() if line.startswith("| paper-")]
    assert [(r[0], r[1]) for r in rows] == [
        (task, target)
        for task in ("paper-table1", "paper-table2-rot", "paper-table2-trans", "paper-table2-full")
        for target in ("dots", "tags")
    ]
    runs = {(r["scenario"], r["set"], r["pipeline"]): r for r in read_csv(whole_report / "runs.csv")}
    for task, target, status, iterations, error, within, missed, mistaken in rows:
        scenario = task if target == "dots" else f"{task}-tags"
        sets = "{}" if task == "paper-table1" else '{"pantilt_control": false}'
        run = runs[(scenario, sets, "images")]
        assert (status, iterations, missed, mistaken) == (
            run["status"], run["iterations"], run["missed_frames"], run["mistaken_features"]
        )
        mm, deg = float(run["error_mm"]), float(run["error_deg"])
        assert error == f"{mm:.2f}, {deg:.3f}"
        assert within == ("yes" if mm <= 5 and deg <= 1 else "no")


@pytest.mark.slow
def test_the_report_answers_the_underwater_question(whole_report):
    """The report's "Under water" section: Table 1's and Table 2's tasks in air and behind each port in
    clear and turbid water, the controller believing the in-air calibration, the housing and an
    underwater calibration, each condition run with its own seed and seeds 2-5 (runs.csv), then four
    seeds more at a time (underwater/results.csv) while its verdict is open and 17 runs could still
    close it; each verdict counts the runs within 5 mm / 1° on the true error, with the exact 95 %
    interval and the worst run, and says it holds only where that interval's lower end is 80 % or
    more (17 of 17), does not where its upper end is below, else not decided; the tracker's missed and
    mistaken features per water over every run (none missed in clear water), and the 300 mm move's
    true length beside 300/(1 + E) = n · 300 with E = 1/n − 1, the odometry's reading apart."""
    from scipy.stats import binomtest

    def word(met: int, n: int) -> str:
        ci = binomtest(met, n).proportion_ci(0.95, method="exact")
        return "holds" if ci.low >= 0.8 else "does not hold" if ci.high < 0.8 else "not decided"

    def open_(met: int, n: int) -> bool:  # more runs, up to 17, could decide it
        return word(met, n) == "not decided" and any(word(met + k, 17) != "not decided" for k in range(18 - n))

    md = (whole_report / "report.md").read_text()
    section = md.split("## Under water", 1)[1].split("\n## ", 1)[0]
    runs = {(r["scenario"], r["set"]): r for r in read_csv(whole_report / "runs.csv") if r["pipeline"] == "images"}
    more = {(r["scenario"], r["set"]): r for r in read_csv(whole_report / "underwater" / "results.csv")}
    counts = {"clear": [0, 0, 0], "turbid": [0, 0, 0]}
    grown = 0
    for task, prefix, base in (("paper-table1", "underwater-table1", {}),
                               ("paper-table2-trans", "underwater-table2-trans", {"pantilt_control": False})):  # fmt: skip
        for port in ("flat", "dome"):
            for water, belief in itertools.product(("clear", "turbid"), ("in-air", "refractive", "in-water")):
                name = f"{prefix}-{port}" + ("" if water == "clear" else "-turbid") + ("" if belief == "in-air" else f"-{belief}")
                made = [runs[(name, json.dumps(base))]] + [runs[(name, json.dumps({**base, "seed": k}))] for k in (2, 3, 4, 5)]
                seed = 6
                while (name, key := json.dumps({**base, "seed": seed})) in more:
                    made.append(more[(name, key)])
                    seed += 1
                errors = [(float(r["error_mm"] or "nan"), float(r["error_deg"] or "nan")) for r in made]
                within = [mm <= 5 and deg <= 1 for mm, deg in errors]
                n, met = len(made), sum(within)
                assert n in (5, 9, 13, 17), (name, n)
                assert not open_(met, n) or n == 17, (name, n)  # it stopped only when no run could change it
                assert n == 5 or open_(sum(within[: n - 4]), n - 4), (name, n)  # it grew only while open
                grown += n - 5
                ci = binomtest(met, n).proportion_ci(0.95, method="exact")
                worst = max(errors, key=lambda e: (not np.isfinite(e[0]), e[0] / 5 + e[1] / 1))
                assert (f"| `{task}` | {port} | {water} | {belief} | {word(met, n)}: {met} of {n} runs | "
                        f"{100 * ci.low:.0f}–{100 * ci.high:.0f} % | {worst[0]:.1f} mm, {worst[1]:.2f}° |") in section  # fmt: skip
                for r in made:
                    counts[water][0] += int(r["missed_frames"])
                    counts[water][1] += int(r["mistaken_features"])
                    counts[water][2] += 1
    assert grown == len(more) > 0  # every extra run belongs to a condition's rounds
    assert f"; {120 + grown} runs in all." in section
    for water, (missed, mistaken, n) in counts.items():
        assert (f"In {water} water the tracker missed a feature in view in {missed} frames and measured {mistaken} "
                f"features more than 2 px from where they were, over the {n} runs") in section  # fmt: skip
    assert counts["clear"][0] == 0 and counts["clear"][2] >= 60  # the tracker loses no dot in clear water
    flat = runs[("underwater-table2-trans-flat", '{"pantilt_control": false}')]
    e = 1 / 1.34 - 1
    assert (f"truly moves {float(flat['true_tx_mm']):.1f} mm along x, against n · 300 = 300/(1+E) = "
            f"{300 / (1 + e):.1f} mm with E = 1/n − 1 = {100 * e:+.1f} %") in section  # fmt: skip
    assert f"says {float(flat['tx_mm']):.1f} mm" in section
    assert 0.97 < float(flat["true_tx_mm"]) / (300 / (1 + e)) < 1.0
    assert "does not hold" in section  # the Cartesian move behind the flat port misses by the index


@pytest.mark.slow
def test_the_report_checks_the_feature_level_floor_against_the_image_pipeline(whole_report):
    """Each tolerance task's section sets the study's floor (budget.csv) beside the p95 of 50 or more
    image-pipeline runs with every calibration perfect, each its own seed (repeats/results.csv), its
    interval computed here, and says on which output the floor lies outside it."""
    from vservo_cli.experiment.sweep.jobs import Outcome
    from vservo_cli.experiment.tolerance.statistics import p95_interval

    md = (whole_report / "report.md").read_text()
    runs = [r for r in read_csv(whole_report / "repeats" / "results.csv") if r["block"] == "floor"]
    budget = read_csv(whole_report / "tolerance" / "budget.csv")
    for task in ("paper-table1", "paper-table2-trans"):
        own = [r for r in runs if r["row"] == task]
        assert len(own) >= 50 and {r["pipeline"] for r in own} == {"images"} and len({r["seed"] for r in own}) == len(own)
        e = np.array([(float(r["error_mm"]), float(r["error_deg"])) for r in own])
        got = np.percentile(e, 95, axis=0)
        (tl, th), (rl, rh) = p95_interval([Outcome("converged", True, error_mm=a, error_deg=b) for a, b in e])
        floor = next(r for r in budget if r["task"] == task and r["kind"] == "floor")
        ft, fr = float(floor["p95_translation_mm"]), float(floor["p95_rotation_deg"])
        section = md.split("## Tolerance budget", 1)[1].split(f"### {task}\n", 1)[1].split("\n### ", 1)[0]
        assert (f"over {len(own)} image-pipeline runs with every calibration perfect (each its own noise and principal "
                f"point) the p95 is {got[0]:.2f} mm ({tl:.2f}–{th:.2f}) / {got[1]:.3f}° ({rl:.3f}–{rh:.3f}); the study's "
                f"floor, {ft:.2f} mm / {fr:.3f}°") in section  # fmt: skip
        outside = [o for o, x, lo, hi in (("the translation", ft, tl, th), ("the rotation", fr, rl, rh)) if not lo <= x <= hi]
        said = ("lies within the image pipeline's interval on both" if not outside else
                "does not lie within the image pipeline's interval on " + " and ".join(outside))  # fmt: skip
        assert said + "." in section
