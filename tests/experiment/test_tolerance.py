"""`vservo tolerance`: Sobol indices against their closed form, every draw its own noise, the noise a
source, the floor decomposed, inverse sensitivities against a known answer, yield, allocation, resumption."""

import csv
import json
import math

import numpy as np
import pytest

from tests.helpers import run_vservo
from vservo_cli.core.errors import VservoError
from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.experiment.tolerance import Task, Variable, params, sensitivity, variables


def analytic_task(samples: int) -> Task:
    """Four unit normal inputs in three groups: camera {x1, x4}, rig {x2}, head {x3}."""
    from SALib.sample import sobol

    vs = [
        Variable("camera", "x1", 1.0),
        Variable("rig", "x2", 1.0),
        Variable("head", "x3", 1.0),
        Variable("camera", "x4", 1.0),
    ]
    task = Task("f", "f", [], vs, 0, 0, np.zeros((0, 4)), 0)
    task.sobol = sobol.sample(task.problem(), samples, calc_second_order=False, seed=3)
    return task


@pytest.mark.slow
def test_sobol_indices_match_their_closed_form():
    """Y = x1 + x4 + x2 + x1·x3 with unit normals: Var Y = 4, so camera {x1, x4} has S1 = 1/2 and
    ST = 3/4, rig S1 = ST = 1/4, head S1 = 0 and ST = 1/4 (its only effect is the interaction)."""
    task = analytic_task(2**14)
    x1, x2, x3, x4 = task.sobol.T
    y = x1 + x4 + x2 + x1 * x3
    rows = sensitivity(task, [Outcome("converged", True, error_mm=v, error_deg=v) for v in y], seed=1)
    got = {r["source"]: (r["S1"], r["ST"]) for r in rows if r["output"] == "translation_mm"}
    expected = {"camera": (0.5, 0.75), "rig": (0.25, 0.25), "head": (0.0, 0.25)}
    for source, (s1, st) in expected.items():
        assert got[source] == pytest.approx((s1, st), abs=0.03), source


def test_every_error_of_the_tolerances_is_drawn_and_lands_in_the_scenario():
    """The draws cover every source with its σ, and a run's overrides validate as a scenario whose
    errors are exactly the drawn values (the scenario's own camera_error and rig_error replaced)."""
    sc = load_scenario("paper-table2-trans")
    vs = variables(sc, 6, 23)
    assert {v.source for v in vs} == {"camera", "head", "rig", "arm", "target", "latency", "plant"}
    assert (
        len([v for v in vs if v.source == "arm"]) == 6 * 7
        and len([v for v in vs if v.source == "target"]) == 23 * 3 + 1
    )
    values = {v.column: 0.5 * v.sigma for v in vs}
    p = params(values, 6, 23)
    drawn = load_scenario("paper-table2-trans", [f"{k}={json.dumps(v)}" for k, v in p.items()])
    assert drawn.camera_error == 0 and drawn.rig_error.e_M_o.thetau == [0, 0, 0]
    assert drawn.errors.camera.px == pytest.approx(0.05) and drawn.errors.rig.pt_M_m.t[2] == pytest.approx(
        0.015
    )
    assert drawn.errors.arm.origins[5].thetau[1] == pytest.approx(0.0015) and drawn.plant.gains[
        3
    ] == pytest.approx(1.025)
    assert drawn.errors.target.offsets[22][2] == pytest.approx(
        0.00025
    ) and drawn.errors.latency == pytest.approx(0.01)


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


TOLERANCE = [
    "tolerance",
    "paper-table2-trans",
    "--samples",
    "2",
    "--only",
    "camera",
    "--only",
    "rig",
    "--seed",
    "5",
    "--max-samples",
    "2",
    "--budget-runs",
    "20",
]


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("tolerance")
    r = run_vservo(*TOLERANCE, "--workers", "2", "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


@pytest.mark.slow
def test_tolerance_writes_results_sensitivity_budget_and_a_reading(small_study):
    """A small study (camera and rig only, 2 base samples) writes every file with its columns: a row
    per run with the drawn errors, its seed and the true error; S1/ST per source, the noise one of
    them, with percentile intervals; budget.csv's floors and yield; the yield curve; the decision in
    words."""
    out, summary = small_study
    rows = read(out / "results.csv")
    assert list(rows[0])[:3] == ["task", "sample", "errors.camera.px"] and "error_mm" in rows[0] and "seed" in rows[0]
    assert len([r for r in rows if r["sample"].startswith("sobol-")]) == 2 * (3 + 2)  # camera, rig, noise
    assert all(math.isfinite(float(r["error_mm"])) for r in rows)
    sens = read(out / "sensitivity.csv")
    assert {(r["source"], r["output"]) for r in sens} == {
        (s, o) for s in ("camera", "rig", "noise") for o in ("translation_mm", "rotation_deg")
    }
    assert all(float(r["ST_lo"]) <= float(r["ST_hi"]) for r in sens)
    budget = read(out / "budget.csv")
    assert list(budget[0])[:7] == ["task", "kind", "source", "setting", "tolerance_scale", "p95_translation_mm",
                                   "p95_rotation_deg"]  # fmt: skip
    kinds = [r["kind"] for r in budget]
    assert kinds[:5] == ["floor", "floor-no-noise", "floor-ideal-plant", "floor-strict-stop", "yield"]
    at = next(r for r in budget if r["kind"] == "yield")
    assert float(at["yield_lo"]) <= float(at["yield"]) <= float(at["yield_hi"]) and at["runs"] == "20"
    md = (out / "tolerance.md").read_text()
    assert "## paper-table2-trans" in md and "with every calibration perfect (the floor) the p95" in md
    assert "- Ranking by ST (translation mm): " in md and "what limits the floor: " in md
    assert "| floor without pixel noise |" in md and "| floor with a stopping rule ten times tighter |" in md
    assert (out / "plots" / "yield-paper-table2-trans.png").stat().st_size > 10_000
    assert (out / "plots" / "errors.png").stat().st_size > 10_000 and "data:image/png" in (
        out / "tolerance.html"
    ).read_text()
    assert summary["runs"] == len(rows)


@pytest.mark.slow
def test_tolerance_is_reproducible_and_resumable(small_study):
    """Run again in the same folder with the same seed, it makes nothing and says the same (Dask's
    executor, which the study shares with every sweep, is tested once, in test_sweep.py)."""
    out, summary = small_study
    again = run_vservo(*TOLERANCE, "--workers", "2", "--out", out, "--json")
    assert again.returncode == 0 and json.loads(again.stdout) == summary


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,needle",
    [
        (["paper-table1", "--only", "lens"], "--only lens: not a source"),
        (["paper-table1", "--only", "camera", "--set", "tolerances.camera.px=0", "--set", "tolerances.camera.aspect=0",
          "--set", "tolerances.camera.u0=0", "--set", "tolerances.camera.v0=0", "--set",
          "tolerances.camera.distortion=[0,0,0,0,0]"], "no error to draw"),
        (["paper-table1", "--yield", "1.5"], "--yield 1.5: a fraction"),
        (["paper-table1", "--cost", "lens=2"], "--cost lens=2: not a source"),
        ([], "give SCENARIO... or --suite NAME"),
        (["paper-velocity-rectangle"], "a velocity task has no goal to miss"),
        (["paper-table1", "--set", "tolerances.rig.e_M_o.t=[0,0]"], "expected 3 numbers"),
    ],
)
def test_tolerance_bad_input(tmp_path, args, needle):
    r = run_vservo("tolerance", *args, "--out", tmp_path)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def noisy_calibration_run(seed: int, truth_rig, robot, q0):
    """A calibration run's pairs: 30 poses turning about every axis, the measured poses with noise as
    a pose estimator's (seeded): 0.3 mm across the line of sight and 3 mm along it, 0.1° about the
    target's origin; paired as `vservo calibrate rig` pairs them."""
    from vservo_cli.core.geometry import from_pose, inverse
    from vservo_cli.robot.model import fk

    rng = np.random.default_rng(0)
    B = [
        fk(robot, q0 + np.concatenate([rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.4, 0.4, 3)]))
        for _ in range(30)
    ]
    noise = np.random.default_rng(seed + 1)
    pt_M_c = truth_rig.pantilt.pt_M_c(0, 0)
    A = []
    for b in B:
        c_M_o = inverse(pt_M_c) @ truth_rig.pt_M_m @ b @ truth_rig.e_M_o
        along_z = from_pose(noise.normal(0, [0.3e-3, 0.3e-3, 3e-3]), np.zeros(3))
        A.append(pt_M_c @ along_z @ c_M_o @ from_pose(np.zeros(3), noise.normal(0, np.radians(0.1), 3)))
    return A, B


@pytest.mark.slow
def test_the_rig_covariance_predicts_the_scatter_of_repeated_calibrations():
    """Over 40 calibration runs that differ only in their noise, the fitted rig's errors scatter as
    the covariance of one fit says, within 30 % for each of the 12 parameters, though a pose's noise
    is ten times larger along the line of sight (one noise variance per residual kind gave 0.35–1.33
    here); the bootstrap over a run's 30 frames (itself noisy) agrees within 30 % in the median and
    50 % for each."""
    from vservo_cli.core.geometry import inverse, to_pose
    from vservo_cli.experiment.scenario import truth
    from vservo_cli.robot.calibration import bootstrap_rig, calibrate_rig

    t = truth(load_scenario("rig-calibration"))
    errors, predicted = [], []
    for seed in range(40):
        c = calibrate_rig(*noisy_calibration_run(seed, t.rig, t.robot, t.q0))
        errors.append([*to_pose(inverse(t.rig.pt_M_m) @ c.pt_M_m), *to_pose(inverse(t.rig.e_M_o) @ c.e_M_o)])
        predicted.append(np.sqrt(np.diag(c.covariance)))
    scatter = np.std(np.array(errors).reshape(40, 12), axis=0, ddof=1)
    np.testing.assert_allclose(scatter / np.mean(predicted, axis=0), 1.0, atol=0.3)
    A, B = noisy_calibration_run(0, t.rig, t.robot, t.q0)
    fit = calibrate_rig(A, B)
    ratio = bootstrap_rig(A, B, fit, 100) / np.sqrt(np.diag(fit.covariance))
    assert abs(np.median(ratio) - 1) < 0.3 and np.all(np.abs(ratio - 1) < 0.5), ratio


def test_intrinsics_covariance_matches_opencvs_deviations(visp_images):
    """The covariance `calibrate intrinsics` writes has OpenCV's own σ on its diagonal (ViSP's grid)."""
    from vservo_cli.io import images
    from vservo_cli.vision.calibration import Board, calibrate_intrinsics

    paths = sorted((visp_images / "calibration").glob("grid36-0*.pgm"))
    r = calibrate_intrinsics(
        [(str(p), images.read_image(p)[0]) for p in paths], Board("circles", 6, 6, 0.034), "radial"
    )
    names, cov = r.covariance["parameters"], np.array(r.covariance["matrix"])
    assert names == ["px", "py", "u0", "v0", "k1", "k2"]
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), [r.std[n] for n in names], rtol=1e-3)


@pytest.mark.slow
def test_tolerances_from_a_rig_calibration(tmp_path):
    """`calibrate rig` writes its covariance beside the rig file; `tolerance --tolerances-from - RIG`
    draws the rig's errors from it, correlated, says so, and keeps the scenario's camera tolerances."""
    from vservo_cli.core.geometry import to_pose
    from vservo_cli.experiment.scenario import truth
    from vservo_cli.io.rig_file import write_rig
    from vservo_cli.io.tables import POSE_COLUMNS, write_csv

    t = truth(load_scenario("rig-calibration"))
    A, _ = noisy_calibration_run(3, t.rig, t.robot, t.q0)
    rng = np.random.default_rng(0)
    qs = [t.q0 + np.concatenate([rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.4, 0.4, 3)]) for _ in range(30)]
    poses = [
        [
            k,
            0.04 * k,
            k * 40_000_000,
            *to_pose(np.linalg.inv(t.rig.pantilt.pt_M_c(0, 0)) @ a)[0],
            *to_pose(np.linalg.inv(t.rig.pantilt.pt_M_c(0, 0)) @ a)[1],
            23,
            0.1,
            "ok",
        ]
        for k, a in enumerate(A)
    ]
    write_csv(tmp_path / "poses.csv", POSE_COLUMNS, poses, [], {})
    write_csv(
        tmp_path / "joints.csv",
        ["frame", *(f"q{i}" for i in range(6))],
        [[k, *q] for k, q in enumerate(qs)],
        [],
        {},
    )
    write_rig(t.rig, tmp_path / "rough.yaml")
    r = run_vservo("calibrate", "rig", tmp_path / "poses.csv", "--joints", tmp_path / "joints.csv", "--robot", "gantry6",
                   "--rig", tmp_path / "rough.yaml", "--out", tmp_path / "rig.yaml", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    std = json.loads(r.stdout)["std"]
    meta = json.loads((tmp_path / "rig.meta.json").read_text())
    assert len(meta["covariance"]["matrix"]) == 12 and 0.1e-3 < std["pt_M_m.t.0"] < 1e-3
    out = tmp_path / "tol"
    args = ["paper-table2-trans", "--samples", "2", "--max-samples", "2", "--budget-runs", "20", "--only", "camera",
            "--only", "rig"]
    r = run_vservo("tolerance", *args, "--tolerances-from", "-", tmp_path / "rig.yaml", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "rig: errors drawn from" in r.stderr and "(from " in (out / "tolerance.md").read_text()
    rows = read(out / "results.csv")
    at_tolerance = [x for x in rows if x["sample"].startswith(("sobol-", "tolerances-"))]  # not the searches' scales
    drawn = np.array([float(x["errors.rig.pt_M_m.t.0"]) for x in at_tolerance])
    assert np.abs(drawn).max() < 6 * std["pt_M_m.t.0"] and np.abs(drawn).max() > 0
    assert max(abs(float(x["errors.camera.px"])) for x in at_tolerance) > 0.01  # the scenario's 10 % tolerance


def test_focal_length_and_aspect_ratio_are_drawn_apart():
    """px = f(1 + ε_f), py = px(1 + ε_a) with σ_a ≪ σ_f: the drawn py follows px to the aspect's
    tolerance, where px and py used to be drawn independently at 10 % each; `tolerances.camera.py`
    still draws py's error on its own."""
    task = tol.make_task("paper-table2-trans", [], 64, 0, tol.SOURCES)
    cams = [j.params["errors"]["camera"] for j in task.sobol_jobs()]
    px, py = np.array([c["px"] for c in cams]), np.array([c["py"] for c in cams])
    aspect = (1 + py) / (1 + px) - 1
    assert np.std(px) > 0.05 and np.std(aspect) < 0.003 and np.abs(aspect).max() > 0
    apart = tol.make_task("paper-table2-trans", ["tolerances.camera.py=0.1"], 64, 0, tol.SOURCES)
    cams = [j.params["errors"]["camera"] for j in apart.sobol_jobs()]
    aspect = (1 + np.array([c["py"] for c in cams])) / (1 + np.array([c["px"] for c in cams])) - 1
    assert np.std(aspect) > 0.05


def test_a_rank_is_stated_only_where_the_intervals_part():
    """Every pair compared: a source whose interval meets any of an earlier tier's joins it."""
    from vservo_cli.reporting.tolerance import ranking

    def row(source, st, lo, hi):
        return {"task": "t", "output": "translation_mm", "source": source, "ST": st, "ST_lo": lo, "ST_hi": hi}

    sens = [row("camera", 0.8, 0.7, 0.9), row("rig", 0.3, 0.2, 0.4), row("head", 0.25, 0.15, 0.35), row("arm", 0.01, 0.0, 0.02)]
    assert ranking(sens, "t", "translation_mm", 64) == (
        "camera 0.80 (0.70–0.90) > (rig 0.30 (0.20–0.40), head 0.25 (0.15–0.35): cannot be told apart at 64 samples)"
        " > arm 0.01 (0.00–0.02)"
    )
    # head's wide interval reaches camera's: camera and rig, which part, are in one tier with it
    chained = [row("camera", 0.8, 0.7, 0.9), row("rig", 0.5, 0.45, 0.6), row("head", 0.3, 0.0, 0.75)]
    assert ranking(chained, "t", "translation_mm", 8).count(">") == 0


def test_every_draw_has_its_own_noise():
    """The Sobol design's A and B rows draw different noise, an AB row carries its A row's but for the
    noise's own AB row; the Monte Carlo draws differ from one another, and the floor's draw i and the
    tolerances' draw i share their noise (common random numbers)."""
    task = tol.make_task("paper-table2-trans", [], 4, 0, ("camera", "rig"), budget_runs=20)
    seeds = [j.params["seed"] for j in task.sobol_jobs()]
    d = len(task.groups)  # camera, rig, noise: rows A, AB_camera, AB_rig, AB_noise, B per base sample
    for n in range(4):
        a, ab_camera, ab_rig, ab_noise, b = seeds[n * (d + 2) : (n + 1) * (d + 2)]
        assert a == ab_camera == ab_rig != ab_noise == b
    floor = [j.params["seed"] for j in task.draws("floor", {})]
    tolerances = [j.params["seed"] for j in task.draws("tolerances", dict.fromkeys(task.calibrations, 1.0))]
    assert floor == tolerances and len(set(floor)) == 20 and not set(floor) & set(seeds)


def test_two_runs_of_the_band_differ_in_their_noise():
    """The Monte Carlo band: each draw its own seed, shared by the rows of a task."""
    from vservo_cli.reporting.band import band_jobs

    jobs = band_jobs(8)
    rows = [js for (block, _), js in jobs.items() if block == "paper-table2-trans"]
    seeds = [j.params["seed"] for j in rows[0]]
    assert len(set(seeds)) == 8 and all([j.params["seed"] for j in js] == seeds for js in rows)


def test_the_yield_carries_its_exact_interval():
    from scipy.stats import binomtest

    out = [Outcome("converged", True, 1, error_mm=float(k % 10), error_deg=0.1) for k in range(200)]
    y = tol.yield_of(out, (5.0, 1.0))
    ci = binomtest(120, 200).proportion_ci(0.95, method="exact")
    assert (y.met, y.runs, y.value) == (120, 200, 0.6) and (y.lo, y.hi) == pytest.approx((ci.low, ci.high))


def test_the_search_reads_the_crossing_of_a_power_law():
    """A p95 that grows as the scale squared reaches the target at k = √(1/4) when it is 4 at k = 1:
    the search brackets, bisects and reads k* = 0.5 off in log-log; the interval's ends likewise."""
    from vservo_cli.experiment.tolerance.budget import Search

    search = Search((1.0, 1.0))
    while (k := search.next_scale()) is not None:
        search.record(k, (4 * k**2, 0.0), ((3.6 * k**2, 4.4 * k**2), (0.0, 0.0)))
    assert search.crossing(0) == pytest.approx(0.5) and search.crossing(2) == pytest.approx(math.sqrt(1 / 4.4))
    assert search.crossing(1) == pytest.approx(math.sqrt(1 / 3.6))


def test_the_allocation_shares_the_budget_by_cost():
    """(k/k*)² = cost / Σ cost: equal costs halve two sources' squares; a source within the target
    even at TOP is held at its tolerance (k = 1) and takes (1/TOP)² of the margin; one capped at TOP
    takes (TOP/k*)²."""
    from vservo_cli.experiment.tolerance.budget import TOP, allocate

    equal = allocate({"camera": 0.2, "rig": 1.0}, {})
    assert equal == pytest.approx({"camera": 0.2 / math.sqrt(2), "rig": 1 / math.sqrt(2)})
    costly = allocate({"camera": 0.2, "rig": 1.0}, {"rig": 3.0})
    assert costly == pytest.approx({"camera": 0.2 * 0.5, "rig": math.sqrt(0.75)})
    loose = allocate({"camera": 0.2, "rig": 10.0, "head": math.inf}, {})
    assert loose["head"] == 1.0 and loose["rig"] == TOP
    assert loose["camera"] == pytest.approx(0.2 * math.sqrt(1 - 1 / TOP**2 - (TOP / 10) ** 2))


def test_the_p95_interval_brackets_the_percentile():
    """200 runs: the order statistics around the 190th give the p95's 95 % interval (distribution-
    free); over many samples of a known law it holds the true p95 about 95 % of the time."""
    rng = np.random.default_rng(3)
    true_p95 = 1.6448536269514722  # of the standard normal
    hits = 0
    for _ in range(400):
        y = rng.standard_normal(200)
        out = [Outcome("converged", True, 1, error_mm=float(v + 10), error_deg=0.1) for v in y]
        (lo, hi), _ = tol.p95_interval(out)
        hits += lo <= true_p95 + 10 <= hi
    assert 0.92 <= hits / 400 <= 0.99


@pytest.mark.slow
def test_the_design_grows_until_the_intervals_are_narrow_or_its_cap(tmp_path):
    """Doubling the Saltelli design keeps the runs made (Sobol's sequence extends); the study stops
    growing at its cap."""
    task = tol.make_task("paper-table2-trans", [], 4, 0, ("camera", "rig"), budget_runs=20)
    first = [j.labels for j in task.sobol_jobs()]
    task.grow(8)
    assert [j.labels for j in task.sobol_jobs()][: len(first)] == first and len(task.sobol_jobs()) == 2 * len(first)
    tasks = [tol.make_task("paper-table2-trans", ["compensators={}"], 2, 0, ("camera", "rig"), budget_runs=20)]
    found = tol.study(tasks, tmp_path / "results.csv", (0.01, 0.001), 2, max_samples=8)  # a floor that misses: no search
    widest = max(r["ST_conf"] for r in found.sensitivity)
    assert tasks[0].samples == 8 or widest <= tol.HALF_WIDTH
    assert all(r.interval[0][0] <= r.p95[0] <= r.interval[0][1] for r in found.rows if r.runs)


@pytest.mark.slow
def test_a_floor_that_misses_the_target_gives_no_budget_and_says_what_limits_it(tmp_path):
    """Every calibration perfect and still above the target: no source is searched, and the reading
    says so, with the floor decomposed: without pixel noise, with an ideal plant, with a tight stop."""
    from vservo_cli.reporting.tolerance import reading

    tasks = [tol.make_task("paper-table2-trans", ["compensators={}"], 2, 0, ("camera", "rig"), budget_runs=20)]
    found = tol.study(tasks, tmp_path / "results.csv", (0.01, 0.001), 2)
    assert found.of("paper-table2-trans", "floor").p95[0] > 0.01 and not found.floor_meets["paper-table2-trans"]
    assert not [r for r in found.rows if r.kind in ("source", "allocation")]
    words = reading(tasks[0], found)
    assert "0.01 mm / 0.001° **does not hold**; no calibration can reach it" in words[0]
    assert words[1].startswith("what limits the floor: ")
    assert [r.kind for r in found.rows][:4] == ["floor", "floor-no-noise", "floor-ideal-plant", "floor-strict-stop"]


@pytest.mark.slow
def test_the_inverse_sensitivity_finds_the_focal_length_s_known_tolerance(tmp_path):
    """paper-table2-trans, camera only (the focal length), no noise, an ideal plant, a tight stop: the
    300 mm move's bias is about 300·E/(1+E), so the focal length's σ at which the p95 reaches 5 mm is
    about 5 / (300 · 1.96) ≈ 0.85 %; the inverse sensitivity finds it within 10 %."""
    sets = ["pixel_noise=0", "plant.dead_band=0", "plant.lag=0", "plant.delay_steps=0", "plant.noise=0",
            "plant.gain_error=0", "convergence.translation_mm=0.3", "convergence.rotation_deg=0.1",
            "tolerances.camera.aspect=0", "tolerances.camera.u0=0", "tolerances.camera.v0=0",
            "tolerances.camera.distortion=[0,0,0,0,0]"]  # fmt: skip
    tasks = [tol.make_task("paper-table2-trans", sets, 2, 0, ("camera",))]
    found = tol.study(tasks, tmp_path / "results.csv", (5.0, 10.0), 2)
    source = found.of("paper-table2-trans", "source", "camera")
    sigma = source.scale * tasks[0].sigma("errors.camera.px")
    print("the focal length's σ at the target", sigma, source)
    assert sigma == pytest.approx(5 / (300 * 1.96), rel=0.1), (sigma, source)
    lo, hi = source.scale_interval
    assert lo <= source.scale <= hi


@pytest.mark.slow
def test_the_noise_is_measured_as_a_source(tmp_path):
    """With every tolerance all but zero, the noise is what varies the outcome: its ST ≥ 0.9; on
    paper-table2-trans's translation with the focal length at its tolerance, ≤ 0.1 — each printed
    with its interval."""
    quiet = ["tolerances.camera.px=1e-6", "tolerances.camera.aspect=0", "tolerances.camera.u0=0",
             "tolerances.camera.v0=0", "tolerances.camera.distortion=[0,0,0,0,0]"]  # fmt: skip
    task = tol.make_task("paper-table2-trans", quiet, 32, 0, ("camera",), budget_runs=20)
    rows = tol.sensitivity(task, _made(task, tmp_path / "quiet"), seed=1)
    noise = next(r for r in rows if r["source"] == "noise" and r["output"] == "translation_mm")
    print("noise alone", noise)
    assert noise["ST"] >= 0.9
    focal = ["tolerances.camera.aspect=0", "tolerances.camera.u0=0", "tolerances.camera.v0=0",
             "tolerances.camera.distortion=[0,0,0,0,0]"]  # fmt: skip
    task = tol.make_task("paper-table2-trans", focal, 32, 0, ("camera",), budget_runs=20)
    rows = tol.sensitivity(task, _made(task, tmp_path / "focal"), seed=1)
    noise = next(r for r in rows if r["source"] == "noise" and r["output"] == "translation_mm")
    print("beside the focal length", noise)
    assert noise["ST"] <= 0.1


def _made(task, folder):
    """The Saltelli design's outcomes of ``task``, run on two workers."""
    from vservo_cli.experiment.sweep.executors import execute
    from vservo_cli.experiment.sweep.store import ResultStore

    store = ResultStore(folder / "results.csv", ["task", "sample"], task.sobol_jobs())
    execute(store, 2, "local", None, None)
    return [store.outcome(j) for j in task.sobol_jobs()]


def test_tolerances_from_a_housing_calibration(tmp_path):
    """A camera file `calibrate intrinsics --housing flat` wrote: its housing covariance becomes the
    `housing` source's correlated errors — the distance's as it is, the normal's components turned into
    the θu that rotates the believed normal — for a refractive belief only, and a dome scenario refuses
    a flat port's file. Drawn through the factor and applied as the scenario applies them, the believed
    normals' (x, y) scatter with the file's covariance (200 000 draws, within 2 %)."""
    from vservo_cli.core.geometry import rotation
    from vservo_cli.experiment.tolerance import from_files, make_task

    normal = np.array([0.03, -0.02, 1.0]) / np.linalg.norm([0.03, -0.02, 1.0])
    (tmp_path / "cam.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1000, 0, 320, 0, 1000, 240, 0, 0, 1]}\n"
        f"housing: {{kind: flat, medium_index: 1.34, distance: 0.02, normal: {normal.tolist()}}}\n"
    )
    C = np.array([[1.2e-7, 2e-9, -1e-9], [2e-9, 4e-8, 1e-8], [-1e-9, 1e-8, 3e-8]])
    names = ["housing.distance", "housing.normal.x", "housing.normal.y"]
    meta = {"covariance": {"parameters": names, "matrix": C.tolist()},
            "calibration": {"images": [{"status": "used"}] * 20}}  # fmt: skip
    (tmp_path / "cam.meta.json").write_text(json.dumps(meta))
    (c,) = from_files(tmp_path / "cam.yaml", None)
    assert c.source == "housing" and c.count == 20
    assert c.columns == ["errors.housing.distance", "errors.housing.normal.0", "errors.housing.normal.1"]
    z = np.random.default_rng(3).standard_normal((200_000, 3))
    e = z @ c.factor.T
    turned = np.array([rotation(np.array([a, b, 0.0])) @ normal for a, b in e[:, 1:]]) - normal
    drawn = np.cov(np.c_[e[:, 0], turned[:, :2]].T)
    assert np.allclose(drawn, C, rtol=0.02, atol=0.02 * np.sqrt(np.outer(np.diag(C), np.diag(C))))
    task = make_task("underwater-table2-trans-flat", ["believed_camera=refractive"], 4, 0, ("camera", "housing", "rig"), [c])
    assert [v.column for v in task.variables if v.source == "housing"] == [f"housing:z{i}" for i in range(3)]
    in_air = make_task("underwater-table2-trans-flat", [], 4, 0, ("camera", "housing", "rig"), [c])
    assert "housing" not in in_air.correlated
    with pytest.raises(VservoError, match=r"behind a dome port; .* calibrated a flat one"):
        make_task("underwater-table2-trans-dome", ["believed_camera=refractive"], 4, 0, ("camera", "housing", "rig"), [c])
